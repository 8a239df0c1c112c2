"""``sarr-viz eval --bop``: AR_VSD, AR_MSSD, AR_MSPD and AR_BOP on a BOP dataset split.

The BOP-19 semantics (the BOP toolkit's ``eval_bop19_pose.py``, ``eval_calc_errors.py`` and
``eval_calc_scores.py``), on the errors of :mod:`sarr_viz.bop_metrics`:

* The ground truth is the split's ``scene_gt.json``; every instance is a target (no targets
  file: ``inst_count`` = the instances of the object in the image, all valid).
* Per ``(scene_id, im_id, obj_id)``, the estimates are ranked by score (highest first, ties
  in file order) and the top ``n`` kept: ``n`` = the instances of the key (ViVo, BOP's
  ``n_top = -1``) or 1 (SiSo, ``n_top = 1``).  Each kept estimate gets an error against every
  ground-truth instance of its key.
* **Matching, per threshold** (``pose_matching.match_poses``): in order of decreasing score,
  an estimate takes the not yet matched instance with the lowest error below the threshold
  (the first such instance on ties).  So the matching differs from AR_C's minimum-cost
  assignment: greedy by score, redone at every threshold, and an estimate over the threshold
  matches nothing.
* Recall at a threshold = matched instances / targets (ViVo: every instance; SiSo: one per
  key).  AR_MSSD: thresholds 0.05..0.5 of the diameter; AR_MSPD: 5..50 px at 640 px width
  (errors scaled by ``640 / width``); AR_VSD: the mean over taus 0.05..0.5 and thresholds
  0.05..0.5 (100 recalls).  AR_BOP = their mean.  All in percent; per object the same over
  its instances (BOP's ``obj_recalls``).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Mapping

import numpy as np

from .bop_metrics import (
    MSPD_THRESHOLDS_PX,
    MSSD_THRESHOLDS,
    VSD_DELTA_DEFAULT_MM,
    VSD_DELTAS_MM,
    VSD_TAUS,
    SymmetrySet,
    listed_entry,
    mspd,
    mssd,
    vsd,
)
from .errors import InputError
from .evaluate import EvalResult, TableLike, evaluate
from .geometry import load_mesh
from .io.bop import PoseTable, read_results
from .io.bop_dataset import SplitIndex, find_models_info, image_path, read_depth, read_models_info, read_split
from .io.jsonfile import write_json
from .io.models_info import symmetry_from_entry
from .mapping import ClassMap
from .metrics import group_keys
from .render import get_renderer, projected_boxes, render_depth_crops

__all__ = ["BopData", "BopScores", "BopEvalResult", "load_bop", "bop_scores", "evaluate_bop", "bop_match", "METRICS",
           "check_vsd_delta", "pair_point_errors", "pair_vsd"]

Metric = Literal["vsd", "mssd", "mspd"]
METRICS: tuple[Metric, ...] = ("vsd", "mssd", "mspd")
METRIC_TITLES = {"vsd": "AR_VSD", "mssd": "AR_MSSD", "mspd": "AR_MSPD"}


@dataclass
class BopData:
    """A BOP split with what its errors need.

    Attributes:
        split: every ground-truth instance (:func:`~sarr_viz.io.bop_dataset.read_split`).
        models_info: ``{obj_id: entry}`` of ``models_info.json`` (diameter, symmetries).
        models_dir: the folder of ``obj_<id:06d>.ply``.
        name: the dataset's name (the root folder's), which picks the VSD delta.
        delta_mm: a VSD delta (mm) that overrides the one the name picks, or None.
    """

    split: SplitIndex
    models_info: dict[int, dict]
    models_dir: Path
    name: str
    info_path: Path | None = None
    delta_mm: float | None = None
    _meshes: dict[int, Any] = field(default_factory=dict, repr=False)
    _symmetries: dict[int, SymmetrySet] = field(default_factory=dict, repr=False)

    def gt_table(self) -> PoseTable:
        """The ground truth as a results table (score = visible fraction, where known)."""
        s = self.split
        path = str(s.split_dir / "<scene>" / "scene_gt.json")
        return PoseTable(scene_id=s.scene_id, im_id=s.im_id, obj_id=s.obj_id, R=s.R, score=s.visib_fract, t=s.t, path=path)

    def mesh(self, oid: int) -> Any:
        """The model of an object (loaded once)."""
        if oid not in self._meshes:
            self._meshes[oid] = load_mesh(self.models_dir / f"obj_{oid:06d}.ply")
        return self._meshes[oid]

    def symmetry(self, oid: int) -> SymmetrySet:
        """An object's symmetries (loaded once), about the fixed point that
        :func:`~sarr_viz.io.models_info.symmetry_from_entry` finds and checks.

        Raises:
            InputError: a malformed annotation or one without a common fixed point, naming
                ``models_info.json`` and the object.
        """
        if oid not in self._symmetries:
            source = str(self.info_path or self.models_dir / "models_info.json")
            found = symmetry_from_entry(oid, listed_entry(self.models_info[oid]), source)
            self._symmetries[oid] = SymmetrySet.from_group(found.group, found.centre_mm)
        return self._symmetries[oid]

    def diameters(self, rows: np.ndarray) -> np.ndarray:
        """``(P,)`` the diameter (mm, ``models_info.json``) of the object of each ground-truth row."""
        oids, inv = np.unique(self.split.obj_id[np.asarray(rows, np.int64)], return_inverse=True)
        return np.array([float(self.models_info[int(o)]["diameter"]) for o in oids.tolist()], np.float64)[inv.reshape(-1)]

    @property
    def vsd_delta(self) -> float:
        """The VSD tolerance (mm): :attr:`delta_mm` where given, else BOP-19's for this dataset
        (15 for a dataset BOP does not list)."""
        if self.delta_mm is not None:
            return float(self.delta_mm)
        return VSD_DELTAS_MM.get(self.name.split("_")[0].lower(), VSD_DELTA_DEFAULT_MM)


def check_vsd_delta(value: Any) -> float:
    """A VSD delta (mm) given by the user: a positive finite number.

    Raises:
        InputError: anything else, naming the value.
    """
    try:
        delta = float(value)
    except (TypeError, ValueError):
        raise InputError(f"--vsd-delta {value}: not a number (a tolerance in mm, e.g. 15)") from None
    if not (math.isfinite(delta) and delta > 0):
        raise InputError(f"--vsd-delta {value}: must be a positive finite tolerance in mm (e.g. 15)")
    return delta


def load_bop(dataset_dir: str | os.PathLike, split: str = "test", models_info: str | os.PathLike | None = None,
             models: str | os.PathLike | None = None, vsd_delta: float | None = None) -> BopData:
    """Read a BOP split and check that every object has its model and ``models_info`` entry.

    ``vsd_delta`` (mm, positive finite) overrides the VSD delta the dataset's name picks.

    Raises:
        InputError: a missing split, camera file, ``models_info.json`` or model file (one line
            naming the file); a ``vsd_delta`` that is not a positive finite number.
    """
    delta = None if vsd_delta is None else check_vsd_delta(vsd_delta)
    idx = read_split(dataset_dir, split)
    info_path = Path(models_info) if models_info is not None else find_models_info(idx.root)
    if info_path is None:
        raise InputError(f"{Path(idx.root) / 'models' / 'models_info.json'}: missing (give --models-info FILE)")
    if not info_path.is_file():
        raise InputError(f"{info_path}: no such models_info.json")
    info = read_models_info(info_path)
    models_dir = Path(models) if models is not None else info_path.parent
    for oid in np.unique(idx.obj_id).tolist():
        if oid not in info:
            raise InputError(f"{info_path}: no entry for obj_id {oid} (an object of {idx.split_dir})")
        ply = models_dir / f"obj_{oid:06d}.ply"
        if not ply.is_file():
            raise InputError(f"{ply}: missing (the model of obj_id {oid}; give --models DIR)")
    data = BopData(idx, info, models_dir, Path(idx.root).resolve().name, info_path, delta)
    for oid in np.unique(idx.obj_id).tolist():
        data.symmetry(oid)  # a bad annotation fails here, before any scoring
    return data


# --------------------------------------------------------------------------------------
# Pairs of estimates and ground truths


@dataclass
class _Pairs:
    """Every (kept estimate, instance of its key) pair; ``rank`` = the estimate's score rank."""

    gt: np.ndarray
    pred: np.ndarray
    rank: np.ndarray


