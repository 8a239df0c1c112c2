"""``sarr-viz map``: canonicalize every rotation of a BOP results table with its object's class.

The class of each row comes from a :class:`ClassMap`: a shipped dataset (``tless``,
``itodd``), a JSON file mapping obj_id to a class name or kappa, or one kappa for all rows.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from .errors import InputError
from .io.jsonfile import read_json
from .io.bop import PoseTable, filter_targets, read_results, read_targets, write_results
from .sarr import COMPONENTS, canonicalize, forward, project_to_so3
from .symmetry import DATASET_OBJECTS, SymmetryClass, load_class_map, resolve

__all__ = ["ClassMap", "MapReport", "canonicalize_table", "map_file", "check_rotations", "SO3_TOL"]

# Deviation from SO(3) (max |R^T R - I|) below which a matrix is re-orthonormalised silently.
SO3_TOL = 1e-3


@dataclass
class ClassMap:
    """obj_id -> :class:`SymmetryClass`.

    Build with :meth:`from_args`: exactly one of a dataset name, a JSON class-map file or a
    kappa for all objects.
    """

    table: dict[int, SymmetryClass] = field(default_factory=dict)
    default: SymmetryClass | None = None
    source: str = ""

    @classmethod
    def from_args(
        cls,
        dataset: str | None = None,
        classes_file: str | os.PathLike | None = None,
        kappa: str | Sequence[float] | SymmetryClass | None = None,
    ) -> "ClassMap":
        given = [x is not None for x in (dataset, classes_file, kappa)]
        if sum(given) == 0:
            raise InputError("no symmetry classes given: use --dataset tless|itodd, --classes FILE.json or --kappa K")
        if sum(given) > 1:
            raise InputError("give only one of --dataset, --classes and --kappa")
        if dataset is not None:
            ds = dataset.lower()
            if ds not in DATASET_OBJECTS:
                raise InputError(f"unknown dataset {dataset!r}; known: {', '.join(DATASET_OBJECTS)}")
            return cls(dict(DATASET_OBJECTS[ds]), None, ds)
        if classes_file is not None:
            p = Path(classes_file)
            data = read_json(p)
            if not isinstance(data, dict):
                raise InputError(f"{p}: expected a JSON object mapping obj_id to a class name or kappa")
            return cls(load_class_map(data, str(p)), None, str(p))
        sym = resolve(kappa)  # type: ignore[arg-type]
        return cls({}, sym, f"kappa {sym.kappa_str}")

    def __call__(self, obj_id: int) -> SymmetryClass:
        oid = int(obj_id)
        if oid in self.table:
            return self.table[oid]
        if self.default is not None:
            return self.default
        known = ", ".join(str(i) for i in sorted(self.table))
        raise InputError(f"unknown obj_id {oid} for class map {self.source}; known ids: {known}")

    def lookup(self, obj_ids: np.ndarray | Sequence[int]) -> list[SymmetryClass]:
        return [self(o) for o in np.asarray(obj_ids).tolist()]

    def groups(self, obj_ids: np.ndarray) -> dict[SymmetryClass, np.ndarray]:
        """Row indices per class (so each class is canonicalized in one vectorised call)."""
        obj_ids = np.asarray(obj_ids)
        out: dict[SymmetryClass, list[np.ndarray]] = {}
        for oid in np.unique(obj_ids):
            out.setdefault(self(int(oid)), []).append(np.flatnonzero(obj_ids == oid))
        return {c: np.sort(np.concatenate(v)) for c, v in out.items()}


@dataclass
class MapReport:
    rows: int = 0
    nan_rows: int = 0
    repaired_rows: int = 0
    orthonormalised_rows: int = 0
    dropped_by_targets: int = 0
    per_class: dict[str, int] = field(default_factory=dict)

    def summary(self) -> str:
        parts = [f"{self.rows} rows canonicalized"]
        if self.dropped_by_targets:
            parts.append(f"{self.dropped_by_targets} rows not in the targets dropped")
        if self.orthonormalised_rows:
            parts.append(f"{self.orthonormalised_rows} re-orthonormalised")
        if self.repaired_rows:
            parts.append(f"{self.repaired_rows} repaired (--repair)")
        if self.nan_rows:
            parts.append(f"{self.nan_rows} nan rotations passed through")
        return "; ".join(parts)


def check_rotations(table: PoseTable, repair: bool = False) -> tuple[np.ndarray, np.ndarray, int, int]:
    """Validate ``table.R``: returns ``(R_clean, finite_mask, n_orthonormalised, n_repaired)``.

    Matrices within :data:`SO3_TOL` of SO(3) are projected silently; farther ones (or with
    det < 0) raise :class:`InputError` naming the file and line, unless ``repair``.
    """
    R = table.R.copy()
    finite = np.isfinite(R).all(axis=(1, 2))
    partial = ~finite & np.isfinite(R).any(axis=(1, 2))
    if partial.any():
        i = int(np.flatnonzero(partial)[0])
        if not repair:
            raise InputError(f"{table.where(i)}: R has some non-finite entries (all nan marks a missing pose)")
        finite &= ~partial
        R[partial] = np.nan
    Rf = R[finite]
    dev = np.abs(np.einsum("nji,njk->nik", Rf, Rf) - np.eye(3)).max(axis=(1, 2)) if len(Rf) else np.zeros(0)
    det = np.linalg.det(Rf) if len(Rf) else np.zeros(0)
    bad = (dev > SO3_TOL) | (det < 0)
    n_rep = int(bad.sum())
    if n_rep and not repair:
        j = int(np.flatnonzero(bad)[0])
        i = int(np.flatnonzero(finite)[j])
        why = f"det {det[j]:.3g} < 0" if det[j] < 0 else f"off SO(3) by {dev[j]:.3g} (> {SO3_TOL:g})"
        raise InputError(f"{table.where(i)}: R is not a rotation matrix: {why}; use --repair to project it")
    fix = dev > 1e-9
    n_orth = int((fix & ~bad).sum())
    if fix.any():
        Rf = Rf.copy()
        Rf[fix] = project_to_so3(Rf[fix])
        R[finite] = Rf
    return R, finite, n_orth, n_rep


def canonicalize_table(
    table: PoseTable,
    class_map: ClassMap,
    repair: bool = False,
    frame_change: bool = False,
) -> tuple[PoseTable, MapReport]:
    """Canonicalize every row's rotation with its object's class (vectorised per class).

    Returns a new table (same rows and columns, canonic ``R``) and a :class:`MapReport`.
    ``nan`` rotations pass through as ``nan``.
    """
    R, finite, n_orth, n_rep = check_rotations(table, repair)
    out = np.full_like(R, np.nan)
    report = MapReport(rows=len(table), nan_rows=int((~finite).sum()), repaired_rows=n_rep, orthonormalised_rows=n_orth)
    with warnings.catch_warnings():
        if frame_change:
            warnings.simplefilter("ignore", RuntimeWarning)
        for sym, rows in class_map.groups(table.obj_id).items():
            sel = rows[finite[rows]]
            out[sel] = canonicalize(R[sel], sym, frame_change=frame_change)
            report.per_class[sym.name] = int(len(rows))
    return table.replace(R=out), report


def sarr_columns(table: PoseTable, class_map: ClassMap) -> dict[str, list[float]]:
    """The six SARR components of each row as extra columns (nan for nan rotations)."""
    vals = np.full((len(table), 2, 3), np.nan)
    finite = np.isfinite(table.R).all(axis=(1, 2))
    for sym, rows in class_map.groups(table.obj_id).items():
        sel = rows[finite[rows]]
        vals[sel] = forward(table.R[sel], sym)
    flat = vals.reshape(len(table), 6)
    # COMPONENTS is (s_a, s_b, s_g, c_a, c_b, c_g): the (2, 3) layout read row by row.
    cols = {name: flat[:, i].tolist() for i, name in enumerate(COMPONENTS)}
    cols["sym_kappa"] = [class_map(o).kappa_str for o in table.obj_id.tolist()]
    return cols


def map_file(
    src: str | os.PathLike,
    out: str | os.PathLike,
    class_map: ClassMap,
    targets: str | os.PathLike | None = None,
    repair: bool = False,
    with_sarr: bool = False,
    frame_change: bool = False,
) -> MapReport:
    """Read ``src``, optionally keep only BOP-19 targets, canonicalize, write ``out`` atomically."""
    table = read_results(src)
    if len(table) == 0:
        raise InputError(f"{src}: no rows to map")
    n0 = len(table)
    if targets is not None:
        table = filter_targets(table, read_targets(targets), order="file")
    mapped, report = canonicalize_table(table, class_map, repair=repair, frame_change=frame_change)
    report.dropped_by_targets = n0 - len(table)
    extra = sarr_columns(mapped, class_map) if with_sarr else None
    write_results(out, mapped, extra_columns=extra)
    return report
