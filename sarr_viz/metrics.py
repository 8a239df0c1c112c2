"""Rotation-estimation metrics: rotational error, recalls, AR_C / AR_S, SiSo / ViVo matching.

Pure numpy on arrays (no files); :mod:`sarr_viz.evaluate` applies them to BOP tables.

* ``e(R_pred, R_gt)``: the angle of ``R_pred R_gt^T`` in degrees, in [0, 180] (paper eq. 11),
  computed by :func:`~sarr_viz.groups.rotation_angle` (the one angle formula, ``atan2`` of the
  angle's sine and cosine), which equals the ``arccos`` of the trace for rotations but keeps
  full precision near 0 and 180 deg.  Missing or non-finite
  rotations give :data:`MISSING_ERROR_DEG` (180 deg).
* AR = 100 x the mean over :data:`THRESHOLDS_DEG` of the recall ``mean(e < th)``.  AR_C uses
  ``e`` against the canonic ground truth; AR_S uses the visual distance ``d_G`` of the
  object's symmetry group instead (symmetry-invariant, needs no CAD model).
* Grouping is by ``(scene_id, im_id, obj_id)`` keys, vectorised with numpy; the minimum-cost
  assignment (``scipy.optimize.linear_sum_assignment``) runs only for groups with more than
  one ground-truth instance (a single instance simply takes its cheapest prediction).
"""

from __future__ import annotations

from typing import Callable, Literal, Sequence, overload

import numpy as np

from .resources import one_blas_thread
from .symmetry import SymLike, rotation_angle, visual_distance

__all__ = [
    "THRESHOLDS_DEG",
    "MISSING_ERROR_DEG",
    "rotation_error_deg",
    "trace_error_deg",
    "visual_error_deg",
    "recalls",
    "average_recall",
    "group_keys",
    "best_per_group",
    "assign_min_cost",
]

THRESHOLDS_DEG: tuple[float, ...] = (2.0, 5.0, 10.0, 15.0, 25.0, 40.0)
MISSING_ERROR_DEG = 180.0

PairCost = Callable[[np.ndarray, np.ndarray], np.ndarray]


def _check_rotations(R_pred: np.ndarray, R_gt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    A = np.asarray(R_pred, dtype=np.float64)
    B = np.asarray(R_gt, dtype=np.float64)
    if A.shape[-2:] != (3, 3) or B.shape[-2:] != (3, 3):
        raise ValueError(f"expected (..., 3, 3) rotations, got shapes {A.shape} and {B.shape}")
    return A, B


def rotation_error_deg(R_pred: np.ndarray, R_gt: np.ndarray) -> np.ndarray:
    """Rotational error ``e`` in degrees (paper eq. 11), batched over ``...``.

    Args:
        R_pred: ``(..., 3, 3)`` estimated rotations (nan rows allowed).
        R_gt: ``(..., 3, 3)`` ground-truth rotations (broadcast against ``R_pred``).

    Returns:
        ``(...)`` float64 errors in [0, 180]; 180 wherever either rotation is not finite.
    """
    A, B = _check_rotations(R_pred, R_gt)
    finite = np.isfinite(A).all(axis=(-1, -2)) & np.isfinite(B).all(axis=(-1, -2))
    with np.errstate(invalid="ignore", over="ignore"):
        err = np.degrees(rotation_angle(np.einsum("...ij,...kj->...ik", A, B)))  # the angle of R_pred R_gt^T
    return np.where(finite & np.isfinite(err), err, MISSING_ERROR_DEG)


def trace_error_deg(R_pred: np.ndarray, R_gt: np.ndarray) -> np.ndarray:
    """The trace formula ``arccos(clip((tr(R_pred R_gt^T) - 1) / 2, -1, 1))`` in degrees, batched.

    The authors' evaluation applies it to matrices as given (``eval --as-published``): for
    rotations it is :func:`rotation_error_deg` (less precise near 0 and 180 deg); for other
    matrices it is whatever the clipped trace gives.  ``R_gt^T`` stands for ``R_gt^-1`` (a
    ground truth is a rotation).

    Args:
        R_pred: ``(..., 3, 3)`` matrices (need not be rotations; nan rows allowed).
        R_gt: ``(..., 3, 3)`` ground-truth rotations (broadcast against ``R_pred``).

    Returns:
        ``(...)`` float64 errors in [0, 180]; 180 wherever either matrix is not finite.
    """
    A, B = _check_rotations(R_pred, R_gt)
    c = (np.einsum("...ij,...ij->...", A, B) - 1.0) / 2.0  # tr(A B^T) = sum_ij A_ij B_ij
    err = np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))
    return np.where(np.isfinite(err), err, MISSING_ERROR_DEG)


