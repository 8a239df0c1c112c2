"""``sarr-viz map``: canonicalize every rotation of a BOP results table with its object's class.

The class of each row comes from a :class:`ClassMap`: a shipped dataset (``tless``,
``itodd``), a JSON file mapping obj_id to a class name, a kappa or a group spec, or one
symmetry for all rows.

Class maps hold, per object, either a :class:`~sarr_viz.symmetry.SymmetryClass` (a kappa:
SARR, canonic poses and AR_C exist) or a :class:`GroupClass` (a rotation group no per-axis
kappa expresses: ``T``, ``I``, a tilted frame; only ``d_G`` and the metrics built on it
exist).  :func:`resolve_object_class` turns any spec into one of the two, e.g. the values of
``{"1": "O", "2": "T@0.1,0.2,0.3", "3": "tless:II", "4": "group:I"}`` (a bare ``I`` is T-LESS
class I, as everywhere a class is meant; the icosahedral group is ``group:I``).  Both have
``name``, ``short_name``, ``kappa`` (None for a group), ``kappa_str``, ``space`` and a
``group()`` method.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass, field
from functools import cache, lru_cache
from pathlib import Path
from typing import Any, Literal, Mapping, Sequence, Union

import numpy as np

from .errors import InputError
from .grids import random_so3
from .groups import RotationGroup, is_group_spec
from .io.atomic import check_writable
from .io.bop import PoseTable, filter_targets, read_results, read_targets, write_results
from .io.jsonfile import read_json
from .sarr import COMPONENTS, canonicalize, forward, frame_change_for, project_to_so3
from .symmetry import (
    DATASET_OBJECTS,
    SymLike,
    SymmetryClass,
    SymmetryError,
    class_from_group,
    known_failure,
    load_class_map,
    parse_group,
    parse_kappa,
    resolve,
    resolve_group,
    visual_distance,
)
from .symmetry import IDENTICAL_TOL_DEG as P1_TOL_DEG

__all__ = [
    "GroupClass",
    "ObjectClass",
    "resolve_object_class",
    "class_for_group",
    "load_symmetry_map",
    "has_kappa",
    "ClassMap",
    "MapReport",
    "RotationCheck",
    "FoldCheck",
    "canonicalize_table",
    "canonicalize_where_valid",
    "has_valid_fold",
    "map_file",
    "check_rotations",
    "check_fold",
    "fold_problem",
    "table_classes",
    "sarr_columns",
    "SO3_TOL",
]

# Deviation from SO(3) (max |R^T R - I|) below which a matrix is re-orthonormalised silently.
SO3_TOL = 1e-3


# --------------------------------------------------------------------------------------
# Object symmetries: a kappa class, or a group that no kappa expresses


@lru_cache(maxsize=256)
def _group_of_spec(spec: str) -> RotationGroup:
    return parse_group(spec)


@dataclass(frozen=True)
class GroupClass:
    """An object's symmetry given by a rotation group that no per-axis kappa expresses.

    The counterpart of :class:`~sarr_viz.symmetry.SymmetryClass` in class maps, for the
    tetrahedron (``T``), the icosahedron (``I``), any group in a tilted frame...: ``d_G`` and
    AR_S exist for it, SARR, canonic poses and AR_C do not.

    Attributes:
        name: ``"group:"`` + the group's spec (``"group:T"``, ``"group:O@0.1,0.2,0.3"``).
        spec: the spec :func:`~sarr_viz.symmetry.parse_group` reads.
        space: default rotation space (``"so3"``).
        description: one line for humans (type, order, axes).
        object_ids: dataset object ids of this class (usually empty).
    """

    name: str
    spec: str
    space: str = "so3"
    description: str = ""
    object_ids: tuple[int, ...] = field(default=())

    kappa = None  # no per-axis kappa (a class attribute, so both kinds of class answer .kappa)

    @property
    def short_name(self) -> str:
        """The name without ``group:`` (``"T"``)."""
        return self.name.split(":", 1)[-1]

    @property
    def kappa_str(self) -> str:
        return "none"

    def group(self) -> RotationGroup:
        """The rotation group (parsed once per spec)."""
        return _group_of_spec(self.spec)

    def __str__(self) -> str:  # pragma: no cover - cosmetic
        return f"{self.name} (no kappa)"


ObjectClass = Union[SymmetryClass, GroupClass]


def has_kappa(c: Any) -> bool:
    """Whether an object class has a per-axis kappa (SARR, canonic poses and AR_C exist)."""
    return getattr(c, "kappa", None) is not None


def class_for_group(group: RotationGroup) -> ObjectClass:
    """The class of a group: a :class:`SymmetryClass` named ``group:SPEC`` where the group is
    exactly some ``G(kappa)`` (``O`` is ``4,4,4``, ``D6`` is ``2,2,6``), else a :class:`GroupClass`."""
    spec = group.spec()
    if group.exact_kappa() is not None:
        return class_from_group(group, spec)
    return GroupClass(name=f"group:{spec}", spec=spec, description=group.describe())


def resolve_object_class(value: Any, prefer: Literal["class", "group"] = "class") -> ObjectClass:
    """Any symmetry spec -> the class of an object: a kappa class where one exists, else a group.

    Args:
        value: a :class:`SymmetryClass` or :class:`GroupClass` (returned as is), a
            :class:`~sarr_viz.groups.RotationGroup`, a kappa (``"1,1,inf"``, ``[1, 1, "inf"]``),
            a class name (``"tless:II"``, ``"CUBE"``) or a group spec (``"O"``, ``"D6"``,
            ``"T@0.1,0.2,0.3"``, ``"group:I"``, ``"group:FILE.json"``).
        prefer: the reading of a bare ``"I"``: T-LESS class I (``"class"``) or the icosahedral
            group (``"group"``, for ``--groups`` lists).

    Raises:
        SymmetryError: naming the value and the accepted forms.
    """
    if isinstance(value, (SymmetryClass, GroupClass)):
        return value
    if isinstance(value, RotationGroup):
        return class_for_group(value)
    if not isinstance(value, str):
        return resolve(value)
    text = value.strip()
    if text.lower().startswith("group:") and text.lower().endswith(".json"):
        return _resolve_text(text, prefer)  # a file is read again each time (it may change)
    return _resolve_cached(text, prefer)


@lru_cache(maxsize=1024)
def _resolve_cached(text: str, prefer: str) -> ObjectClass:
    """:func:`_resolve_text`, cached: classes are immutable, a group's description costs
    milliseconds, and batches name their classes per sample."""
    return _resolve_text(text, prefer)


def _resolve_text(text: str, prefer: str) -> ObjectClass:
    group_text = text.lower().startswith("group:") or "@" in text or (prefer == "group" and is_group_spec(text))
    if not group_text:
        try:
            return resolve(text)
        except SymmetryError:
            if not is_group_spec(text):
                raise
    return class_for_group(resolve_group(text, prefer="group" if prefer == "group" else "class"))


def load_symmetry_map(mapping: Mapping[str, object], source: str = "<class map>") -> dict[int, ObjectClass]:
    """A ``{obj_id: class, kappa or group spec}`` mapping (as read from JSON) -> ``{int: class}``.

    Like :func:`~sarr_viz.symmetry.load_class_map`, with group specs too: ``{"1": "O",
    "2": "T@0.1,0.2,0.3", "3": "tless:II", "4": [1, 1, "inf"]}``.

    Raises:
        SymmetryError: ``"SOURCE: object 2: ..."`` for a bad id or value.
    """
    out: dict[int, ObjectClass] = {}
    for key, val in mapping.items():
        if not isinstance(val, str):
            out.update(load_class_map({key: val}, source))
            continue
        try:
            oid = int(key)
        except (TypeError, ValueError):
            raise SymmetryError(f"{source}: object id {key!r} is not an integer") from None
        try:
            out[oid] = resolve_object_class(val)
        except SymmetryError as exc:
            raise SymmetryError(f"{source}: object {oid}: {exc}") from None
    return out


@dataclass
class ClassMap:
    """obj_id -> :class:`SymmetryClass` or :class:`GroupClass`.

    Build with :meth:`from_args`: exactly one of a dataset name, a JSON class-map file (values:
    class names, kappa or group specs) or one symmetry (kappa, class or group) for all objects.
    """

    table: dict[int, ObjectClass] = field(default_factory=dict)
    default: ObjectClass | None = None
    source: str = ""

    @classmethod
    def from_args(
        cls,
        dataset: str | None = None,
        classes_file: str | os.PathLike | None = None,
        kappa: str | Sequence[float] | ObjectClass | None = None,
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
                raise InputError(f"{p}: expected a JSON object mapping obj_id to a class name, kappa or group spec")
            return cls(load_symmetry_map(data, str(p)), None, str(p))
        sym = resolve_object_class(kappa)
        return cls({}, sym, f"kappa {sym.kappa_str}" if has_kappa(sym) else sym.name)

    def __call__(self, obj_id: int) -> ObjectClass:
        oid = int(obj_id)
        if oid in self.table:
            return self.table[oid]
        if self.default is not None:
            return self.default
        known = ", ".join(str(i) for i in sorted(self.table))
        raise InputError(f"unknown obj_id {oid} for class map {self.source}; known ids: {known}")

    def lookup(self, obj_ids: np.ndarray | Sequence[int]) -> list[ObjectClass]:
        return [self(o) for o in np.asarray(obj_ids).tolist()]

    def groups(self, obj_ids: np.ndarray) -> dict[ObjectClass, np.ndarray]:
        """Row indices per class (so each class is canonicalized in one vectorised call)."""
        obj_ids = np.asarray(obj_ids)
        out: dict[ObjectClass, list[np.ndarray]] = {}
        for oid in np.unique(obj_ids):
            out.setdefault(self(int(oid)), []).append(np.flatnonzero(obj_ids == oid))
        return {c: np.sort(np.concatenate(v)) for c, v in out.items()}


@dataclass
class MapReport:
    """What :func:`map_file` / :func:`canonicalize_table` did, for the summary line.

    Attributes:
        rows: rows written.
        nan_rows: rows without a rotation (nan in the file, or read as missing).
        repaired_rows: non-rotations projected onto SO(3) (``--repair``).
        invalid_rows: non-rotations written as nan (``--lenient``).
        first_invalid: ``"FILE:LINE: why"`` of the first non-rotation ("" if none).
        orthonormalised_rows: near-rotations (within :data:`SO3_TOL`) projected silently.
        dropped_by_targets: rows not in the targets.
        per_class: rows per class name.
        forced: warnings for classes whose fold is not valid, mapped anyway (``--force``).
        passed_through: classes without a kappa (groups such as ``T``) whose rows were
            written unchanged (``--force``; they have no canonic pose).
    """

    rows: int = 0
    nan_rows: int = 0
    repaired_rows: int = 0
    invalid_rows: int = 0
    first_invalid: str = ""
    orthonormalised_rows: int = 0
    dropped_by_targets: int = 0
    per_class: dict[str, int] = field(default_factory=dict)
    forced: list[str] = field(default_factory=list)
    passed_through: list[str] = field(default_factory=list)

    def summary(self) -> str:
        parts = [f"{self.rows} rows canonicalized"]
        if self.dropped_by_targets:
            parts.append(f"{self.dropped_by_targets} rows not in the targets dropped")
        if self.orthonormalised_rows:
            parts.append(f"{self.orthonormalised_rows} re-orthonormalised")
        if self.repaired_rows:
            parts.append(f"{self.repaired_rows} repaired (--repair)")
        if self.invalid_rows:
            parts.append(f"{self.invalid_rows} not rotations, written as nan (--lenient)")
        if self.nan_rows:
            parts.append(f"{self.nan_rows} nan rotations passed through")
        if self.passed_through:
            parts.append(f"rows of {', '.join(self.passed_through)} (no kappa, no canonic pose) passed through unchanged")
        return "; ".join(parts)


# --------------------------------------------------------------------------------------
# Rotations: validation


OnInvalid = Literal["raise", "project", "missing"]


@dataclass
class RotationCheck:
    """The result of :func:`check_rotations`.

    Attributes:
        R: ``(N, 3, 3)`` the rotations to use: near-rotations projected, non-rotations
            projected (``"project"``) or nan (``"missing"``).
        finite: ``(N,)`` rows that hold a rotation now.
        invalid: ``(N,)`` rows that were not rotations (some non-finite entries, det < 0, or
            off SO(3) by more than :data:`SO3_TOL`).
        n_orthonormalised: near-rotations projected silently.
        first_where: ``"FILE:LINE"`` of the first non-rotation ("" if none).
        first_why: what is wrong with it (``"det -1 < 0"``).
    """

    R: np.ndarray
    finite: np.ndarray
    invalid: np.ndarray
    n_orthonormalised: int
    first_where: str = ""
    first_why: str = ""

    @property
    def n_invalid(self) -> int:
        return int(self.invalid.sum())

    @property
    def first_invalid(self) -> str:
        """``"FILE:LINE: R is not a rotation matrix: why"`` ("" if none)."""
        return f"{self.first_where}: R is not a rotation matrix: {self.first_why}" if self.first_where else ""


def _so3_deviation(R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``max |R^T R - I|`` and ``det R`` of ``(M, 3, 3)`` finite matrices."""
    G = np.matmul(R.transpose(0, 2, 1), R)
    G -= np.eye(3)
    dev = np.abs(G, out=G).reshape(-1, 9).max(axis=1, initial=0.0)
    det = np.einsum("ni,ni->n", R[:, 0], np.cross(R[:, 1], R[:, 2]))  # row 0 . (row 1 x row 2)
    return dev, det


