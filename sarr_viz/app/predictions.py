"""The predictions panel: a ground truth and a prediction CSV, instances sorted by error.

Scoring is :func:`sarr_viz.evaluate.evaluate` (ViVo: every ground-truth instance, predictions
matched by minimum-cost assignment), with the ground truth canonicalized by the objects'
classes (idempotent, so an already canonic ground truth such as the authors' stays as it
is).  For each instance the panel shows the raw ground truth (green), its canonic pose
(orange) and the matched prediction (blue), with ``e`` (the AR_C error against the canonic
ground truth) and ``d_G`` (the symmetry-aware visual distance).  The list can be filtered
to one class (``"class:tless:II"``) or one object (``"object:5"``); ranks count within it.

A lenient load (``lenient=True``: :func:`sarr_viz.io.bop.read_results` and
:func:`sarr_viz.evaluate.evaluate` with ``lenient=True``) reads headerless files in BOP
column order, scores malformed rotations 180 deg, ignores malformed ``t``/``score``/``time``
and drops malformed rows; what it let through is kept in :attr:`PredictionSet.notes` and
shown in the panel.

With a BOP dataset folder (``bop=DIR``, :mod:`sarr_viz.app.bop_errors`) the ground truth is
the split's ``scene_gt.json`` and each instance also shows BOP's errors of its matched pair:
MSSD (mm), MSPD (px) and, with ``vsd=True``, VSD.
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from ..colors import CANONIC_COLOR, GT_COLOR, PRED_COLOR
from ..errors import InputError
from ..evaluate import EvalResult, TaskResult, evaluate
from ..geometry import load_mesh
from ..io.bop import BopReadWarning, filter_targets, read_results, read_targets
from ..mapping import ClassMap
from ..symmetry import SymmetryClass, resolve
from .bop_errors import InstanceBopErrors, instance_bop_errors, load_bop_ground_truth
from .state import Glyph, glyph_from_mesh
from .text import read_report_markdown

__all__ = ["Instance", "PredictionSet", "Overlay", "load_prediction_set", "FILTER_ALL", "OVERLAY_CAP", "check_overlay_args"]

FILTER_ALL = "all"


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
        bop: BOP's errors of the pair (:meth:`~sarr_viz.app.bop_errors.InstanceBopErrors.values`),
            or None where they were not computed.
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
    bop: dict[str, float] | None = None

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
            + ("" if self.bop is None else InstanceBopErrors.markdown(self.bop) + "\n\n")
            + "green: ground truth · orange: canonic ground truth · blue: prediction"
        )


ColorBy = Literal["dG", "e"]
OVERLAY_CAP = 2000  # instances drawn at most by the "all instances" overlay (software WebGL)


@dataclass
class Overlay:
    """What the "all instances" overlay draws (:meth:`PredictionSet.overlay`).

    Attributes:
        R_gt, R_pred: ``(K, 3, 3)`` canonic ground truth and prediction (identity where none).
        ok: ``(K,)`` instances with a prediction.
        value: ``(K,)`` the coloured error in degrees (``d_G`` or ``e``).
        positions: ``(K,)`` instance positions in the task (as :meth:`PredictionSet.filtered`).
        obj_id: ``(K,)`` object ids.
        total: instances that passed the filters before the cap.
        color_by: ``"dG"`` or ``"e"`` (what ``value`` is).
        error_range: the range applied (degrees).
    """

    R_gt: np.ndarray
    R_pred: np.ndarray
    ok: np.ndarray
    value: np.ndarray
    positions: np.ndarray
    obj_id: np.ndarray
    total: int
    color_by: ColorBy
    error_range: tuple[float, float]

    def __len__(self) -> int:
        return len(self.positions)

    @property
    def message(self) -> str:
        """``"showing 2,000 of 6,423 instances (a fixed sample)"``, or all of them."""
        if len(self) < self.total:
            return f"showing {len(self):,} of {self.total:,} instances (a fixed sample)"
        return f"showing all {self.total:,} instances"


def check_overlay_args(error_range: tuple[float, float], cap: int) -> tuple[float, float]:
    """The overlay's error range ``(lo, hi)`` in degrees, after checking it and the cap.

    Raises:
        InputError: an empty or inverted range, or one outside 0..180; a cap below 1.
    """
    lo, hi = (float(v) for v in error_range)
    if not (0.0 <= lo <= hi <= 180.0):
        raise InputError(f"error range must satisfy 0 <= low <= high <= 180 degrees, got {lo:g}..{hi:g}")
    if int(cap) < 1:
        raise InputError(f"the overlay cap must be at least 1 instance, got {cap}")
    return lo, hi


@dataclass
class PredictionSet:
    """A scored prediction file, instances ordered by error (largest first).

    Attributes:
        gt_path, pred_path: the files read; ``targets_path`` the BOP targets file, if any.
        result: the :class:`~sarr_viz.evaluate.EvalResult`; ``task`` its ViVo part.
        order: ``(K,)`` instance positions in ``task``, largest error first.
        R_gt_raw: ``(G, 3, 3)`` the ground-truth rotations as read (rows of ``result.gt``).
        models: a BOP models folder for the meshes; ``glyph`` an asset to draw otherwise.
        bop: BOP's errors of every instance (``bop=DIR``), or None.
        lenient: whether the files were read leniently; ``notes``: what was let through or
            warned about (each file's :meth:`~sarr_viz.io.bop.ReadReport.summary`, then the
            scoring's warnings).
    """

    gt_path: Path
    pred_path: Path
    result: EvalResult
    task: TaskResult
    order: np.ndarray
    R_gt_raw: np.ndarray
    models: Path | None
    glyph: str | None
    targets_path: Path | None = None
    lenient: bool = False
    notes: list[str] = field(default_factory=list)
    bop: InstanceBopErrors | None = None
    _meshes: dict = field(default_factory=dict)
    _orders: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.order)

    # -- filters -------------------------------------------------------------------------
    def filters(self) -> list[str]:
        """``"all"``, then ``"class:NAME"`` per class present, then ``"object:ID"`` per object."""
        t = self.task
        out = [FILTER_ALL]
        if t.class_name is not None:
            out += [f"class:{c}" for c in sorted(set(str(c) for c in t.class_name))]
        out += [f"object:{int(o)}" for o in sorted(set(int(o) for o in t.obj_id))]
        return out

    def filtered(self, which: str = FILTER_ALL) -> np.ndarray:
        """Instance positions (largest error first) that pass a filter; InputError if unknown."""
        if which in self._orders:
            return self._orders[which]
        t = self.task
        kind, _, value = which.partition(":")
        if which == FILTER_ALL:
            keep = np.ones(len(self.order), bool)
        elif kind == "class" and t.class_name is not None:
            keep = np.asarray(t.class_name, dtype=str)[self.order] == value
        elif kind == "object" and value.lstrip("-").isdigit():
            keep = t.obj_id[self.order] == int(value)
        else:
            raise InputError(f"unknown filter {which!r}; use all, class:NAME or object:ID")
        self._orders[which] = self.order[keep]
        return self._orders[which]

    def count(self, which: str = FILTER_ALL) -> int:
        return len(self.filtered(which))

    # -- instances -----------------------------------------------------------------------
    def instance(self, rank: int, which: str = FILTER_ALL) -> Instance:
        """Instance ``rank`` (0 = largest error) of the filtered list."""
        k = int(self.filtered(which)[rank])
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
            bop=None if self.bop is None else self.bop.values(k),
        )

    def labels(self, around: int = 0, which: str = FILTER_ALL, window: int = 200) -> list[str]:
        """Dropdown labels of up to ``window`` instances around rank ``around``."""
        n = self.count(which)
        lo = max(0, min(int(around) - window // 2, n - window))
        return [self.instance(r, which).label for r in range(lo, min(lo + window, n))]

    def summary_markdown(self, which: str = FILTER_ALL) -> str:
        t = self.task
        ar_s = t.ar_s
        shown = "" if which == FILTER_ALL else f" Showing {self.count(which):,} ({which})."
        targets = f" Targets: `{self.targets_path.name}`." if self.targets_path else ""
        return (
            f"`{self.pred_path.name}` vs `{self.gt_path.name}`: {len(t):,} instances (ViVo), "
            f"{t.n_missing:,} without a prediction. AR_C **{t.ar_c:.1f}**"
            + (f", AR_S **{ar_s:.1f}**" if ar_s is not None else "")
            + f"; mean e {t.mean_error_deg:.1f}°. Sorted by e, largest first.{targets}{shown}"
            + ("" if self.bop is None else f" BOP errors of each match ({'MSSD, MSPD, VSD' if self.bop.vsd is not None else 'MSSD, MSPD'}) "
               f"from `{self.bop.source}`.")
            + ("" if not self.notes else "\n\n" + read_report_markdown(self.notes))
        )

    def _pairs(self, k: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Canonic GT and prediction ``(K, 3, 3)`` (identity where none) and ``ok`` of positions ``k``."""
        t = self.task
        gt_R = self.result.gt.R[t.gt_index[k]]
        pi = t.pred_index[k]
        ok = pi >= 0
        pred_R = np.where(ok[:, None, None], self.result.pred.R[np.maximum(pi, 0)], np.eye(3))
        ok = ok & np.isfinite(pred_R).all(axis=(1, 2))
        return gt_R, np.where(ok[:, None, None], pred_R, np.eye(3)), ok

    def overlay(
        self,
        which: str = FILTER_ALL,
        color_by: ColorBy = "dG",
        error_range: tuple[float, float] = (0.0, 180.0),
        cap: int = OVERLAY_CAP,
    ) -> Overlay:
        """The "all instances" overlay: the filtered instances whose coloured error lies in
        ``error_range`` (degrees, both ends included), at most ``cap`` of them.

        Above the cap, ``cap`` instances are sampled (seeded, so the same every time; kept in
        the list's order) and :attr:`Overlay.message` says so ("showing 2,000 of 6,423").
        ``color_by="dG"`` needs the objects' classes (:attr:`has_dg`); it falls back to ``e``.

        Raises:
            InputError: an unknown filter, an empty or inverted range, a cap below 1.
        """
        lo, hi = check_overlay_args(error_range, cap)
        color_by = "dG" if color_by == "dG" and self.has_dg else "e"
        t = self.task
        pos = self.filtered(which)
        src = t.visual_error_deg if color_by == "dG" and t.visual_error_deg is not None else t.error_deg
        value = np.asarray(src[pos], np.float64)
        inside = (value >= lo) & (value <= hi)
        pos, value = pos[inside], value[inside]
        total = len(pos)
        if total > cap:
            pick = np.sort(np.random.default_rng(0).choice(total, int(cap), replace=False))
            pos, value = pos[pick], value[pick]
        gt_R, pred_R, ok = self._pairs(pos)
        return Overlay(gt_R, pred_R, ok, value, pos, np.asarray(t.obj_id[pos], np.int64), total, color_by, (lo, hi))

    @property
    def has_dg(self) -> bool:
        """Whether ``d_G`` is known (the objects' classes were given)."""
        return self.task.visual_error_deg is not None

    def mesh_for(self, obj_id: int, model: Any) -> Glyph:
        """The mesh of an object: ``models/obj_XXXXXX.ply`` if given, else a glyph."""
        if obj_id in self._meshes:
            return self._meshes[obj_id]
        g = None
        if self.models is not None:
            p = self.models / f"obj_{int(obj_id):06d}.ply"
            if p.is_file():
                g = glyph_from_mesh(p.name, load_mesh(p, max_faces=20000), str(p))
        if g is None:
            g = model.glyph(self.glyph or "auto", self.class_for(obj_id))
        self._meshes[obj_id] = g
        return g

    def class_for(self, obj_id: int) -> SymmetryClass:
        t = self.task
        hit = np.flatnonzero(t.obj_id == obj_id)
        if t.class_name is None or not len(hit):
            return resolve("tless:I")
        name = str(t.class_name[hit[0]])
        kappa = t.class_kappa.get(name)
        try:
            return resolve(name)
        except Exception:
            return resolve(kappa) if kappa else resolve("tless:I")


def load_prediction_set(
    gt: str | os.PathLike | None,
    pred: str | os.PathLike,
    dataset: str | None = None,
    classes: str | os.PathLike | None = None,
    models: str | os.PathLike | None = None,
    glyph: str | None = None,
    targets: str | os.PathLike | None = None,
    lenient: bool = False,
    bop: str | os.PathLike | None = None,
    split: str = "test",
    vsd: bool = False,
) -> PredictionSet:
    """Read, canonicalize and score a ground truth and a prediction file (BOP CSV).

    Args:
        gt, pred: results CSVs (``scene_id,im_id,obj_id,score,R,t,time``); ``gt`` None with ``bop``.
        dataset: ``"tless"`` or ``"itodd"`` (object classes), or None with ``classes``.
        classes: a JSON class map ``{obj_id: class or kappa}``.
        models: a BOP ``models`` folder (``obj_XXXXXX.ply``) for the meshes.
        glyph: an asset name to draw every object with when ``models`` is not given.
        targets: a BOP ``test_targets_*.json``: score only the ground-truth instances it
            lists (the first ``inst_count`` rows per key, in file order).
        lenient: read what can be read and score the rest 180 deg (module docstring); the
            set's ``notes`` say what was let through, with files and lines.
        bop: a BOP dataset folder: the ground truth is its ``split``'s ``scene_gt.json`` (no
            ``gt``), the classes default to its ``classes.json``, the meshes to its models, and
            each instance gets MSSD and MSPD (and VSD with ``vsd``) of its matched prediction.
        split: the split folder of ``bop``.
        vsd: with ``bop``, also VSD (renders each pose once).

    Raises:
        InputError: unreadable files (file and line named), unknown object ids; ``gt`` and
            ``bop`` both or neither given; ``targets`` or ``vsd`` with ``bop`` / without it.
    """
    data, gt_table = None, None
    if bop is not None:
        if gt is not None or targets is not None:
            raise InputError("--bop takes the ground truth from the split's scene_gt.json: no --gt or --targets with it")
        data, gt_table, bop_classes = load_bop_ground_truth(bop, split)
        classes = classes if classes is not None or dataset is not None else bop_classes
        models = models if models is not None else data.models_dir
    elif gt is None:
        raise InputError("give the ground truth: a ground-truth CSV, or a BOP dataset folder (--bop DIR)")
    elif vsd:
        raise InputError("VSD needs a BOP dataset folder (--bop DIR): its depth images and models")
    if dataset is None and classes is None:
        raise InputError("choose the objects' classes: a dataset (tless, itodd) or a class map JSON")
    cmap = ClassMap.from_args(dataset=dataset, classes_file=classes)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BopReadWarning)  # summarised in the set's notes instead
        if gt_table is None:
            gt_table = read_results(gt, lenient=lenient)  # type: ignore[arg-type]
        pred_table = read_results(pred, lenient=lenient)
    if targets is not None:
        gt_table = filter_targets(gt_table, read_targets(targets), order="file")
    result = evaluate(gt_table, pred_table, cmap, task="vivo", canonicalize_gt=True, lenient=lenient)
    task = result["vivo"]
    errors = None if data is None else instance_bop_errors(data, task.gt_index, task.pred_index, result.pred, vsd)
    return PredictionSet(
        gt_path=Path(gt) if gt is not None else Path(data.split.split_dir),  # type: ignore[union-attr]
        pred_path=Path(pred),
        result=result,
        task=task,
        order=task.ranking("c"),
        R_gt_raw=gt_table.R,
        models=Path(models) if models else None,
        glyph=glyph,
        targets_path=Path(targets) if targets else None,
        lenient=lenient,
        notes=list(result.warnings),
        bop=errors,
    )