def _kept_estimates(pred: PoseTable, pred_group: np.ndarray, n_top: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows of the estimates kept per group (top ``n_top[group]`` by score) and their ranks."""
    rows = np.flatnonzero(pred_group >= 0)
    score = np.where(np.isnan(pred.score[rows]), -np.inf, pred.score[rows])
    order = rows[np.lexsort((rows, -score, pred_group[rows]))]
    g = pred_group[order]
    start = np.flatnonzero(np.r_[True, g[1:] != g[:-1]])
    rank = np.arange(len(order)) - np.repeat(start, np.diff(np.r_[start, len(order)]))
    keep = rank < n_top[g]
    return order[keep], rank[keep]


def _pairs(gt_group: np.ndarray, pred: PoseTable, pred_group: np.ndarray, n_groups: int, task: str) -> _Pairs:
    n_inst = np.bincount(gt_group, minlength=n_groups)
    rows, rank = _kept_estimates(pred, pred_group, n_inst if task == "vivo" else np.ones(n_groups, np.int64))
    gt_order = np.argsort(gt_group, kind="stable")
    gt_start = np.r_[0, np.cumsum(n_inst)[:-1]]
    cnt = n_inst[pred_group[rows]]
    offs = np.arange(int(cnt.sum())) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    gt_rows = gt_order[np.repeat(gt_start[pred_group[rows]], cnt) + offs]
    return _Pairs(gt_rows, np.repeat(rows, cnt), np.repeat(rank, cnt))


# --------------------------------------------------------------------------------------
# Errors of the pairs (normalised as BOP thresholds them)


def pair_point_errors(data: BopData, pred: PoseTable, gi: np.ndarray, pi: np.ndarray, metric: Metric) -> np.ndarray:
    """MSSD or MSPD of estimates ``pred[pi]`` against ground-truth instances ``data.split[gi]``.

    Args:
        data: the split (models, symmetries, cameras).
        pred: the estimates (``R``, ``t`` in mm).
        gi, pi: ``(P,)`` ground-truth rows of ``data.split`` and estimate rows of ``pred``.
        metric: ``"mssd"`` or ``"mspd"``.

    Returns:
        ``(P,)`` MSSD in mm or MSPD in px of the instance's own image (not normalised);
        nan where a pose is not finite.
    """
    s = data.split
    gi, pi = np.asarray(gi, np.int64), np.asarray(pi, np.int64)
    out = np.full(len(gi), np.nan)
    for oid in np.unique(s.obj_id[gi]).tolist():
        sel = np.flatnonzero(s.obj_id[gi] == oid)
        g, q = gi[sel], pi[sel]
        sym = data.symmetry(oid)
        pts = np.asarray(data.mesh(oid).vertices, np.float64)
        if metric == "mssd":
            out[sel] = mssd(pred.R[q], pred.t[q], s.R[g], s.t[g], pts, sym)
        else:
            out[sel] = mspd(pred.R[q], pred.t[q], s.R[g], s.t[g], s.K[g], pts, sym)
    return out


def _point_errors(data: BopData, pred: PoseTable, p: _Pairs, metric: Metric) -> np.ndarray:
    """``(P,)`` MSSD / diameter or MSPD x 640 / width of every pair (inf where not finite)."""
    e = pair_point_errors(data, pred, p.gt, p.pred, metric)
    e = e / data.diameters(p.gt) if metric == "mssd" else e * (640.0 / _image_width(data, p.gt))
    return np.where(np.isfinite(e), e, np.inf)


def _image_width(data: BopData, gi: np.ndarray) -> np.ndarray:
    """The width of each instance's image: its scene's first depth image's (else ``2 cx + 1``)."""
    s = data.split
    width = 2.0 * s.K[gi, 0, 2] + 1.0
    for sid in np.unique(s.scene_id[gi]).tolist():
        first = int(gi[np.flatnonzero(s.scene_id[gi] == sid)[0]])
        path = image_path(s.scene_dir(first), "depth", int(s.im_id[first]))
        if path.is_file():
            width[s.scene_id[gi] == sid] = read_depth(path).shape[1]
    return width


_CHUNK_IMAGES = 64


def _depth_images(data: BopData, rows: np.ndarray) -> list[np.ndarray]:
    """The test depth (mm) of each ground-truth row's image, each file read once."""
    s = data.split
    cache: dict[tuple[int, int], np.ndarray] = {}
    out = []
    for g in rows.tolist():
        key = (int(s.scene_id[g]), int(s.im_id[g]))
        if key not in cache:
            path = image_path(s.scene_dir(g), "depth", key[1])
            if not path.is_file():
                raise InputError(f"{path}: missing (the depth image VSD needs)")
            cache[key] = read_depth(path, float(s.depth_scale[g]))
        out.append(cache[key])
    return out


def _render_poses(data: BopData, oid: np.ndarray, R: np.ndarray, t: np.ndarray, K: np.ndarray,
                  size: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """Depth of each pose rendered in its own image, as ``(n, 4)`` clipped boxes and their crops.

    Poses whose whole projection is near the image go into one atlas
    (:func:`~sarr_viz.render.render_depth_crops`); the others (behind the camera, far off)
    are rendered full size.
    """
    n = len(oid)
    unclipped = np.zeros((n, 4), np.int64)
    for o in np.unique(oid).tolist():
        i = np.flatnonzero(oid == o)
        unclipped[i] = projected_boxes(data.mesh(o).vertices, R[i], t[i], K[i], 1, 1, clip=False)
    W, H = size[:, 0], size[:, 1]
    full = np.stack([W, H, W, H], 1)
    clipped = np.clip(unclipped, 0, full)
    clipped[:, 2:] = np.maximum(clipped[:, 2:], clipped[:, :2])
    near = ((unclipped[:, :2] > -2 * size) & (unclipped[:, 2:] < 3 * size)).all(axis=1) & (unclipped[:, 2:] - unclipped[:, :2] < 2048).all(axis=1)
    crops: list[np.ndarray] = [np.zeros((0, 0), np.float32)] * n
    atlas = np.flatnonzero(near & (clipped[:, 2:] > clipped[:, :2]).all(axis=1))
    for k, c in zip(atlas.tolist(), render_depth_crops([(data.mesh(int(oid[k])), R[k], t[k], K[k], unclipped[k]) for k in atlas])):
        x0, y0, x1, y1 = clipped[k] - np.tile(unclipped[k, :2], 2)
        crops[k] = c[y0:y1, x0:x1]
    for k in np.flatnonzero(~near).tolist():
        d = get_renderer(int(W[k]), int(H[k])).render_depth(data.mesh(int(oid[k])), R[k], t[k], K[k])
        x0, y0, x1, y1 = clipped[k]
        crops[k] = d[y0:y1, x0:x1]
    return clipped, crops


def _paste(box: np.ndarray, crop: np.ndarray, win: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """A crop at ``box`` (image pixels) inside a window at ``win[:2]`` of ``shape`` (rows, cols)."""
    out = np.zeros(shape, np.float32)
    x0, y0 = box[0] - win[0], box[1] - win[1]
    h, w = crop.shape
    if h and w:
        out[y0:y0 + h, x0:x0 + w] = crop
    return out


def _vsd_chunk(data: BopData, pred: PoseTable, gi: np.ndarray, pi: np.ndarray) -> np.ndarray:
    """VSD of pairs ``(gi, pi)`` (finite estimates), the pairs of each image size together
    (one window size per call of :func:`_vsd_one_size`)."""
    depths = _depth_images(data, gi)
    shapes = np.array([d.shape for d in depths], np.int64).reshape(-1, 2)
    _, size_of_pair = np.unique(shapes, axis=0, return_inverse=True)
    out = np.ones((len(gi), len(VSD_TAUS)))
    for k in np.unique(size_of_pair).tolist():
        sel = np.flatnonzero(size_of_pair.reshape(-1) == k)
        out[sel] = _vsd_one_size(data, pred, gi[sel], pi[sel], [depths[j] for j in sel.tolist()])
    return out


def _vsd_one_size(data: BopData, pred: PoseTable, gi: np.ndarray, pi: np.ndarray, depths: list[np.ndarray]) -> np.ndarray:
    """VSD of pairs ``(gi, pi)`` whose test depth images (``depths``) have one size: each pose
    rendered once, in crops; the error computed on the window holding both renders (no other
    pixel counts)."""
    s = data.split
    size_of = {int(g): (d.shape[1], d.shape[0]) for g, d in zip(gi.tolist(), depths)}
    ug, ug_inv = np.unique(gi, return_inverse=True)
    up, up_inv = np.unique(pi, return_inverse=True)
    sizes_p = np.array([size_of[int(gi[np.flatnonzero(pi == q)[0]])] for q in up.tolist()], np.int64).reshape(-1, 2)
    first_gt_of_p = np.array([gi[np.flatnonzero(pi == q)[0]] for q in up.tolist()], np.int64)
    # The ground truths' and the estimates' renders together: one atlas pass for both.
    box, crop = _render_poses(data, np.r_[s.obj_id[ug], pred.obj_id[up]], np.concatenate([s.R[ug], pred.R[up]]),
                              np.concatenate([s.t[ug], pred.t[up]]), np.concatenate([s.K[ug], s.K[first_gt_of_p]]),
                              np.concatenate([np.array([size_of[int(g)] for g in ug.tolist()], np.int64).reshape(-1, 2), sizes_p]))
    gbox, gcrop, pbox, pcrop = box[:len(ug)], crop[:len(ug)], box[len(ug):], crop[len(ug):]
    a, b = gbox[ug_inv.reshape(-1)], pbox[up_inv.reshape(-1)]
    seen = np.all(b[:, 2:] > b[:, :2], axis=1)[:, None]  # an estimate seen in its image
    lo = np.minimum(a[:, :2], np.where(seen, b[:, :2], a[:, :2]))
    hi = np.maximum(a[:, 2:], np.where(seen, b[:, 2:], a[:, 2:]))
    img = np.array([d.shape[::-1] for d in depths], np.int64)
    wh = np.minimum(np.max(hi - lo, axis=0), img.min(axis=0))  # one window size for the chunk
    x0y0 = np.clip(np.minimum(lo, hi - wh), 0, img - wh)
    win = np.concatenate([x0y0, x0y0 + wh], 1)
    shape = (int(wh[1]), int(wh[0]))
    test = np.stack([d[w[1]:w[3], w[0]:w[2]] for d, w in zip(depths, win)])
    d_gt = np.stack([_paste(gbox[j], gcrop[j], w, shape) for j, w in zip(ug_inv.reshape(-1).tolist(), win)])
    d_est = np.stack([_paste(pbox[j], pcrop[j], w, shape) for j, w in zip(up_inv.reshape(-1).tolist(), win)])
    K = s.K[gi].copy()
    K[:, 0, 2] -= win[:, 0]
    K[:, 1, 2] -= win[:, 1]
    return vsd(test, d_est, d_gt, K, data.vsd_delta, data.diameters(gi))


def _vsd_errors(data: BopData, pred: PoseTable, p: _Pairs, progress: bool) -> np.ndarray:
    """``(P, len(VSD_TAUS))`` VSD of every pair, in chunks of images of one size (1 where the
    estimate is not finite)."""
    from tqdm import tqdm

    s = data.split
    out = np.ones((len(p.gt), len(VSD_TAUS)))
    ok = np.flatnonzero(np.isfinite(pred.R[p.pred]).all(axis=(1, 2)) & np.isfinite(pred.t[p.pred]).all(axis=1))
    img = s.scene_id[p.gt[ok]] * (int(s.im_id.max()) + 1) + s.im_id[p.gt[ok]]
    images = np.unique(img)
    chunks = [images[i:i + _CHUNK_IMAGES] for i in range(0, len(images), _CHUNK_IMAGES)]
    with tqdm(total=len(images), desc="VSD", unit="img", disable=not progress or len(images) < 50, dynamic_ncols=True) as bar:
        for chunk in chunks:
            sel = ok[np.isin(img, chunk)]
            out[sel] = _vsd_chunk(data, pred, p.gt[sel], p.pred[sel])
            bar.update(len(chunk))
    return out


def pair_vsd(data: BopData, pred: PoseTable, gi: np.ndarray, pi: np.ndarray, progress: bool = False) -> np.ndarray:
    """``(P, len(VSD_TAUS))`` VSD of estimates ``pred[pi]`` against ground-truth rows ``gi`` (each
    pose rendered once; 1 where an estimate is not finite)."""
    gi, pi = np.asarray(gi, np.int64), np.asarray(pi, np.int64)
    return _vsd_errors(data, pred, _Pairs(gi, pi, np.zeros(len(gi), np.int64)), progress)


# --------------------------------------------------------------------------------------
# Matching and recall


def bop_match(pair_gt: np.ndarray, pair_pred: np.ndarray, pair_rank: np.ndarray, errors: np.ndarray,
              thresholds: np.ndarray, n_gt: int) -> np.ndarray:
    """BOP's greedy matching, for every setting at once.

    Args:
        pair_gt, pair_pred, pair_rank: ``(P,)`` the pairs (an estimate's rank: its place by
            score within its key, 0 = highest).
        errors: ``(P, S)`` the error of each pair under each setting.
        thresholds: ``(S,)`` the threshold of each setting (an error must be strictly below).
        n_gt: number of ground-truth instances.

    Returns:
        ``(n_gt, S)`` bool: whether each instance is matched under each setting.  Rank by
        rank (vectorised over keys and settings), each estimate takes the unmatched instance
        with the lowest error below the threshold, the first pair on ties.
    """
    matched = np.zeros((n_gt, errors.shape[1]), bool)
    order = np.lexsort((pair_gt, pair_pred))  # pairs grouped by estimate, instances in row order
    pg, pp, pr, err = pair_gt[order], pair_pred[order], pair_rank[order], errors[order]
    for r in range(int(pr.max()) + 1 if len(pr) else 0):
        sel = np.flatnonzero(pr == r)
        if sel.size == 0:
            continue
        cost = np.where((err[sel] < thresholds) & ~matched[pg[sel]], err[sel], np.inf)
        est = pp[sel]
        start = np.flatnonzero(np.r_[True, est[1:] != est[:-1]])
        best = np.minimum.reduceat(cost, start, axis=0)  # (E, S)
        seg = np.repeat(np.arange(len(start)), np.diff(np.r_[start, len(sel)]))
        is_best = (cost == best[seg]) & np.isfinite(cost)
        # The first best pair of each estimate: no earlier best pair in its segment.
        before = np.cumsum(is_best, axis=0) - is_best
        first = is_best & (before == (before[start][seg]))
        rows, cols = np.nonzero(first)
        matched[pg[sel][rows], cols] = True
    return matched


def _settings(metric: Metric, errors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(P, S)`` errors and ``(S,)`` thresholds of every (tau,) threshold setting of a metric."""
    if metric == "vsd":
        th = np.asarray(VSD_TAUS)  # BOP-19: the VSD thresholds are the taus' values
        return np.repeat(errors, len(th), axis=1), np.tile(th, errors.shape[1])
    th = np.asarray(MSSD_THRESHOLDS if metric == "mssd" else MSPD_THRESHOLDS_PX)
    return np.repeat(errors[:, None], len(th), axis=1), th


@dataclass
class BopScores:
    """BOP-19 recalls of one task.

    Attributes:
        task: ``"siso"`` or ``"vivo"``.
        obj_id: ``(N,)`` the object of every ground-truth instance.
        target: ``(N,)`` the instances counted as targets (ViVo: all; SiSo: one per key, its
            first; the key's estimate may match any of its instances).
        matched: ``{metric: (N, S) bool}`` per setting.
        best_error: ``{metric: (N,)}`` the lowest normalised error of any kept estimate
            against each instance (VSD at tau 0.2, as in the BOP papers' plots; inf for none).
    """

    task: str
    obj_id: np.ndarray
    target: np.ndarray
    matched: dict[str, np.ndarray]
    best_error: dict[str, np.ndarray]
    pairs: _Pairs | None = field(default=None, repr=False)
    errors: dict[str, np.ndarray] | None = field(default=None, repr=False)

    def recall_curve(self, metric: str, thresholds: Any) -> np.ndarray:
        """``(T,)`` recall (fraction) of ``metric`` at each threshold, by BOP's matching redone at
        each one (VSD: the mean over the taus, as AR_VSD averages them).

        Raises:
            ValueError: scores made without their pairs and errors (``bop_scores`` keeps them).
        """
        if self.pairs is None or self.errors is None:
            raise ValueError("these scores were made without their pairs and errors")
        th = np.asarray(thresholds, np.float64).reshape(-1)
        e = self.errors[metric]
        if metric == "vsd":
            err, ths = np.repeat(e, len(th), axis=1), np.tile(th, e.shape[1])
        else:
            err, ths = np.repeat(e[:, None], len(th), axis=1), th
        m = bop_match(self.pairs.gt, self.pairs.pred, self.pairs.rank, err, ths, len(self.obj_id))
        return (m.sum(axis=0) / max(int(self.target.sum()), 1)).reshape(-1, len(th)).mean(axis=0)

    def ar(self, metric: str, sel: np.ndarray | None = None) -> float:
        """AR of ``metric`` (``"vsd"``, ``"mssd"``, ``"mspd"`` or ``"bop"``) in percent, over ``sel``."""
        if metric == "bop":
            return float(np.mean([self.ar(m, sel) for m in METRICS]))
        tgt = self.target if sel is None else self.target & sel
        if not tgt.any():
            return math.nan
        m = self.matched[metric] if sel is None else self.matched[metric] & sel[:, None]
        return float(100.0 * np.mean(m.sum(axis=0) / tgt.sum()))

    def to_dict(self) -> dict[str, Any]:
        """``{"ar_bop", "ar_vsd", "ar_mssd", "ar_mspd", "per_object": {id: {...}}}``."""
        out: dict[str, Any] = {f"ar_{m}": self.ar(m) for m in ("bop", *METRICS)}
        out["per_object"] = {
            str(o): {f"ar_{m}": self.ar(m, self.obj_id == o) for m in ("bop", *METRICS)} for o in np.unique(self.obj_id).tolist()
        }
        return out


def _pair_errors(data: BopData, pred: PoseTable, p: _Pairs, progress: bool,
                 known: tuple[_Pairs, Mapping[str, np.ndarray]] | None) -> dict[str, np.ndarray]:
    """The errors of every pair, taken from ``known`` pairs where all are there (SiSo's pairs
    are among ViVo's), else computed."""
    if known is not None:
        kp, kerr = known
        span = int(max(p.pred.max(initial=0), kp.pred.max(initial=0))) + 1
        code, kcode = p.gt * span + p.pred, kp.gt * span + kp.pred
        order = np.argsort(kcode)
        pos = np.minimum(np.searchsorted(kcode[order], code), max(len(kcode) - 1, 0))
        if len(kcode) and np.array_equal(kcode[order][pos], code):
            return {m: kerr[m][order][pos] for m in METRICS}
    return {m: _vsd_errors(data, pred, p, progress) if m == "vsd" else _point_errors(data, pred, p, m) for m in METRICS}


def bop_scores(data: BopData, pred: PoseTable, task: str = "vivo", progress: bool = False,
               known: tuple[_Pairs, Mapping[str, np.ndarray]] | None = None) -> tuple[BopScores, tuple[_Pairs, dict[str, np.ndarray]]]:
    """AR_VSD, AR_MSSD, AR_MSPD of ``pred`` on ``data`` for one task (see the module docstring).

    Returns:
        The scores, and the pairs with their errors (pass them as ``known`` to the next task).
    """
    s = data.split
    keys = np.stack([s.scene_id, s.im_id, s.obj_id], axis=1)
    gt_group, pred_group, n_groups = group_keys(keys, pred.keys())
    p = _pairs(gt_group, pred, pred_group, n_groups, task)
    errs = _pair_errors(data, pred, p, progress, known)
    matched: dict[str, np.ndarray] = {}
    best: dict[str, np.ndarray] = {}
    for m in METRICS:
        e, th = _settings(m, errs[m])
        matched[m] = bop_match(p.gt, p.pred, p.rank, e, th, len(s))
        flat = errs[m][:, 3] if m == "vsd" else errs[m]
        b = np.full(len(s), np.inf)
        np.minimum.at(b, p.gt, flat)
        best[m] = b
    target = _one_per_key(gt_group, n_groups) if task == "siso" else np.ones(len(s), bool)
    return BopScores(task, s.obj_id.copy(), target, matched, best, p, errs), (p, errs)


def _one_per_key(gt_group: np.ndarray, n_groups: int) -> np.ndarray:
    """``(N,)`` one instance per key (its first): SiSo counts one target per key."""
    first = np.full(n_groups, -1)
    order = np.argsort(gt_group, kind="stable")[::-1]
    first[gt_group[order]] = order
    out = np.zeros(len(gt_group), bool)
    out[first] = True
    return out


# --------------------------------------------------------------------------------------
# The evaluation: AR_C / AR_S beside the BOP figures


@dataclass
class BopEvalResult:
    """:class:`~sarr_viz.evaluate.EvalResult` (AR_C, AR_S) with the BOP figures of each task."""

    result: EvalResult
    bop: dict[str, BopScores]

    @property
    def warnings(self) -> list[str]:
        return self.result.warnings

    def to_dict(self) -> dict[str, Any]:
        """The ``eval --json`` object, each task with ``ar_bop``, ``ar_vsd``, ``ar_mssd``, ``ar_mspd``
        (percent) and the same per object."""
        out = self.result.to_dict()
        for task, sc in self.bop.items():
            d = sc.to_dict()
            per = d.pop("per_object")
            out[task].update(d)
            for oid, figs in per.items():
                out[task]["per_object"].setdefault(oid, {}).update(figs)
        return out

    def write_json(self, path: str | os.PathLike) -> None:
        """Write :meth:`to_dict` as JSON, atomically (nan becomes null)."""
        write_json(path, self.to_dict())

    def format_table(self, per_object: bool = True) -> str:
        """AR_C / AR_S's report, then per task the BOP figures (overall and per object)."""
        lines = [self.result.format_table(per_object).rstrip("\n"), ""]
        for task, sc in self.bop.items():
            title = "SiSo" if task == "siso" else "ViVo"
            lines.append(f"{title} (BOP-19): AR_BOP {sc.ar('bop'):6.2f}   AR_VSD {sc.ar('vsd'):6.2f}   "
                         f"AR_MSSD {sc.ar('mssd'):6.2f}   AR_MSPD {sc.ar('mspd'):6.2f}")
            if per_object:
                lines.append(f"  {'object':<22}{'n':>6} {'AR_BOP':>7} {'AR_VSD':>7} {'AR_MSSD':>7} {'AR_MSPD':>7}")
                for oid in np.unique(sc.obj_id).tolist():
                    sel = sc.obj_id == oid
                    figs = " ".join(f"{sc.ar(m, sel):7.2f}" for m in ("bop", *METRICS))
                    lines.append(f"  {oid:<22}{int((sc.target & sel).sum()):>6} {figs}")
            lines.append("")
        return "\n".join(lines).rstrip() + "\n"


def evaluate_bop(dataset_dir: str | os.PathLike, pred: TableLike, split: str = "test", class_map: Any = None,
                 models_info: str | os.PathLike | None = None, models: str | os.PathLike | None = None,
                 progress: bool = False, vsd_delta: float | None = None, **kwargs: Any) -> BopEvalResult:
    """AR_C / AR_S (:func:`~sarr_viz.evaluate.evaluate`, the split's ``scene_gt.json`` as ground
    truth) and AR_VSD, AR_MSSD, AR_MSPD, AR_BOP for each task.

    Args:
        dataset_dir: a BOP dataset root (``models/``, ``<split>/<scene>/...``).
        pred: predictions (:class:`PoseTable` or results CSV); translations are needed.
        split: the split folder (``test``, ``train``, ...).
        class_map: symmetry classes for AR_S (default: the dataset's ``classes.json`` where it
            has one).
        models_info, models: override ``<root>/models/models_info.json`` and its folder.
        progress: a progress bar for VSD's renders.
        vsd_delta: the VSD delta in mm (default: BOP-19's for the dataset's folder name, 15
            for a name BOP does not list).
        kwargs: passed to :func:`~sarr_viz.evaluate.evaluate` (``task``, ``strict``, ``lenient``...).

    Raises:
        InputError: missing files (naming them), predictions without translations, and what
            :func:`~sarr_viz.evaluate.evaluate` raises.
    """
    if kwargs.get("targets") is not None:
        raise InputError("--targets does not combine with --bop: every instance of the split is a target")
    data = load_bop(dataset_dir, split, models_info, models, vsd_delta)
    if class_map is None and (Path(data.split.root) / "classes.json").is_file():
        class_map = ClassMap.from_args(classes_file=Path(data.split.root) / "classes.json")
    pred_t = pred if isinstance(pred, PoseTable) else read_results(pred, lenient=bool(kwargs.get("lenient", False)))
    if len(pred_t) and not np.isfinite(pred_t.t).all(axis=1).any():
        raise InputError(f"{pred_t.path or '<predictions>'}: no translations (column t): BOP's errors need full poses")
    result = evaluate(data.gt_table(), pred_t, class_map, **kwargs)
    scores: dict[str, BopScores] = {}
    known = None
    for t in sorted(result.tasks, key=lambda t: t != "vivo"):  # ViVo first: SiSo's pairs are among its pairs
        scores[t], known = bop_scores(data, result.pred, t, progress, known)
    return BopEvalResult(result, {t: scores[t] for t in result.tasks})