def check_rotations(
    table: PoseTable,
    on_invalid: OnInvalid = "raise",
    hint: str = "use --repair to project it",
    project_near: bool = True,
) -> RotationCheck:
    """Validate ``table.R`` (all-nan rows mark a missing pose and pass).

    Matrices within :data:`SO3_TOL` of SO(3) are projected silently (``project_near``; else
    kept as they are: ``eval`` scores them as given).  Non-rotations (some
    non-finite entries, det < 0, or farther off) raise (``"raise"``: the error names the
    file and line, then ``hint``), are projected onto SO(3) (``"project"``; partly
    non-finite ones become nan) or become nan (``"missing"``: scored 180 deg by ``eval``).

    Raises:
        InputError: ``"FILE:LINE: R is not a rotation matrix: det -1 < 0; HINT"`` (``"raise"``).
    """
    R = table.R.copy()
    entries = np.isfinite(R).reshape(-1, 9)
    finite = entries.all(axis=1)
    partial = ~finite & entries.any(axis=1)
    R[partial] = np.nan
    rows = np.flatnonzero(finite)
    dev, det = _so3_deviation(R[rows])
    far = (dev > SO3_TOL) | (det < 0)
    invalid = partial.copy()
    invalid[rows[far]] = True
    where = why = ""
    if invalid.any():
        i = int(np.flatnonzero(invalid)[0])
        if partial[i]:
            why = "some entries are not finite (all nan marks a missing pose)"
        else:
            j = int(np.searchsorted(rows, i))
            why = f"det {det[j]:.3g} < 0" if det[j] < 0 else f"off SO(3) by {dev[j]:.3g} (> {SO3_TOL:g})"
        where = table.where(i)
        if on_invalid == "raise":
            raise InputError(f"{where}: R is not a rotation matrix: {why}; {hint}")
    fix = (dev > 1e-9) & (project_near | far)
    if on_invalid == "missing":
        R[rows[far]] = np.nan
        fix &= ~far
    if fix.any():
        R[rows[fix]] = project_to_so3(R[rows[fix]])
    now = finite.copy()
    if on_invalid == "missing":
        now[rows[far]] = False
    return RotationCheck(R, now, invalid, int((fix & ~far).sum()), where, why)