def visual_error_deg(R_pred: np.ndarray, R_gt: np.ndarray, sym: SymLike) -> np.ndarray:
    """Symmetry-invariant error ``d_G(R_pred, R_gt)`` in degrees for one symmetry class.

    Args:
        R_pred, R_gt: ``(..., 3, 3)`` rotations (broadcast; nan rows allowed).
        sym: kappa, class name or :class:`~sarr_viz.symmetry.SymmetryClass`.

    Returns:
        ``(...)`` float64 in [0, 180]; 180 wherever either rotation is not finite.
    """
    A, B = _check_rotations(R_pred, R_gt)
    finite = np.isfinite(A).all(axis=(-2, -1)) & np.isfinite(B).all(axis=(-2, -1))
    err = np.degrees(visual_distance(np.nan_to_num(A), np.nan_to_num(B), sym))
    return np.where(finite, err, MISSING_ERROR_DEG)


def recalls(errors_deg: np.ndarray, thresholds_deg: Sequence[float] = THRESHOLDS_DEG) -> np.ndarray:
    """Fraction of errors strictly below each threshold.

    Args:
        errors_deg: ``(N,)`` errors in degrees (nan counts as a miss).
        thresholds_deg: ``(T,)`` thresholds in degrees.

    Returns:
        ``(T,)`` recalls in [0, 1]; nan for every threshold when ``N == 0``.
    """
    e = np.asarray(errors_deg, dtype=np.float64).reshape(-1)
    th = np.asarray(thresholds_deg, dtype=np.float64)
    if e.size == 0:
        return np.full(th.shape, np.nan)
    # Sorted search instead of an (N, T) comparison: O(N log N), no temporary of N x T.
    e_sorted = np.sort(np.where(np.isnan(e), np.inf, e))
    return np.searchsorted(e_sorted, th, side="left") / e.size


def average_recall(errors_deg: np.ndarray, thresholds_deg: Sequence[float] = THRESHOLDS_DEG) -> float:
    """AR in percent: 100 x the mean of :func:`recalls` (nan for no errors)."""
    return float(100.0 * np.mean(recalls(errors_deg, thresholds_deg)))


def _key_codes(keys: np.ndarray) -> np.ndarray:
    """``(N, 3)`` int keys -> ``(N,)`` dense ids of the distinct rows (sorted key order)."""
    if len(keys) == 0:
        return np.zeros(0, dtype=np.int64)
    lo = keys.min(axis=0)
    span = keys.max(axis=0) - lo + 1
    if float(span[0]) * float(span[1]) * float(span[2]) < 2.0**62:
        # Mixed-radix code: one 1-D unique is several times faster than a row-wise unique.
        k = keys - lo
        code = (k[:, 0] * span[1] + k[:, 1]) * span[2] + k[:, 2]
        _, inv = np.unique(code, return_inverse=True)
    else:
        _, inv = np.unique(keys, axis=0, return_inverse=True)
    return inv.reshape(-1).astype(np.int64)


