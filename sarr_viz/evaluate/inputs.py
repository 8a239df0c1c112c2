"""The inputs of an evaluation: tables (read strictly or leniently, the summary logged),
class maps, BOP targets and the ground truth's visibility (``siso="most-visible"``), and the
log of warnings (an error under ``strict``).
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence, Union

import numpy as np

from ..errors import InputError
from ..io.bop import BopReadWarning, PoseTable, read_results, read_targets
from ..io.bop_dataset import read_scene_gt, read_scene_gt_info
from ..mapping import (
    ClassMap,
    load_symmetry_map,
)

TableLike = Union[PoseTable, str, os.PathLike]
Targets = Union[str, os.PathLike, Iterable[Sequence[int]]]


class _Log:
    """The warnings of one evaluation; under ``strict`` the first one is an error."""

    def __init__(self, strict: bool) -> None:
        self.strict = strict
        self.lines: list[str] = []

    def __call__(self, msg: str) -> None:
        if self.strict:
            raise InputError(f"{msg} (--strict)")
        self.lines.append(msg)


_PUBLISHED_HINT = "; eval --as-published reads such files as the authors' evaluation did"
_NOT_ROTATION_HINT = ("--as-published scores it as the authors did (trace formula), --project scores its SVD projection, "
                      "--lenient scores such rows 180 deg")


def _as_table(x: TableLike, lenient: bool, log: Any, unused: Sequence[str] = (), as_published: bool = False,
              hint: str = "") -> PoseTable:
    """A table from a path (read strictly, or leniently) or as given; a lenient read's summary is logged.

    ``unused`` columns are read leniently even in a strict read; ``as_published`` reads
    leniently with a one-number ``R`` as the identity; ``hint`` ends a strict read's error
    (the predictions: what ``--as-published`` would read; not the ground truth, which it reads as the default does).
    """
    if isinstance(x, PoseTable):
        table = x
    elif isinstance(x, (str, os.PathLike)):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", BopReadWarning)  # logged below, once
            table = read_results(x, lenient=lenient or as_published, unused=unused,
                                 scalar_r="identity" if as_published else "error", hint=hint)
    else:
        raise TypeError(f"expected a PoseTable or a path, got {type(x).__name__}")
    if table.read_report is not None and not table.read_report.clean:
        log(table.read_report.summary())
    return table


def _as_class_map(class_map: Any) -> ClassMap | None:
    """ClassMap, ``{obj_id: class or kappa}``, a dataset name, or None."""
    if class_map is None or isinstance(class_map, ClassMap):
        return class_map
    if isinstance(class_map, str):
        return ClassMap.from_args(dataset=class_map)
    if isinstance(class_map, Mapping):
        return ClassMap(load_symmetry_map(class_map, "<class map>"), None, "<class map>")
    raise TypeError(f"class_map must be a ClassMap, a mapping, a dataset name or None, got {type(class_map).__name__}")


def _targets_list(targets: Targets) -> list[tuple[int, int, int, int]]:
    if isinstance(targets, (str, os.PathLike)):
        return read_targets(targets)
    out = []
    for t in targets:
        vals = [int(v) for v in t]
        if len(vals) == 3:
            vals.append(1)
        if len(vals) != 4:
            raise InputError(f"target {t!r}: expected (scene_id, im_id, obj_id[, inst_count])")
        out.append((vals[0], vals[1], vals[2], vals[3]))
    return out


def load_visibility(gt: PoseTable, gt_info: str | os.PathLike | np.ndarray | None) -> np.ndarray:
    """Visible fraction ``(N,)`` of every ground-truth row, for ``siso="most-visible"``.

    Args:
        gt: the ground-truth table.
        gt_info: ``(N,)`` values; a BOP ``scene_gt_info.json`` (its scene id from the parent
            folder name ``000001``, or the table's only scene); a folder searched for
            ``*/scene_gt_info.json``; or None to use the table's ``score`` column (BOP ground
            truth CSVs such as ``gt_tless-test.csv`` carry ``visib_fract`` there).
            Rows are aligned with ``scene_gt_info`` entries through the ``scene_gt.json``
            beside it (same ``obj_id``, nearest ``cam_t_m2c``), else by position within the
            image (then the table must hold every instance of the image).

    Returns:
        ``(N,)`` float64 visible fractions.
    """
    n = len(gt)
    if gt_info is None:
        v = gt.score
        if not (np.isfinite(v).all() and (v >= 0).all() and (v <= 1).all()):
            raise InputError(
                f"{gt.path or '<ground truth>'}: --siso most-visible needs --gt-info scene_gt_info.json "
                f"(the ground truth's score column is not a visible fraction in [0, 1])"
            )
        return v.astype(np.float64)
    if isinstance(gt_info, np.ndarray) or (isinstance(gt_info, Sequence) and not isinstance(gt_info, str)):
        v = np.asarray(gt_info, dtype=np.float64).reshape(-1)
        if v.shape != (n,):
            raise ValueError(f"visibility must have shape ({n},), got {v.shape}")
        return v
    p = Path(gt_info)
    if p.is_dir():
        files = sorted(p.glob("*/scene_gt_info.json")) or sorted(p.glob("scene_gt_info.json"))
        if not files:
            raise InputError(f"{p}: no scene_gt_info.json found (expected {p}/<scene_id>/scene_gt_info.json)")
    elif p.is_file():
        files = [p]
    else:
        raise InputError(f"{p}: no such file or folder")
    scenes = np.unique(gt.scene_id)
    vis = np.full(n, np.nan)
    for f in files:
        try:
            sid = int(f.parent.name)
        except ValueError:
            if len(files) == 1 and len(scenes) == 1:
                sid = int(scenes[0])
            else:
                raise InputError(f"{f}: cannot tell its scene id (put it in a folder named like 000001)") from None
        info = read_scene_gt_info(f)
        scene_gt = read_scene_gt(f.with_name("scene_gt.json")) if f.with_name("scene_gt.json").is_file() else None
        in_scene = np.flatnonzero(gt.scene_id == sid)
        for im in np.unique(gt.im_id[in_scene]).tolist():
            rows = in_scene[gt.im_id[in_scene] == im]
            entries = info.get(int(im))
            if not isinstance(entries, list):
                raise InputError(f"{f}: no entry for im_id {im} (needed by {gt.where(int(rows[0]))})")
            vis[rows] = _align_visibility(gt, rows, entries, scene_gt.get(int(im)) if scene_gt else None, f)
    missing = np.flatnonzero(np.isnan(vis))
    if missing.size:
        raise InputError(f"{gt.where(int(missing[0]))}: no visibility for this row in {gt_info} (scene not found)")
    return vis


def _visib(entry: Any, f: Path) -> float:
    try:
        return float(entry["visib_fract"])
    except (KeyError, TypeError, ValueError):
        raise InputError(f"{f}: entry without a numeric visib_fract: {str(entry)[:80]}") from None


def _align_visibility(gt: PoseTable, rows: np.ndarray, entries: list, gt_entries: list | None, f: Path) -> np.ndarray:
    if gt_entries is None:
        if len(entries) != len(rows):
            raise InputError(
                f"{f}: image {int(gt.im_id[rows[0]])} has {len(entries)} instances but the ground truth "
                f"{len(rows)} rows ({gt.where(int(rows[0]))}); put scene_gt.json beside it to match by object and translation"
            )
        return np.array([_visib(e, f) for e in entries])
    out = np.empty(len(rows))
    used: set[int] = set()
    for k, r in enumerate(rows.tolist()):
        cands = [j for j, e in enumerate(gt_entries) if e["obj_id"] == int(gt.obj_id[r]) and j not in used]
        if not cands:
            raise InputError(f"{gt.where(r)}: no instance of obj_id {int(gt.obj_id[r])} in {f.with_name('scene_gt.json')}")
        t = gt.t[r]
        if np.isfinite(t).all():
            d = [float(np.linalg.norm(np.asarray(gt_entries[j]["t"], float) - t)) for j in cands]
            j = cands[int(np.argmin(d))]
        else:
            j = cands[0]
        used.add(j)
        out[k] = _visib(entries[j], f)
    return out