# --------------------------------------------------------------------------------------
# Symmetry classes: which rows, and is their fold valid


def table_classes(table: PoseTable, class_map: ClassMap, what: str = "") -> dict[int, ObjectClass]:
    """The class of every object id in ``table``.

    Raises:
        InputError: ``"FILE:LINE: [what] unknown obj_id 99 for class map tless; known ids: ..."``,
            naming the first row of the unknown id.
    """
    out: dict[int, ObjectClass] = {}
    for oid in np.unique(table.obj_id).tolist():
        try:
            out[int(oid)] = class_map(oid)
        except InputError as exc:
            row = int(np.flatnonzero(table.obj_id == oid)[0])
            raise InputError(f"{table.where(row)}: {what + ' ' if what else ''}{exc}") from None
    return out


FOLD_SAMPLE = 4096  # random SO(3) poses on which a fold's P1 is measured


@dataclass(frozen=True)
class FoldCheck:
    """P1 (equivalence, SPEC §4) of a kappa's canonicalization on random SO(3) poses.

    Attributes:
        kappa: the kappa measured.
        frame_change: measured with the frame change (CUB_XZ, CUB_YZ).
        max_error_deg: the largest ``d_G(R, canonicalize(R))`` in degrees.
        fraction: the fraction of poses with ``d_G`` above ``analysis.P1_TOL_DEG``.
    """

    kappa: tuple[float, float, float]
    frame_change: bool
    max_error_deg: float
    fraction: float

    @property
    def ok(self) -> bool:
        return self.max_error_deg <= P1_TOL_DEG


