"""The predictions panel: a ground truth and a prediction CSV, instances sorted by error.

Scoring is :func:`sarr_viz.evaluate.evaluate` (ViVo: every ground-truth instance, predictions
matched by minimum-cost assignment), with the ground truth canonicalized by the objects'
classes (idempotent, so an already canonic ground truth such as the authors' stays as it
is).  For each instance the panel shows the raw ground truth (green), its canonic pose
(orange) and the matched prediction (blue), with ``e`` (the AR_C error against the canonic
ground truth) and ``d_G`` (the symmetry-aware visual distance).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..colors import CANONIC_COLOR, GT_COLOR, PRED_COLOR
from ..errors import InputError

__all__ = ["Instance", "PredictionSet", "load_prediction_set"]


@dataclass(frozen=True)
class Instance:
    """One ground-truth instance with its matched prediction.

    Attributes:
        rank: position in the list (0 = largest error).
        scene_id, im_id, obj_id: the BOP key.
        gt_line: 1-based line in the ground-truth file.
        class_name: the object's symmetry class.
        error_deg: ``e`` against the canonic ground truth (180 where no prediction).
        visual_error_deg: ``d_G`` under the object's symmetry, degrees.
        R_gt, R_gt_canonic, R_pred: ``(3, 3)``; ``R_pred`` is nan where nothing matched.
    """

    rank: int
    scene_id: int
    im_id: int
    obj_id: int
    gt_line: int
    class_name: str
    error_deg: float
    visual_error_deg: float
    R_gt: np.ndarray
    R_gt_canonic: np.ndarray
    R_pred: np.ndarray

    @property
    def has_prediction(self) -> bool:
        return bool(np.all(np.isfinite(self.R_pred)))

    @property
    def label(self) -> str:
        return f"#{self.rank + 1}: scene {self.scene_id} im {self.im_id} obj {self.obj_id} — e {self.error_deg:.1f}°"

    def poses(self) -> list[tuple[str, np.ndarray, tuple[int, int, int]]]:
        out = [("ground truth", self.R_gt, GT_COLOR), ("canonic GT", self.R_gt_canonic, CANONIC_COLOR)]
        if self.has_prediction:
            out.append(("prediction", self.R_pred, PRED_COLOR))
        return out

    def markdown(self) -> str:
        pred = "" if self.has_prediction else " (no prediction: counted as 180°)"
        vis = "n/a" if not math.isfinite(self.visual_error_deg) else f"{self.visual_error_deg:.2f}°"
        return (
            f"**scene {self.scene_id}, image {self.im_id}, object {self.obj_id}** "
            f"(class `{self.class_name}`, ground-truth line {self.gt_line})\n\n"
            f"e (vs canonic GT) = **{self.error_deg:.2f}°**{pred}; d_G (symmetry-aware) = **{vis}**\n\n"
            "green: ground truth · orange: canonic ground truth · blue: prediction"
        )


@dataclass
class PredictionSet:
    """A scored prediction file, instances ordered by error (largest first)."""

    gt_path: Path
    pred_path: Path
    result: Any  # sarr_viz.evaluate.EvalResult
    task: Any  # its ViVo TaskResult
    order: np.ndarray
    R_gt_raw: np.ndarray  # (G, 3, 3) the ground-truth file's rotations
    models: Path | None
    glyph: str | None
    _meshes: dict

    def __len__(self) -> int:
        return len(self.order)

    def instance(self, rank: int) -> Instance:
        k = int(self.order[rank])
        t = self.task
        gi = int(t.gt_index[k])
        pi = int(t.pred_index[k])
        R_pred = self.result.pred.R[pi] if pi >= 0 else np.full((3, 3), np.nan)
        vis = float(t.visual_error_deg[k]) if t.visual_error_deg is not None else math.nan
        cls = str(t.class_name[k]) if t.class_name is not None else "?"
        return Instance(
            rank=int(rank),
            scene_id=int(t.scene_id[k]),
            im_id=int(t.im_id[k]),
            obj_id=int(t.obj_id[k]),
            gt_line=int(t.gt_line[k]),
            class_name=cls,
            error_deg=float(t.error_deg[k]),
            visual_error_deg=vis,
            R_gt=self.R_gt_raw[gi],
            R_gt_canonic=self.result.gt.R[gi],
            R_pred=np.asarray(R_pred, np.float64),
        )

    def labels(self, around: int = 0, window: int = 200) -> list[str]:
        """Dropdown labels of up to ``window`` instances around rank ``around``."""
        lo = max(0, min(int(around) - window // 2, len(self) - window))
        return [self.instance(r).label for r in range(lo, min(lo + window, len(self)))]

    def summary_markdown(self) -> str:
        t = self.task
        ar_s = t.ar_s
        return (
            f"`{self.pred_path.name}` vs `{self.gt_path.name}`: {len(t):,} instances (ViVo), "
            f"{t.n_missing:,} without a prediction. AR_C **{t.ar_c:.1f}**"
            + (f", AR_S **{ar_s:.1f}**" if ar_s is not None else "")
            + f"; mean e {t.mean_error_deg:.1f}°. Sorted by e, largest first."
        )

    def euler_positions(self, space: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Scene positions of every instance's canonic GT and prediction, and which have one."""
        from ..sarr import matrix_to_euler
        from .scene import SCENE_UNITS_PER_DEG, display_angles

        t = self.task
        gt_R = self.result.gt.R[t.gt_index]
        ok = t.pred_index >= 0
        pred_R = np.where(ok[:, None, None], self.result.pred.R[np.maximum(t.pred_index, 0)], np.eye(3))
        ok = ok & np.isfinite(pred_R).all(axis=(1, 2))
        pred_R = np.where(ok[:, None, None], pred_R, np.eye(3))
        gt_pos = display_angles(matrix_to_euler(gt_R), space) * SCENE_UNITS_PER_DEG
        pred_pos = display_angles(matrix_to_euler(pred_R), space) * SCENE_UNITS_PER_DEG
        return gt_pos, pred_pos, ok

    def mesh_for(self, obj_id: int, model: Any, session: Any) -> Any:
        """The mesh of an object: ``models/obj_XXXXXX.ply`` if given, else a glyph."""
        from .state import glyph_from_mesh

        if obj_id in self._meshes:
            return self._meshes[obj_id]
        g = None
        if self.models is not None:
            p = self.models / f"obj_{int(obj_id):06d}.ply"
            if p.is_file():
                from ..geometry import load_mesh

                g = glyph_from_mesh(p.name, load_mesh(p, max_faces=20000), str(p))
        if g is None:
            cls = self.class_for(obj_id)
            g = model.glyph(self.glyph or "auto", cls)
        self._meshes[obj_id] = g
        return g

    def class_for(self, obj_id: int) -> Any:
        t = self.task
        hit = np.flatnonzero(t.obj_id == obj_id)
        from ..symmetry import resolve

        if t.class_name is None or not len(hit):
            return resolve("tless:I")
        name = str(t.class_name[hit[0]])
        kappa = t.class_kappa.get(name)
        try:
            return resolve(name)
        except Exception:
            return resolve(kappa) if kappa else resolve("tless:I")


