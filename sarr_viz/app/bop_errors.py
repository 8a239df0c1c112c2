"""BOP's errors of the predictions panel's instances (``sarr-viz serve --pred P.csv --bop DIR``).

With a BOP dataset folder, the panel's ground truth is the split's ``scene_gt.json`` (as
``eval --bop``), and every instance's matched prediction (the panel's ViVo match, by
minimum-cost assignment of ``e``) gets BOP's errors of that pair:
:func:`~sarr_viz.bop_eval.pair_point_errors` (MSSD in mm, MSPD in px, with the full symmetry
group, exact on continuous axes) and, where asked, :func:`~sarr_viz.bop_eval.pair_vsd` (VSD
per tau: renders each pose once).  These are per-pair errors, not BOP's recall: BOP's
matching (greedy by score, per threshold) may pair an instance with another estimate.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["InstanceBopErrors", "load_bop_ground_truth", "instance_bop_errors", "VSD_SHOWN_TAU"]

VSD_SHOWN_TAU = 0.2
"""The tau of the VSD shown (BOP's plots use 0.2 of the diameter)."""


@dataclass(frozen=True)
class InstanceBopErrors:
    """BOP's errors of each instance of a panel's task (by task position).

    Attributes:
        mssd_mm, mspd_px: ``(K,)`` MSSD (mm) and MSPD (px, the image's own width); nan where
            the instance has no prediction (or a pose is not finite).
        diameter_mm: ``(K,)`` the object's diameter (``models_info.json``).
        vsd: ``(K,)`` VSD at tau :data:`VSD_SHOWN_TAU`, or None where not computed.
        source: where they came from (``"DIR, split train"``).
        delta_mm: VSD's delta (mm) used, where VSD was computed.
    """

    mssd_mm: np.ndarray
    mspd_px: np.ndarray
    diameter_mm: np.ndarray
    vsd: np.ndarray | None
    source: str
    delta_mm: float | None = None

    def values(self, k: int) -> dict[str, float]:
        """``{"mssd_mm", "mspd_px", "diameter_mm"[, "vsd"]}`` of task position ``k``."""
        out = {"mssd_mm": float(self.mssd_mm[k]), "mspd_px": float(self.mspd_px[k]), "diameter_mm": float(self.diameter_mm[k])}
        if self.vsd is not None:
            out["vsd"] = float(self.vsd[k])
        return out

    @staticmethod
    def markdown(values: dict[str, float]) -> str:
        """One line: ``BOP: MSSD = 4.21 mm (3.5 % of the diameter) · MSPD = 2.80 px · VSD (τ 0.2) = 0.132``."""
        if not math.isfinite(values["mssd_mm"]):
            return "BOP: MSSD, MSPD n/a (no prediction)"
        parts = [
            f"MSSD = **{values['mssd_mm']:.2f} mm** ({100.0 * values['mssd_mm'] / values['diameter_mm']:.1f} % of the diameter)",
            f"MSPD = **{values['mspd_px']:.2f} px**",
        ]
        if "vsd" in values:
            parts.append(f"VSD (τ {VSD_SHOWN_TAU:g}) = **{values['vsd']:.3f}**")
        return "BOP: " + " · ".join(parts)


def load_bop_ground_truth(dataset_dir: str | os.PathLike, split: str = "test") -> tuple[Any, Any, Path | None]:
    """The split of a BOP dataset folder, its ground truth as a results table, and its
    ``classes.json`` (None where it has none).

    Raises:
        InputError: what :func:`~sarr_viz.bop_eval.load_bop` raises (missing files, named).
    """
    from ..bop_eval import load_bop  # lazy: models and meshes only where --bop asks

    data = load_bop(dataset_dir, split)
    classes = Path(data.split.root) / "classes.json"
    return data, data.gt_table(), classes if classes.is_file() else None


def instance_bop_errors(data: Any, gt_index: np.ndarray, pred_index: np.ndarray, pred: Any, vsd: bool = False,
                        progress: bool = False) -> InstanceBopErrors:
    """BOP's errors of every instance of a task.

    Args:
        data: the :class:`~sarr_viz.bop_eval.BopData` whose split is the ground truth.
        gt_index: ``(K,)`` each instance's row of the split.
        pred_index: ``(K,)`` its matched prediction's row of ``pred`` (-1: none).
        pred: the predictions (:class:`~sarr_viz.io.bop.PoseTable` with ``t`` in mm).
        vsd: also VSD (renders the poses; slower).
        progress: a progress bar for VSD.
    """
    from ..bop_eval import pair_point_errors, pair_vsd  # lazy: the renderer and models only where --bop asks
    from ..bop_metrics import VSD_TAUS  # lazy: with bop_eval

    gi, pi = np.asarray(gt_index, np.int64), np.asarray(pred_index, np.int64)
    has = np.flatnonzero(pi >= 0)
    mssd_mm, mspd_px = np.full(len(gi), np.nan), np.full(len(gi), np.nan)
    mssd_mm[has] = pair_point_errors(data, pred, gi[has], pi[has], "mssd")
    mspd_px[has] = pair_point_errors(data, pred, gi[has], pi[has], "mspd")
    v = None
    if vsd:
        v = np.full(len(gi), np.nan)
        v[has] = pair_vsd(data, pred, gi[has], pi[has], progress)[:, int(np.argmin(np.abs(np.asarray(VSD_TAUS) - VSD_SHOWN_TAU)))]
    source = f"{data.split.root}, split {Path(data.split.split_dir).name}"
    return InstanceBopErrors(mssd_mm, mspd_px, data.diameters(gi), v, source, data.vsd_delta if vsd else None)