@cache
def _fold_check(kappa: tuple[float, float, float], frame_change: bool) -> FoldCheck:
    R = random_so3(FOLD_SAMPLE, seed=0).matrices
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the known-failure warning: measured here
        d = np.degrees(visual_distance(R, canonicalize(R, kappa, frame_change=frame_change), kappa))
    return FoldCheck(kappa, frame_change, float(d.max()), float(np.mean(d > P1_TOL_DEG)))


def check_fold(sym: SymLike, frame_change: bool = False) -> FoldCheck:
    """Whether canonicalizing with ``sym`` keeps every pose equivalent (P1) on SO(3).

    Measured (not looked up) on :data:`FOLD_SAMPLE` fixed random rotations, once per kappa
    and process: a few milliseconds.  Every T-LESS and ITODD class passes; ``1,3,1``,
    ``4,4,4`` and ``2,4,2`` without the frame change fail.
    """
    fc = frame_change and frame_change_for(sym) is not None
    return _fold_check(parse_kappa(sym), fc)


def fold_problem(sym: ObjectClass, frame_change: bool, objects: Sequence[int] = ()) -> str | None:
    """One line saying why ``sym``'s fold is not valid and how to proceed, or None if it is."""
    who = f" (obj_id {', '.join(str(o) for o in objects)})" if objects else ""
    if not isinstance(sym, SymmetryClass):
        return (f"{sym.name}{who}: a group with no per-axis kappa has no SARR fold and no canonic pose; "
                "use --force to pass its rows through unchanged")
    fold = check_fold(sym, frame_change)
    if fold.ok:
        return None
    k = sym.kappa_str
    label = f"kappa {k}" if sym.name == f"custom:{k}" else f"class {sym.name} (kappa {k})"
    what = (
        f"{label}{who}: its fold is not valid on SO(3): canonic poses up to "
        f"{fold.max_error_deg:.0f} deg from the input on {100 * fold.fraction:.0f}% of random poses "
        f"(P1 fails; see sarr-viz check --kappa {k} --space so3)"
    )
    if frame_change_for(sym) is not None and not frame_change:
        return f"{what}; use --frame-change (puts the 4-fold axis on z, where the fold works), or --force to map anyway"
    why = known_failure(sym.kappa)
    return f"{what}{'; ' + why if why else ''}; use --force to map anyway"