def group_keys(gt_keys: np.ndarray, pred_keys: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Number the ground-truth groups ``(scene_id, im_id, obj_id)``; map predictions onto them.

    Args:
        gt_keys: ``(N, 3)`` integer keys of the ground-truth rows.
        pred_keys: ``(M, 3)`` integer keys of the prediction rows.

    Returns:
        ``(gt_group (N,), pred_group (M,), n_groups)``: group ids in ``[0, n_groups)`` in
        sorted key order; ``pred_group`` is -1 for a key without ground truth.
    """
    g = np.asarray(gt_keys, dtype=np.int64).reshape(-1, 3)
    p = np.asarray(pred_keys, dtype=np.int64).reshape(-1, 3)
    inv = _key_codes(np.concatenate([g, p]))
    present = np.zeros(int(inv.max()) + 1 if inv.size else 0, dtype=bool)
    present[inv[: len(g)]] = True
    # Renumber so that only keys with ground truth get a group id.
    remap = np.where(present, np.cumsum(present) - 1, -1)
    return remap[inv[: len(g)]], remap[inv[len(g) :]], int(present.sum())


def best_per_group(group: np.ndarray, n_groups: int, priority: np.ndarray | None = None) -> np.ndarray:
    """One row per group: the first in file order, or the highest ``priority`` (ties: first).

    Args:
        group: ``(N,)`` group id per row, -1 for rows to ignore.
        n_groups: number of groups.
        priority: optional ``(N,)`` values; nan ranks lowest.

    Returns:
        ``(n_groups,)`` int64 row indices, -1 for a group without rows.
    """
    group = np.asarray(group, dtype=np.int64).reshape(-1)
    out = np.full(n_groups, -1, dtype=np.int64)
    rows = np.flatnonzero(group >= 0)
    if rows.size == 0:
        return out
    if priority is None:
        order = rows[np.argsort(group[rows], kind="stable")]
    else:
        pr = np.asarray(priority, dtype=np.float64).reshape(-1)[rows]
        pr = np.where(np.isnan(pr), -np.inf, pr)
        order = rows[np.lexsort((rows, -pr, group[rows]))]
    g = group[order]
    first = np.ones(len(order), bool)
    first[1:] = g[1:] != g[:-1]
    out[g[first]] = order[first]
    return out


def _segments(group: np.ndarray, n_groups: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows sorted by group (stable) with each group's start and count."""
    valid = np.flatnonzero(group >= 0)
    order = valid[np.argsort(group[valid], kind="stable")]
    count = np.bincount(group[valid], minlength=n_groups)
    start = np.concatenate([[0], np.cumsum(count)[:-1]])
    return order, start, count


def _ranges(start: np.ndarray, count: np.ndarray) -> np.ndarray:
    """Concatenated ``arange(s, s + c)`` for every (s, c), vectorised."""
    total = int(count.sum())
    if total == 0:
        return np.zeros(0, dtype=np.int64)
    offs = np.repeat(np.cumsum(count) - count, count)
    return np.repeat(start, count) + (np.arange(total) - offs)


BlockCost = Callable[[np.ndarray, np.ndarray], np.ndarray]
_CHUNK_PAIRS = 1 << 19  # pairs per pair_cost call: bounds the memory of the (pairs, 3, 3) arrays
_BLOCK_PAIRS = 4096  # keys with more pairs than this use block_cost (one matrix per key)


@overload
def assign_min_cost(
    gt_group: np.ndarray, pred_group: np.ndarray, n_groups: int, pair_cost: PairCost, return_cost: Literal[False] = False,
    block_cost: BlockCost | None = None,
) -> np.ndarray: ...


@overload
def assign_min_cost(
    gt_group: np.ndarray, pred_group: np.ndarray, n_groups: int, pair_cost: PairCost, return_cost: Literal[True],
    block_cost: BlockCost | None = None,
) -> tuple[np.ndarray, np.ndarray]: ...


def assign_min_cost(
    gt_group: np.ndarray,
    pred_group: np.ndarray,
    n_groups: int,
    pair_cost: PairCost,
    return_cost: bool = False,
    block_cost: BlockCost | None = None,
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Minimum-cost one-to-one matching of predictions to ground truths within each group.

    Args:
        gt_group: ``(N,)`` group id of each ground-truth row (from :func:`group_keys`).
        pred_group: ``(M,)`` group id of each prediction row, -1 to ignore it.
        n_groups: number of groups.
        pair_cost: ``pair_cost(gt_idx (P,), pred_idx (P,)) -> (P,)`` finite costs (degrees),
            called with at most about 500k pairs at a time (the memory stays bounded).
        return_cost: also return the cost of each match (saves computing it again).
        block_cost: optional ``block_cost(gt_idx (a,), pred_idx (b,)) -> (a, b)``, the same
            costs for all pairs of one group as a matrix (e.g. from matrix products), used for
            groups of more than 4096 pairs; ``pair_cost`` then gives the matched pairs' costs.

    Returns:
        ``(N,)`` int64: the matched prediction row of each ground truth, -1 where its group
        has fewer predictions than instances (or none).  A group with one instance takes its
        cheapest prediction (first in file order on ties); larger groups are solved with
        ``scipy.optimize.linear_sum_assignment``, one group at a time for the large ones, so
        no array spans all pairs of all groups.  With ``return_cost``, also ``(N,)`` float64
        costs of the matches, :data:`MISSING_ERROR_DEG` where unmatched.
    """
    gt_group = np.asarray(gt_group, dtype=np.int64).reshape(-1)
    pred_group = np.asarray(pred_group, dtype=np.int64).reshape(-1)
    match = np.full(len(gt_group), -1, dtype=np.int64)
    matched_cost = np.full(len(gt_group), MISSING_ERROR_DEG)
    g_seg = _segments(gt_group, n_groups)
    p_seg = _segments(pred_group, n_groups)
    g_count, p_count = g_seg[2], p_seg[2]
    has_pred = p_count > 0

    # Single instance: argmin over its group's predictions.
    single = np.flatnonzero((g_count == 1) & has_pred)
    for part in _chunked(single, p_count[single]):
        _assign_single(part, g_seg, p_seg, pair_cost, match, matched_cost)

    # Several instances: small groups in chunks of pairs, large ones one matrix each.
    multi = np.flatnonzero((g_count > 1) & has_pred)
    sizes = g_count[multi] * p_count[multi]
    large = sizes > _BLOCK_PAIRS if block_cost is not None else np.zeros(multi.size, bool)
    for part in _chunked(multi[~large], sizes[~large]):
        _assign_pairs(part, g_seg, p_seg, pair_cost, match, matched_cost)
    if large.any():
        assert block_cost is not None
        rows = _assign_blocks(multi[large], g_seg, p_seg, block_cost, match)
        matched_cost[rows] = np.asarray(pair_cost(rows, match[rows]), dtype=np.float64)
    return (match, matched_cost) if return_cost else match


Segments = tuple[np.ndarray, np.ndarray, np.ndarray]


def _chunked(keys: np.ndarray, pairs: np.ndarray) -> list[np.ndarray]:
    """``keys`` cut into runs of at most :data:`_CHUNK_PAIRS` pairs (a larger key alone)."""
    if keys.size == 0:
        return []
    cut = np.cumsum(pairs) // _CHUNK_PAIRS
    bounds = np.flatnonzero(np.diff(cut)) + 1
    return np.split(keys, bounds)


def _assign_single(keys: np.ndarray, g_seg: Segments, p_seg: Segments, pair_cost: PairCost,
                   match: np.ndarray, matched_cost: np.ndarray) -> None:
    (g_order, g_start, _), (p_order, p_start, p_count) = g_seg, p_seg
    gi = g_order[g_start[keys]]
    n_p = p_count[keys]
    pi = p_order[_ranges(p_start[keys], n_p)]
    seg = np.repeat(np.arange(keys.size), n_p)
    cost = np.asarray(pair_cost(np.repeat(gi, n_p), pi), dtype=np.float64)
    best = np.lexsort((pi, cost, seg))  # per segment: lowest cost, then earliest row
    first = np.ones(best.size, bool)
    first[1:] = seg[best[1:]] != seg[best[:-1]]
    match[gi] = pi[best[first]]
    matched_cost[gi] = cost[best[first]]


def _assign_pairs(keys: np.ndarray, g_seg: Segments, p_seg: Segments, pair_cost: PairCost,
                  match: np.ndarray, matched_cost: np.ndarray) -> None:
    """One cost evaluation for all blocks of ``keys``, then an assignment per group."""
    from scipy.optimize import linear_sum_assignment

    (g_order, g_start, g_count), (p_order, p_start, p_count) = g_seg, p_seg
    n_g, n_p = g_count[keys], p_count[keys]
    gi_all = np.repeat(g_order[_ranges(g_start[keys], n_g)], np.repeat(n_p, n_g))
    # Predictions of each group, tiled once per instance of the group (row-major blocks).
    pred_rows = p_order[_ranges(p_start[keys], n_p)]
    p_off = np.concatenate([[0], np.cumsum(n_p)[:-1]])
    pi_all = pred_rows[_ranges(np.repeat(p_off, n_g), np.repeat(n_p, n_g))]
    cost = np.asarray(pair_cost(gi_all, pi_all), dtype=np.float64)
    offs = np.concatenate([[0], np.cumsum(n_g * n_p)])
    for k in range(keys.size):
        a, b = int(n_g[k]), int(n_p[k])
        lo = int(offs[k])
        block = cost[lo : lo + a * b].reshape(a, b)
        r, c = linear_sum_assignment(block)
        match[gi_all[lo + r * b]] = pi_all[lo + r * b + c]
        matched_cost[gi_all[lo + r * b]] = block[r, c]


def _assign_blocks(keys: np.ndarray, g_seg: Segments, p_seg: Segments, block_cost: BlockCost, match: np.ndarray) -> np.ndarray:
    """An assignment per group from its cost matrix; returns the matched ground-truth rows."""
    from scipy.optimize import linear_sum_assignment

    (g_order, g_start, g_count), (p_order, p_start, p_count) = g_seg, p_seg
    rows = []
    with one_blas_thread():
        for k in keys.tolist():
            gi = g_order[g_start[k] : g_start[k] + g_count[k]]
            pi = p_order[p_start[k] : p_start[k] + p_count[k]]
            r, c = linear_sum_assignment(np.asarray(block_cost(gi, pi), dtype=np.float64))
            match[gi[r]] = pi[c]
            rows.append(gi[r])
    return np.concatenate(rows)
