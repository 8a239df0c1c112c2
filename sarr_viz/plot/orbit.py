"""The data of the orbit figures from BOP files: ground truth and predictions per panel (no matplotlib).

The sphere maths (direction of a model axis, in-plane angle, orbits) is
:mod:`sarr_viz.orbits`, shared with the explorer; this module adds what the figures read
from files: the symmetries to draw and the SiSo-matched instances of a panel.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Literal, Sequence

import numpy as np

from ..errors import InputError, SymmetryError
from ..evaluate import evaluate
from ..groups import RotationGroup
from ..orbits import (  # noqa: F401  (re-exported: the figures' public names)
    AXIS_CHOICES,
    DEFAULT_POSES_DEG,
    AxisChoice,
    PoseOrbit,
    direction_inplane,
    lonlat,
    map_polyline,
    orbit_directions,
    orbit_loops,
    parse_pose,
    pose_from_direction,
    pose_orbit,
    shown_axis,
    spoke_ends,
)
from ..symmetry import SymLike, resolve, resolve_group, visual_distance
from .common import read_table
from .panels import class_title, group_title

__all__ = [
    "Symmetry",
    "InstancePanel",
    "symmetry",
    "instance_panels",
]


@dataclass(frozen=True)
class Symmetry:
    """A symmetry to draw: its group and a title.

    Attributes:
        group: the rotation group.
        title: e.g. ``"tless:II ($\\kappa$ = 1,1,2), C2"`` or ``"group O (order 24)"``.
    """

    group: RotationGroup
    title: str


def symmetry(spec: SymLike, prefer: Literal["class", "group"] = "class") -> Symmetry:
    """Resolve a class, kappa or group spec (:func:`sarr_viz.symmetry.resolve_group`) with a title.

    Args:
        spec: ``"II"``, ``"itodd:IX"``, ``"1,1,6"``, ``"O"``, ``"group:I"``, a class or a group.
        prefer: the reading of a text that is both (``"I"``): T-LESS class I or the icosahedral group.

    Raises:
        SymmetryError: an unknown spec.
    """
    group = resolve_group(spec, prefer=prefer)
    order = f"{group.type_name}, order {group.order_text}"
    if isinstance(spec, RotationGroup) or prefer == "group" or (isinstance(spec, str) and spec.strip().lower().startswith("group:")):
        shown = group.spec() if isinstance(spec, RotationGroup) else str(spec).strip().removeprefix("group:")
        return Symmetry(group, group_title(group, shown))
    try:
        cls = resolve(spec)
    except SymmetryError:  # a group spec no kappa expresses, given where a class is read (``--class T``)
        return Symmetry(group, group_title(group, str(spec)))
    if cls.name.startswith("group:"):  # a group spec that is some G(kappa) (``--class O``)
        return Symmetry(group, f"group {spec} ({order}; $\\kappa$ = {cls.kappa_str})")
    return Symmetry(group, f"{class_title(cls)}: {order}")


# --------------------------------------------------------------------------------------
# Ground truth and predictions from BOP CSVs


@dataclass
class InstancePanel:
    """The instances of one object or class, ready to draw.

    Attributes:
        title: panel title (class or object, instance count).
        symmetry: the panel's symmetry (axis choice and ``d_G``).
        gt_directions, gt_inplane: ``(K, 3)`` and ``(K,)`` of the ground-truth poses.
        pred_directions: ``(K, 3)`` of the matched predictions (nan where none).
        error_deg: ``(K,)`` ``d_G(pred, gt)`` in degrees (nan where no prediction).
        rows: ``(K,)`` ground-truth rows shown.
    """

    title: str
    symmetry: Symmetry
    gt_directions: np.ndarray
    gt_inplane: np.ndarray
    pred_directions: np.ndarray
    error_deg: np.ndarray
    rows: np.ndarray

    @property
    def n_missing(self) -> int:
        return int(np.isnan(self.error_deg).sum()) if len(self.error_deg) else 0


def _pairs(gt_t: Any, pred_t: Any) -> tuple[np.ndarray, np.ndarray]:
    """Ground-truth rows and their predictions (-1: none): SiSo of :func:`sarr_viz.evaluate.evaluate`, or every row without predictions."""
    if pred_t is None:
        return np.arange(len(gt_t)), np.full(len(gt_t), -1)
    res = evaluate(gt_t, pred_t, None, task="siso")["siso"]
    return np.asarray(res.gt_index), np.asarray(res.pred_index)


def _panel_keys(gt_t: Any, rows: np.ndarray, class_map: Any, sym: Symmetry | None, by: str) -> tuple[list[Any], dict[Any, Symmetry]]:
    """Per row the panel it goes to, and each panel's symmetry."""
    per_obj: dict[int, Symmetry] = {}
    for oid in np.unique(gt_t.obj_id[rows]).tolist():
        if sym is not None:
            per_obj[oid] = sym
            continue
        try:
            per_obj[oid] = symmetry(class_map(oid))
        except InputError as exc:
            row = int(rows[np.flatnonzero(gt_t.obj_id[rows] == oid)[0]])
            raise InputError(f"{gt_t.where(row)}: {exc}") from None
    keys: list[Any] = [int(o) if by == "object" else per_obj[o].title for o in gt_t.obj_id[rows].tolist()]
    syms: dict[Any, Symmetry] = {}
    for oid, s in per_obj.items():
        syms.setdefault(int(oid) if by == "object" else s.title, s)
    return keys, syms