def has_valid_fold(c: ObjectClass) -> bool:
    """Whether the class has a kappa whose canonicalization keeps every pose equivalent on SO(3)
    (:func:`check_fold`): then its canonic poses, AR_C and ``|C`` targets mean what they say."""
    return isinstance(c, SymmetryClass) and check_fold(c).ok


def canonicalize_where_valid(R: np.ndarray, classes: Sequence[ObjectClass]) -> np.ndarray:
    """``(B, 3, 3)`` rotations, each canonicalized with its class (``(B,)`` classes) where
    :func:`has_valid_fold`; the others as given (a group without a kappa, the cube's ``4,4,4``)."""
    out = np.array(R, dtype=np.float64, copy=True)
    for c in dict.fromkeys(classes):
        if isinstance(c, SymmetryClass) and has_valid_fold(c):
            rows = np.array([cc == c for cc in classes], dtype=bool)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                out[rows] = canonicalize(out[rows], c)
    return out


def _check_folds(classes: Mapping[int, ObjectClass], frame_change: bool, force: bool) -> tuple[list[str], list[str]]:
    """Refuse (or, with ``force``, list) the classes whose fold is not valid or that have none.

    Returns:
        ``(forced, passed)``: lines for kappa classes mapped anyway, and the names of the
        classes without a kappa whose rows pass through unchanged.
    """
    by_class: dict[ObjectClass, list[int]] = {}
    for oid, sym in classes.items():
        by_class.setdefault(sym, []).append(oid)
    problems = [p for sym, oids in by_class.items() if (p := fold_problem(sym, frame_change, oids if len(classes) > 1 else ()))]
    if problems and not force:
        raise InputError(problems[0])
    passed = [sym.name for sym in by_class if not isinstance(sym, SymmetryClass)]
    forced = [p.split("; use --")[0] + "; mapped anyway (--force)" for p in problems if "no SARR fold" not in p]
    return forced, passed


