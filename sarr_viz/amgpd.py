"""AR_G: the A(M)GPD(-S) of ES6D (Mo et al. 2022) on grouped primitives, as the paper reports it.

Pure numpy on arrays (plus the reader of the grouped-primitives JSON); :mod:`sarr_viz.evaluate`
applies it to matched SiSo / ViVo pairs.  The semantics are those of the authors' evaluation
code (``shared/reference/authors/amgpd.py``), re-implemented batched:

* An object's grouped primitives are 1 to 3 groups of 3-D points in metres (ES6D's
  ``tless_gp.json``: entry ``k`` of the list is BOP object ``k + 1``).  Both poses rotate
  the points; the ground-truth translation is used for both (the authors substitute it for
  the predicted one), so the distance measures the rotation only.
* Per group: each ground-truth point's distance to the nearest predicted point of the same
  group (a group of several points is a discrete symmetry: its points may swap), averaged
  over the group, or the maximum for the third group of an object with three groups.  Per
  instance: the mean over the groups, or the maximum where the third group has more than one
  point.
* The AUC (percent): distances above :data:`MAX_DIST_M` (5 cm) fail, the accuracy curve
  against the threshold is integrated from 0 to :data:`AUC_RANGE_M` (10 cm) by the VOC rule
  (the accuracy at each sorted distance counts from that distance on) and normalised.  The
  authors' ``"<2cm"`` column is the percent of distances below :data:`RATE_THRESHOLD_M`,
  which their code sets to 0.01 m.
* AR_G is the AUC over all instances ("Overall A(M)GPD(-S) AUC"); the class mean is the mean
  of the per-object AUCs (ES6D's "class" is the object).  The authors' A(M)GPD, A(M)GPD-S and
  A(M)GPD(-S) coincide: the symmetric and asymmetric lists they keep hold the same distances.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import InputError
from .io.jsonfile import read_json

__all__ = [
    "GroupedPrimitives",
    "load_grouped_primitives",
    "amgpd_distance",
    "amgpd_auc",
    "amgpd_rate",
    "amgpd_curve",
    "MAX_DIST_M",
    "AUC_RANGE_M",
    "RATE_THRESHOLD_M",
    "MAX_RADIUS_M",
]

MAX_DIST_M = 0.05  # distances above count as failures
AUC_RANGE_M = 0.1  # the threshold range the AUC integrates over (VOCap's last recall 0.1)
RATE_THRESHOLD_M = 0.01  # the authors' "<2cm" rate threshold (thr_m in their code)
MAX_RADIUS_M = 2.0  # a grouped-primitives file with a point farther from its object's origin is refused (units)
_PAIRS_PER_BLOCK = 1 << 19  # point pairs held at once by amgpd_distance (about 12 MB of differences)


@dataclass(frozen=True)
class GroupedPrimitives:
    """Grouped primitives of a dataset's objects, padded into arrays.

    Attributes:
        obj_ids: ``(O,)`` BOP object ids.
        points: ``(O, G, K, 3)`` float64 points in metres (padding zero).
        mask: ``(O, G, K)`` which points are real.
        n_groups: ``(O,)`` groups per object (1 to ``G``).
        combine_max: ``(O,)`` the instance distance is the maximum over the groups (three
            groups, the third of several points) instead of their mean.
        path: the file read ("" if built in memory).
    """

    obj_ids: np.ndarray
    points: np.ndarray
    mask: np.ndarray
    n_groups: np.ndarray
    combine_max: np.ndarray
    path: str = ""

    @classmethod
    def from_groups(cls, groups: dict[int, list[Any]], path: str = "") -> GroupedPrimitives:
        """From ``{obj_id: [group, ...]}``, each group ``(K_g, 3)`` points in metres.

        Raises:
            ValueError: an object without groups, a group without points, or points not ``(K, 3)``.
        """
        ids = sorted(groups)
        arrs = {o: [np.asarray(g, dtype=np.float64) for g in groups[o]] for o in ids}
        for o, gs in arrs.items():
            if not gs or any(g.ndim != 2 or g.shape[0] == 0 or g.shape[1] != 3 for g in gs):
                raise ValueError(f"object {o}: expected 1 or more groups of (K, 3) points, got {[g.shape for g in gs]}")
        G = max(len(gs) for gs in arrs.values()) if arrs else 1
        K = max(g.shape[0] for gs in arrs.values() for g in gs) if arrs else 1
        points = np.zeros((len(ids), G, K, 3))
        mask = np.zeros((len(ids), G, K), bool)
        for i, o in enumerate(ids):
            for j, g in enumerate(arrs[o]):
                points[i, j, : len(g)] = g
                mask[i, j, : len(g)] = True
        n_groups = mask.any(axis=2).sum(axis=1)
        combine_max = (n_groups == 3) & (mask[:, min(2, G - 1)].sum(axis=1) > 1) if G >= 3 else np.zeros(len(ids), bool)
        return cls(np.asarray(ids, dtype=np.int64), points, mask, n_groups, combine_max, path)

    def index_of(self, obj_id: np.ndarray, where: str = "") -> np.ndarray:
        """``(N,)`` row of each object id in :attr:`obj_ids`.

        Raises:
            InputError: an object id without grouped primitives (naming it and the file).
        """
        obj_id = np.asarray(obj_id, dtype=np.int64).reshape(-1)
        pos = np.searchsorted(self.obj_ids, obj_id)
        pos = np.minimum(pos, max(len(self.obj_ids) - 1, 0))
        bad = (len(self.obj_ids) == 0) | (self.obj_ids[pos] != obj_id) if len(obj_id) else np.zeros(0, bool)
        if np.any(bad):
            oid = int(obj_id[np.flatnonzero(bad)[0]])
            raise InputError(
                f"{self.path or '<grouped primitives>'}: no grouped primitives for obj_id {oid}{where} "
                f"(have {len(self.obj_ids)} objects, ids {int(self.obj_ids.min()) if len(self.obj_ids) else '-'}.."
                f"{int(self.obj_ids.max()) if len(self.obj_ids) else '-'})"
            )
        return pos


def load_grouped_primitives(path: str | os.PathLike) -> GroupedPrimitives:
    """Read an ES6D grouped-primitives JSON (``[{"obj_id": 0, "groups": [[[x, y, z], ...], ...]}, ...]``).

    Entry ``k`` of the list is BOP object ``k + 1`` (ES6D numbers objects from 0, as the
    authors' code reads it); points are in metres.

    Raises:
        InputError: not such a list, a group that is not a list of 3-D points, or a point farther
            than :data:`MAX_RADIUS_M` from the origin (millimetres, not metres), naming the entry.
    """
    data = read_json(path)
    if not isinstance(data, list) or not data:
        raise InputError(f"{path}: expected a JSON list of {{obj_id, groups}} objects (ES6D grouped primitives)")
    groups: dict[int, list[Any]] = {}
    for k, entry in enumerate(data):
        gs = entry.get("groups") if isinstance(entry, dict) else None
        try:
            arrs = [np.asarray(g, dtype=np.float64) for g in gs]  # type: ignore[union-attr]
        except (TypeError, ValueError):
            arrs = []
        if not arrs or any(a.ndim != 2 or a.shape[0] == 0 or a.shape[1] != 3 or not np.isfinite(a).all() for a in arrs):
            raise InputError(f"{path}: entry #{k} needs \"groups\": a list of lists of finite [x, y, z] points")
        radius = max(float(np.linalg.norm(a, axis=1).max()) for a in arrs)
        if radius > MAX_RADIUS_M:
            raise InputError(f"{path}: entry #{k}: a point {radius:g} from the object origin; grouped primitives are in "
                             f"metres (at most {MAX_RADIUS_M:g}; millimetres, as BOP models? divide by 1000)")
        groups[k + 1] = arrs
    return GroupedPrimitives.from_groups(groups, str(path))


def amgpd_distance(R_pred: np.ndarray, R_gt: np.ndarray, obj_index: np.ndarray, prims: GroupedPrimitives) -> np.ndarray:
    """A(M)GPD distance of each pose pair in metres (translation: the ground truth's for both).

    Args:
        R_pred: ``(N, 3, 3)`` predicted matrices, used as given (the authors apply them even
            where they are not rotations).
        R_gt: ``(N, 3, 3)`` ground-truth rotations.
        obj_index: ``(N,)`` row of each pair's object in ``prims`` (:meth:`GroupedPrimitives.index_of`).
        prims: the grouped primitives.

    Returns:
        ``(N,)`` float64 distances in metres; nan where a matrix is not finite.  Computed in
        blocks of instances (at most :data:`_PAIRS_PER_BLOCK` point pairs at once), so objects
        of many points need bounded memory.
    """
    A = np.asarray(R_pred, dtype=np.float64)
    B = np.asarray(R_gt, dtype=np.float64)
    if A.shape[-2:] != (3, 3) or A.shape != B.shape or A.ndim != 3:
        raise ValueError(f"expected (N, 3, 3) matrices of the same shape, got {A.shape} and {B.shape}")
    idx = np.asarray(obj_index, dtype=np.int64).reshape(-1)
    if idx.shape != A.shape[:1]:
        raise ValueError(f"obj_index must have shape ({A.shape[0]},), got {idx.shape}")
    _, G, K, _ = prims.points.shape
    step = max(1, _PAIRS_PER_BLOCK // max(G * K * K, 1))  # instances per block: bounded memory for many points
    out = np.concatenate([_block_distance(A[i:i + step], B[i:i + step], idx[i:i + step], prims)
                          for i in range(0, len(idx), step)]) if len(idx) else np.zeros(0)
    finite = np.isfinite(A).all(axis=(1, 2)) & np.isfinite(B).all(axis=(1, 2))
    return np.where(finite, out, np.nan)



def _block_distance(A: np.ndarray, B: np.ndarray, idx: np.ndarray, prims: GroupedPrimitives) -> np.ndarray:
    """:func:`amgpd_distance` of a block of pairs (checked shapes; non-finite rows not masked)."""
    P, M = prims.points[idx], prims.mask[idx]  # (N, G, K, 3), (N, G, K)
    pred = P @ A.swapaxes(1, 2)[:, None]  # (N, G, K, 3): R p for every point p
    gt = P @ B.swapaxes(1, 2)[:, None]
    diff = gt[:, :, :, None, :] - pred[:, :, None, :, :]
    d = np.sqrt(np.einsum("...i,...i->...", diff, diff))  # (N, G, K_gt, K_pred)
    d = np.where(M[:, :, None, :], d, np.inf).min(axis=3)  # nearest predicted point of the group
    n_pts = M.sum(axis=2)
    mean = np.where(M, d, 0.0).sum(axis=2) / np.maximum(n_pts, 1)
    worst = np.where(M, d, -np.inf).max(axis=2)
    third = (prims.n_groups[idx] == 3)[:, None] & (np.arange(M.shape[1]) == 2)[None, :]
    per_group = np.where(third, worst, mean)  # (N, G)
    has = n_pts > 0
    avg = np.where(has, per_group, 0.0).sum(axis=1) / np.maximum(has.sum(axis=1), 1)
    mx = np.where(has, per_group, -np.inf).max(axis=1)
    return np.where(prims.combine_max[idx], mx, avg)


def _failed(d: np.ndarray) -> np.ndarray:
    return ~(d <= MAX_DIST_M)  # above 5 cm, inf (no prediction) or nan


def amgpd_auc(distances_m: np.ndarray) -> float:
    """The VOC-style AUC in percent of A(M)GPD distances (module docstring); 0 for none.

    Args:
        distances_m: ``(N,)`` distances in metres; inf or nan count as failures.
    """
    d = np.asarray(distances_m, dtype=np.float64).reshape(-1)
    n = d.size
    if n == 0:
        return 0.0
    ok = np.sort(d[~_failed(d)])
    if ok.size == 0:
        return 0.0
    acc = np.arange(1, ok.size + 1) / n
    mrec = np.concatenate([[0.0], ok, [AUC_RANGE_M]])
    mpre = np.concatenate([[0.0], acc, [acc[-1]]])
    step = np.flatnonzero(mrec[1:] != mrec[:-1]) + 1  # ties: the first of equal distances
    return float(np.sum((mrec[step] - mrec[step - 1]) * mpre[step]) / AUC_RANGE_M * 100.0)


def amgpd_rate(distances_m: np.ndarray, threshold_m: float = RATE_THRESHOLD_M) -> float:
    """Percent of distances strictly below ``threshold_m`` (inf and nan fail); 0 for none."""
    d = np.asarray(distances_m, dtype=np.float64).reshape(-1)
    return float(100.0 * np.mean(d < threshold_m)) if d.size else 0.0


def amgpd_curve(distances_m: np.ndarray, thresholds_m: np.ndarray) -> np.ndarray:
    """``(T,)`` accuracy in [0, 1] at each threshold: distances within it and within 5 cm."""
    d = np.asarray(distances_m, dtype=np.float64).reshape(-1)
    th = np.asarray(thresholds_m, dtype=np.float64).reshape(-1)
    if d.size == 0:
        return np.zeros(th.shape)
    ok = np.sort(d[~_failed(d)])
    return np.searchsorted(ok, th, side="right") / d.size


def class_mean(values: dict[Any, float]) -> float:
    """Mean of per-object values (nan for none)."""
    return float(np.mean(list(values.values()))) if values else math.nan