def load_prediction_set(
    gt: str | os.PathLike,
    pred: str | os.PathLike,
    dataset: str | None = None,
    classes: str | os.PathLike | None = None,
    models: str | os.PathLike | None = None,
    glyph: str | None = None,
) -> PredictionSet:
    """Read, canonicalize and score a ground truth and a prediction file (BOP CSV).

    Args:
        gt, pred: results CSVs (``scene_id,im_id,obj_id,score,R,t,time``).
        dataset: ``"tless"`` or ``"itodd"`` (object classes), or None with ``classes``.
        classes: a JSON class map ``{obj_id: class or kappa}``.
        models: a BOP ``models`` folder (``obj_XXXXXX.ply``) for the meshes.
        glyph: an asset name to draw every object with when ``models`` is not given.

    Raises:
        InputError: unreadable files (file and line named), unknown object ids.
    """
    from ..evaluate import evaluate
    from ..io.bop import read_results
    from ..mapping import ClassMap

    if dataset is None and classes is None:
        raise InputError("choose the objects' classes: a dataset (tless, itodd) or a class map JSON")
    cmap = ClassMap.from_args(dataset=dataset, classes_file=classes)
    gt_table = read_results(gt)
    pred_table = read_results(pred)
    result = evaluate(gt_table, pred_table, cmap, task="vivo", canonicalize_gt=True)
    task = result["vivo"]
    order = task.ranking("c")
    return PredictionSet(
        gt_path=Path(gt),
        pred_path=Path(pred),
        result=result,
        task=task,
        order=order,
        R_gt_raw=gt_table.R,
        models=Path(models) if models else None,
        glyph=glyph,
        _meshes={},
    )