# --------------------------------------------------------------------------------------
# Mapping


def canonicalize_table(
    table: PoseTable,
    class_map: ClassMap,
    repair: bool = False,
    frame_change: bool = False,
    lenient: bool = False,
    force: bool = True,
) -> tuple[PoseTable, MapReport]:
    """Canonicalize every row's rotation with its object's class (vectorised per class).

    Args:
        table: the poses.
        class_map: obj_id -> class.
        repair: project non-rotations onto SO(3) instead of failing.
        frame_change: canonicalize CUB_XZ / CUB_YZ in the frame that makes their fold valid.
        lenient: write non-rotations as nan (missing) instead of failing.
        force: map classes whose fold is not valid on SO(3) (:func:`check_fold`); False
            refuses them.

    Returns:
        A new table (same rows and columns, canonic ``R``; nan rotations stay nan) and a
        :class:`MapReport`.

    Raises:
        InputError: unknown object ids and non-rotations (naming file and line), a class
            whose fold is not valid (unless ``force``).
    """
    classes = table_classes(table, class_map)
    forced, passed = _check_folds(classes, frame_change, force)
    check = check_rotations(table, "project" if repair else "missing" if lenient else "raise")
    R, finite = check.R, check.finite
    out = np.full_like(R, np.nan)
    report = MapReport(
        rows=len(table),
        nan_rows=int((~finite).sum()) - (check.n_invalid if lenient and not repair else 0),
        repaired_rows=check.n_invalid if repair else 0,
        invalid_rows=check.n_invalid if lenient and not repair else 0,
        first_invalid=f"{check.first_where}: {check.first_why}" if check.first_where else "",
        orthonormalised_rows=check.n_orthonormalised,
        forced=forced,
        passed_through=passed,
    )
    with warnings.catch_warnings():
        if frame_change or force:
            warnings.simplefilter("ignore", RuntimeWarning)  # said once, in report.forced
        for sym, rows in class_map.groups(table.obj_id).items():
            sel = rows[finite[rows]]
            # A group with no kappa has no canonic pose: its rows pass through (force only).
            out[sel] = canonicalize(R[sel], sym, frame_change=frame_change) if isinstance(sym, SymmetryClass) else R[sel]
            report.per_class[sym.name] = int(len(rows))
    return table.replace(R=out), report


def sarr_columns(table: PoseTable, class_map: ClassMap) -> dict[str, list[float]]:
    """The six SARR components of each row as extra columns (nan for nan rotations)."""
    vals = np.full((len(table), 2, 3), np.nan)
    finite = np.isfinite(table.R).all(axis=(1, 2))
    for sym, rows in class_map.groups(table.obj_id).items():
        if isinstance(sym, SymmetryClass):  # a group with no kappa has no SARR: nan
            sel = rows[finite[rows]]
            vals[sel] = forward(table.R[sel], sym)
    flat = vals.reshape(len(table), 6)
    # COMPONENTS is (s_a, s_b, s_g, c_a, c_b, c_g): the (2, 3) layout read row by row.
    cols: dict[str, list] = {name: flat[:, i].tolist() for i, name in enumerate(COMPONENTS)}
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
    lenient: bool = False,
    force: bool = False,
) -> MapReport:
    """Read ``src``, optionally keep only BOP-19 targets, canonicalize, write ``out`` atomically.

    ``out`` is checked first (a folder, a missing folder or ``/proc`` fail before any work);
    ``lenient`` reads ``src`` leniently (:func:`~sarr_viz.io.bop.read_results`, one
    :class:`~sarr_viz.io.bop.BopReadWarning`) and writes non-rotations as nan; ``force``
    maps classes whose fold is not valid (see :func:`canonicalize_table`).
    """
    check_writable(out)
    table = read_results(src, lenient=lenient)
    if len(table) == 0:
        raise InputError(f"{src}: no rows to map")
    n0 = len(table)
    if targets is not None:
        table = filter_targets(table, read_targets(targets), order="file")
    mapped, report = canonicalize_table(table, class_map, repair=repair, frame_change=frame_change, lenient=lenient, force=force)
    report.dropped_by_targets = n0 - len(table)
    extra = sarr_columns(mapped, class_map) if with_sarr else None
    write_results(out, mapped, extra_columns=extra)
    return report