def instance_panels(
    gt: str | os.PathLike,
    pred: str | os.PathLike | None = None,
    class_map: Any = None,
    sym: SymLike | Symmetry | None = None,
    by: Literal["class", "object"] = "class",
    axis: AxisChoice | str = "main",
    obj_ids: Sequence[int] | None = None,
) -> list[InstancePanel]:
    """Ground truth and matched predictions on the sphere, one panel per class or object.

    Predictions are matched to ground-truth instances as ``sarr-viz eval``'s SiSo task does
    (:func:`sarr_viz.evaluate.evaluate`: the first ground-truth row per ``(scene_id, im_id,
    obj_id)`` against the first prediction of that key); without predictions every ground-truth
    row is shown.  The error of a prediction is ``d_G`` of its object's symmetry, in degrees.

    Args:
        gt, pred: BOP results CSVs (:func:`sarr_viz.io.bop.read_results`).
        class_map: obj_id -> symmetry (a :class:`~sarr_viz.mapping.ClassMap`), or None with ``sym``.
        sym: one symmetry for every object (class, kappa or group), or None with ``class_map``.
        by: one panel per ``"class"`` (per symmetry) or per ``"object"``.
        axis: the shown model axis (:func:`shown_axis`).
        obj_ids: only these objects.

    Raises:
        InputError: unreadable or empty files, unknown object ids, nothing left to show.
    """
    if (class_map is None) == (sym is None):
        raise InputError("give the objects' symmetry: a class map (--dataset/--classes) or one symmetry (--class/--kappa/--group)")
    if by not in ("class", "object"):
        raise InputError(f"unknown panel choice {by!r}; choose class or object")
    gt_t = read_table(gt, "ground-truth")
    pred_t = read_table(pred, "prediction") if pred is not None else None
    rows, prow = _pairs(gt_t, pred_t)
    if obj_ids:
        keep = np.isin(gt_t.obj_id[rows], np.asarray(list(obj_ids)))
        rows, prow = rows[keep], prow[keep]
    ok = np.isfinite(gt_t.R[rows]).all(axis=(1, 2))
    rows, prow = rows[ok], prow[ok]
    if rows.size == 0:
        raise InputError(f"{gt}: no ground-truth instance with a finite rotation to show" + (f" for objects {list(obj_ids)}" if obj_ids else ""))
    one = sym if isinstance(sym, Symmetry) or sym is None else symmetry(sym)
    keys, syms = _panel_keys(gt_t, rows, class_map, one, by)
    key_arr = np.array([str(k) for k in keys])
    order = sorted(syms, key=lambda k: (k if isinstance(k, int) else 0, str(k)))
    return [_instance_panel(gt_t, pred_t, rows[key_arr == str(k)], prow[key_arr == str(k)], syms[k], k, by, axis) for k in order]


def _instance_panel(gt_t: Any, pred_t: Any, rows: np.ndarray, prow: np.ndarray, sym: Symmetry, key: Any, by: str, axis: AxisChoice | str) -> InstancePanel:
    a, b, _ = shown_axis(sym.group, axis)
    Rg = gt_t.R[rows]
    d_gt, psi_gt = direction_inplane(Rg, a, b)
    d_pr = np.full((len(rows), 3), np.nan)
    err = np.full(len(rows), np.nan)
    has = prow >= 0
    if pred_t is not None and has.any():
        Rp = pred_t.R[prow[has]]
        fin = np.isfinite(Rp).all(axis=(1, 2))
        sel = np.flatnonzero(has)[fin]
        d_pr[sel] = Rp[fin] @ a
        err[sel] = np.degrees(visual_distance(Rp[fin], Rg[sel], sym.group))
    objs = sorted(set(gt_t.obj_id[rows].tolist()))
    what = f"object {key}" if by == "object" else sym.title
    if by == "class" and len(objs) <= 12:
        what += f"\nobjects {', '.join(str(o) for o in objs)}"
    elif by == "class":
        what += f"\n{len(objs)} objects"
    return InstancePanel(what, sym, d_gt, psi_gt, d_pr, err, rows)
