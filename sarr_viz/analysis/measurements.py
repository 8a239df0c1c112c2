"""The measurements of P1-P4 and P6 on a rotation grid (:func:`measure`)."""

from __future__ import annotations

import contextlib
import math
import time
import warnings
from dataclasses import dataclass
from functools import cache
from typing import Any, Sequence

import numpy as np
from scipy.spatial.transform import Rotation

try:  # optional: BLAS on one thread while measuring (see _one_blas_thread)
    from threadpoolctl import threadpool_limits
except ImportError:  # pragma: no cover - then BLAS keeps its own thread count
    threadpool_limits = None

from .. import sarr
from ..grids import RotationGrid
from ..groups import RotationGroup, axis_angle_rotation
from ..symmetry import (
    SymmetryClass,
    rotation_angle,
)
from .result import (
    JUMP_H,
    JUMP_TOL,
    P1_TOL_DEG,
    P2_TOL,
    P3_TOL_DEG,
    P6_GRID_PAIRS,
    P6_MIN_DG,
    P6_RANDOM_PAIRS,
    P6_TOL,
    PROPERTIES,
    CheckResult,
    P1Part,
    P2Part,
    P3Part,
    P4Part,
    P6Part,
)
from .subjects import Findings, Rotations, Subject, _star_pairs

# --------------------------------------------------------------------------------------
# The measurements, one step each


def _sarr_diff(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Max abs component difference of ``(..., d)`` values (0 for ``d = 0``)."""
    return np.abs(A - B).max(axis=-1, initial=0.0)


def _right(R: Rotations, g: np.ndarray) -> Rotations:
    """``R @ g`` for ``(N, 3, 3)`` rotations and one ``(3, 3)`` turn (einsum: no BLAS threads to wait for)."""
    return np.einsum("nij,jk->nik", R, g)


def _axis_turns(h: float, signs: Sequence[float] = (1.0, -1.0)) -> np.ndarray:
    """``(3 len(signs), 3, 3)``: turns by ``sign * h`` about the object's x, y, z axes, for each sign."""
    return np.stack([axis_angle_rotation(np.eye(3)[axis], sign * h) for sign in signs for axis in range(3)])


def _ratio(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    """``num / den``; nan where both vanish (visually identical, same value), inf where only den does."""
    out = np.full(num.shape, np.nan)
    pos = den > 1e-12
    out[pos] = num[pos] / den[pos]
    out[~pos & (num > P2_TOL)] = np.inf
    return out


@dataclass(frozen=True)
class _Rows:
    """Which grid rows a subject is evaluated at, and where each pose finds its value."""

    idx: np.ndarray  # (U,) grid indices evaluated
    back: np.ndarray  # (N,) for each pose, its position in idx

    @staticmethod
    def of(subject: Subject, grid: RotationGrid) -> _Rows:
        N = len(grid)
        if not subject.per_rotation:
            every = np.arange(N)
            return _Rows(every, every)
        slot = np.empty(N, dtype=np.int64)
        slot[grid.reps] = np.arange(len(grid.reps))
        return _Rows(grid.reps, slot[grid.distinct])

    @property
    def all(self) -> bool:
        return len(self.idx) == len(self.back)


def _gimbal_mask(grid: RotationGrid, Re: Rotations | None, gimbal_deg: float) -> np.ndarray:
    """Poses with ``|beta|`` (of the Euler rotations ``Re``) within ``gimbal_deg`` of 90 deg,
    at least the locked poses and their grid neighbours; none where ``Re`` is None."""
    N = len(grid)
    if Re is None:
        return np.zeros(N, dtype=bool)
    cb = np.hypot(Re[:, 0, 0], Re[:, 0, 1])
    mask = cb < math.sin(math.radians(gimbal_deg)) + 1e-12
    lock = cb < 1e-9
    if lock.any():
        pairs = grid.neighbours()
        near = lock[pairs[:, 0]] | lock[pairs[:, 1]]
        mask[pairs[near].ravel()] = True
        mask |= mask[grid.distinct]  # duplicates of a masked rotation
    return mask


def _p2_assignments(n: int, m: int, k: int | None) -> list[np.ndarray]:
    """For each of ``m`` elements, the rows (of ``n``) it is tested at: all, or ``k`` elements per row round-robin."""
    if k is None or k >= m:
        return [np.arange(n)] * m
    slots = ((np.arange(n)[:, None] * k + np.arange(k)[None, :]) % m).ravel()  # k distinct elements per row
    order = np.argsort(slots, kind="stable")
    return np.split(order // k, np.cumsum(np.bincount(slots, minlength=m))[:-1])


def _p2_group(subject: Subject, R: Rotations, S: np.ndarray, max_worst: int) -> tuple[np.ndarray, int, int, list[tuple[float, int, int]]]:
    """P2 (a): ``encode(R @ g)`` vs ``encode(R)``: per-row worst difference, violations, pairs compared, worst (diff, row, g)."""
    diff = np.zeros(len(R))
    violations = checked = 0
    worst: list[tuple[float, int, int]] = []
    els = subject.group_elements
    for gi, rows in enumerate(_p2_assignments(len(R), len(els), subject.p2_per_pose)):
        d = _sarr_diff(subject.encode(_right(R[rows], els[gi])), S[rows])
        bad = d > P2_TOL
        violations += int(bad.sum())
        checked += len(rows)
        diff[rows] = np.maximum(diff[rows], d)  # an element's rows are distinct
        if bad.any():
            top = np.argsort(-d)[:max_worst]
            worst.extend((float(d[i]), int(rows[i]), gi) for i in top if bad[i])
    return diff, violations, checked, worst


def _p2_grid(S: np.ndarray, pairs: np.ndarray, diff: np.ndarray, max_worst: int) -> tuple[int, list[tuple[float, int, int]]]:
    """P2 (b): grid poses that look identical; raises ``diff`` in place, returns violations and worst pairs."""
    if not len(pairs):
        return 0, []
    dpair = _sarr_diff(S[pairs[:, 0]], S[pairs[:, 1]])
    bad = dpair > P2_TOL
    diff[pairs[:, 1]] = np.maximum(diff[pairs[:, 1]], dpair)  # each pose once
    np.maximum.at(diff, pairs[bad, 0], dpair[bad])
    top = np.argsort(-dpair)[:max_worst]
    return int(bad.sum()), [(float(dpair[k]), int(pairs[k, 0]), int(pairs[k, 1])) for k in top if bad[k]]


def _measure_p2(subject: Subject, grid: RotationGrid, rows: _Rows, S: np.ndarray, max_worst: int) -> P2Part:
    R = grid.matrices
    diff_rows, violations, checked, per_g = _p2_group(subject, R[rows.idx], S[rows.idx], max_worst)
    diff = diff_rows[rows.back]
    pairs = subject.identical_pairs(grid)
    if not rows.all:  # values are per rotation: a pose's duplicates share its value, compare rotations only
        pairs = pairs[grid.distinct[pairs[:, 1]] == pairs[:, 1]]
    v_grid, per_pair = _p2_grid(S, pairs, diff, max_worst)
    if not rows.all:
        diff = np.maximum(diff, diff[grid.distinct])
    els = subject.group_elements
    eul = grid.euler_deg
    worst = [
        {
            "pose": int(rows.idx[i]),
            "euler_deg": _pose(eul, int(rows.idx[i])),
            "partner": "R @ g",
            "partner_euler_deg": np.round(np.degrees(sarr.matrix_to_euler(R[rows.idx[i]] @ els[gi])), 6).tolist(),
            "g_angle_deg": round(float(np.degrees(rotation_angle(els[gi]))), 6),
            "diff": round(d, 9),
        }
        for d, i, gi in sorted(per_g, reverse=True)[:max_worst]
    ]
    worst += [
        {"pose": i, "euler_deg": _pose(eul, i), "partner": "grid pose", "partner_pose": j, "partner_euler_deg": _pose(eul, j), "diff": round(d, 9)}
        for d, i, j in per_pair
    ]
    # Up to max_worst of each kind (R @ g twins, twin grid poses), worst first.
    worst.sort(key=lambda r: -r["diff"])
    return P2Part(diff, diff > P2_TOL, violations + v_grid, checked + len(pairs), len(pairs), worst)


def _pose(eul: np.ndarray, i: int) -> list[float]:
    return [round(float(v), 6) for v in eul[i]]


@dataclass
class _P4:
    lipschitz: np.ndarray
    jump: np.ndarray
    partner: np.ndarray  # per pose, the grid pose of its largest pair estimate (-1: a small turn)
    pairs: int
    width_deg: float  # the largest angle between compared poses (degrees)
    pair_num: np.ndarray  # per neighbour pair, |d encode|
    pair_den: np.ndarray  # per neighbour pair, d_G (rad)


def _pair_values(subject: Subject, grid: RotationGrid, S: np.ndarray, pairs: np.ndarray, cache: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """``(|S_i - S_j|, d_G(R_i, R_j))`` per grid pose pair ``(i, j)`` (``cache``: keep the pairs' plain angles, for the
    grid's neighbour pairs, which every row measures)."""
    R = grid.matrices
    i, j = pairs[:, 0], pairs[:, 1]
    num = np.linalg.norm(S[i] - S[j], axis=1)
    if subject.identity_radius <= 0.0:
        return num, np.asarray(subject.distance(R[i], R[j]), dtype=np.float64)
    den = _pair_angles(grid, pairs) if cache else _angles(R[i], R[j])
    den = den.copy()
    far = den >= subject.identity_radius
    if far.any():
        den[far] = subject.distance(R[i[far]], R[j[far]])
    return num, den


def _angles(R1: Rotations, R2: Rotations) -> np.ndarray:
    """``angle(R1, R2)`` per pair of ``(N, 3, 3)`` rotations (radians)."""
    return rotation_angle(np.einsum("nji,njk->nik", R1, R2))


def _pair_angles(grid: RotationGrid, pairs: np.ndarray) -> np.ndarray:
    """The rotation angle between the poses of each pair (cached on the grid per pairs array: the grid's neighbours repeat)."""
    R = grid.matrices
    return grid.derived("pair_angles", pairs, lambda: _angles(R[pairs[:, 0]], R[pairs[:, 1]]))


def _pair_segments(grid: RotationGrid, nb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Both directions of the pairs ``nb`` grouped by pose: ``(nb, order, starts, poses, others)`` (cached on the grid
    per array: the grid caches nb, so the same array comes back for every row)."""

    def make() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        pose, other = np.concatenate([nb[:, 0], nb[:, 1]]), np.concatenate([nb[:, 1], nb[:, 0]])
        order = np.argsort(pose, kind="stable")
        starts = np.flatnonzero(np.r_[True, np.diff(pose[order]) != 0])
        return (nb, order, starts, pose[order][starts], other[order])

    return grid.derived("pair_segments", nb, make)


def _pair_lipschitz(grid: RotationGrid, nb: np.ndarray, L: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per pose, the largest ratio ``L`` over its neighbour pairs ``nb`` (nan: none) and that neighbour (-1: none).

    ``nb`` pairs distinct rotations; a pose that repeats another rotation gets its values.
    """
    _, order, starts, poses, others = _pair_segments(grid, nb)
    val = np.concatenate([L, L])[order]
    top = np.fmax.reduceat(val, starts)  # nan only where every ratio of the pose is nan
    seg = np.repeat(np.arange(len(starts)), np.diff(np.r_[starts, len(val)]))
    first = np.full(len(starts), len(val))
    np.minimum.at(first, seg[val == top[seg]], np.flatnonzero(val == top[seg]))  # the first pair reaching the max
    lip = np.full(len(grid), np.nan)
    partner = np.full(len(grid), -1, dtype=np.int64)
    lip[poses] = top
    found = first < len(val)
    partner[poses[found]] = others[first[found]]
    return lip[grid.distinct], partner[grid.distinct]


def _turn_lipschitz(subject: Subject, R: Rotations, S: np.ndarray, h_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Per row of ``R``: the largest ratio over small turns by ``h_deg`` and the jump test at ``JUMP_H``."""
    lip = np.full(len(R), np.nan)
    eye = np.eye(3)[None]
    for dR in _axis_turns(math.radians(h_deg), subject.turn_signs):
        # The group acts on the right, so d_G(R, R @ dR) = d_G(I, dR) for every pose.
        den = np.full(len(R), float(subject.distance(eye, dR[None])[0]))
        lip = np.fmax(lip, _ratio(np.linalg.norm(subject.encode(_right(R, dR)) - S, axis=1), den))
    jump = np.zeros(len(R), dtype=bool)
    for dR in _axis_turns(JUMP_H, subject.turn_signs):
        jump |= _sarr_diff(subject.encode(_right(R, dR)), S) > JUMP_TOL
    return lip, jump


def _measure_p4(subject: Subject, grid: RotationGrid, rows: _Rows, S: np.ndarray, h_deg: float) -> _P4:
    """Lipschitz estimates over small turns and over the grid's neighbour pairs, and the jump test."""
    R = grid.matrices
    lip_rows, jump_rows = _turn_lipschitz(subject, R[rows.idx], S[rows.idx], h_deg)
    lip, jump = lip_rows[rows.back], jump_rows[rows.back]
    partner = np.full(len(R), -1, dtype=np.int64)
    nb = grid.neighbours()
    width = h_deg
    num = den = np.zeros(0)
    if len(nb):
        num, den = _pair_values(subject, grid, S, nb, cache=True)
        pair_lip, pair_partner = _pair_lipschitz(grid, nb, _ratio(num, den))
        wins = ~np.isnan(pair_lip) & ~(np.nan_to_num(lip, nan=-1.0) >= pair_lip)
        partner = np.where(wins, pair_partner, -1)
        lip = np.fmax(lip, pair_lip)
        if grid.step_deg is not None:  # structured: pairs are at most one step apart
            width = max(width, grid.step_deg)
        else:
            gap = rotation_angle(np.einsum("nji,njk->nik", R[nb[:, 0]], R[nb[:, 1]]))
            width = max(width, float(np.degrees(gap.max())))
    return _P4(lip, jump, partner, int(len(nb)), width, num, den)


@dataclass
class _P6:
    margin: float
    margin_out: float  # without grid pairs that have a gimbal pose
    by_source: dict[str, float]
    pairs: dict[str, int]
    bad: np.ndarray  # (N,) poses of grid pairs at or below P6_TOL
    bad_pairs: np.ndarray  # (M, 2) those pairs
    random_bad: int
    worst: list[dict]


def _p6_ratio(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    """``num / den`` where ``den > P6_MIN_DG``, nan elsewhere (equivalent poses have no ratio)."""
    ok = den > P6_MIN_DG
    return np.where(ok, num / np.where(ok, den, 1.0), np.nan)


def _collision_pairs(S: np.ndarray, rows: _Rows) -> np.ndarray:
    """``(M, 2)`` grid pose pairs whose values agree to 1e-8 (star pairs within each set of equal values)."""
    V = S[rows.idx]
    if V.shape[1] == 0 or len(V) < 2:
        return np.zeros((0, 2), dtype=np.int64)
    q = np.ascontiguousarray(np.round(np.nan_to_num(V, nan=9.0, posinf=9.0, neginf=-9.0) * 1e8).astype(np.int64))
    keys = q.view(np.dtype((np.void, q.dtype.itemsize * q.shape[1]))).ravel()
    _, labels = np.unique(keys, return_inverse=True)
    return rows.idx[_star_pairs(labels.reshape(-1))]


@cache
def _random_rotations(n: int, seed: int) -> np.ndarray:
    out = Rotation.random(n, random_state=seed).as_matrix()
    out.flags.writeable = False
    return out


def _grid_p6_sources(subject: Subject, grid: RotationGrid, rows: _Rows, S: np.ndarray, p4: _P4, n_pairs: int) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """P6's grid sources: name -> (pairs (M, 2), ratios (M,))."""
    out = {"neighbours": (grid.neighbours(), _p6_ratio(p4.pair_num, p4.pair_den))}
    reps = grid.reps
    ij = np.random.default_rng(7).integers(0, len(reps), size=(n_pairs if len(reps) > 1 else 0, 2))
    for name, pairs in (("grid_pairs", reps[ij[ij[:, 0] != ij[:, 1]]]), ("collisions", _collision_pairs(S, rows))):
        out[name] = (pairs, _p6_ratio(*_pair_values(subject, grid, S, pairs)) if len(pairs) else np.zeros(0))
    return out


def _measure_p6(subject: Subject, grid: RotationGrid, rows: _Rows, S: np.ndarray, p4: _P4, gimbal: np.ndarray, n_pairs: int, n_random: int, max_worst: int) -> _P6:
    """The injectivity margin over the grid's pairs and random SO(3) pairs, with the poses where it vanishes."""
    sources = _grid_p6_sources(subject, grid, rows, S, p4, n_pairs)
    Q = _random_rotations(2 * n_random, 11)
    Q1, Q2 = Q[:n_random], Q[n_random:]
    rq = _p6_ratio(np.linalg.norm(subject.encode(Q1) - subject.encode(Q2), axis=1), np.asarray(subject.distance(Q1, Q2)))
    by_source = {name: _nanmin(r) for name, (_, r) in sources.items()} | {"random": _nanmin(rq)}
    bad = np.zeros(len(grid), dtype=bool)
    bad_pairs, outside = [], [by_source["random"]]
    for pairs, r in sources.values():
        low = r <= P6_TOL
        bad_pairs.append(pairs[low])
        bad[pairs[low].ravel()] = True
        outside.append(_nanmin(r[~gimbal[pairs].any(axis=1)]) if len(pairs) else math.nan)
    return _P6(
        margin=_nanmin(np.array(list(by_source.values()))),
        margin_out=_nanmin(np.array(outside)),
        by_source=by_source,
        pairs={name: int(len(p)) for name, (p, _) in sources.items()} | {"random": int(n_random)},
        bad=bad | bad[grid.distinct],
        bad_pairs=np.concatenate(bad_pairs),
        random_bad=int((rq <= P6_TOL).sum()),
        worst=_p6_worst(grid, sources, Q1, Q2, rq, max_worst),
    )


def _p6_worst(grid: RotationGrid, sources: dict[str, tuple[np.ndarray, np.ndarray]], Q1: Rotations, Q2: Rotations, rq: np.ndarray, max_worst: int) -> list[dict]:
    """The pairs with the smallest P6 ratios, smallest first (poses in degrees)."""
    eul = grid.euler_deg
    recs: list[dict[str, Any]] = []
    for name, (pairs, r) in sources.items():
        for k in _smallest(r, max_worst):
            i, j = int(pairs[k, 0]), int(pairs[k, 1])
            recs.append({"source": name, "ratio": float(r[k]), "pose": i, "euler_deg": _pose(eul, i), "partner_pose": j, "partner_euler_deg": _pose(eul, j)})
    ks = _smallest(rq, max_worst)
    E1, E2 = (np.round(np.degrees(sarr.matrix_to_euler(Q[ks])), 6) + 0.0 for Q in (Q1, Q2))
    recs += [{"source": "random", "ratio": float(rq[k]), "euler_deg": E1[n].tolist(), "partner_euler_deg": E2[n].tolist()} for n, k in enumerate(ks)]
    recs.sort(key=lambda d: float(d["ratio"]))
    return recs[:max_worst]


def _smallest(r: np.ndarray, k: int) -> np.ndarray:
    """Indices of the ``k`` smallest finite entries of ``r``, smallest first."""
    order = np.argsort(np.nan_to_num(r, nan=np.inf))[:k]
    return order[np.isfinite(r[order])]


def _nanmin(x: np.ndarray) -> float:
    x = np.asarray(x, dtype=np.float64)
    x = x[~np.isnan(x)]
    return float(x.min()) if len(x) else math.nan


def _p6_holds(margin: float) -> bool:
    """P6 holds when the margin is positive (or undefined: no two poses look different)."""
    return not margin <= P6_TOL


def _p4_limit(subject: Subject, Re: Rotations | None, out: np.ndarray) -> float:
    """The bound P4 is held to: scale x slack / the smallest ``cos(beta)`` outside gimbal lock."""
    cmin = 1.0
    if Re is not None and out.any():
        cmin = float(np.hypot(Re[out, 0, 0], Re[out, 0, 1]).min())
    return subject.lipschitz_slack * subject.lipschitz_scale / max(cmin, 1e-3)


def _holds_on(mask: np.ndarray, p1: np.ndarray, p2: P2Part, p3: np.ndarray, p4: _P4, limit: float, p6_margin: float) -> dict[str, bool]:
    return {
        "P1": bool(p1[mask].max(initial=0.0) <= P1_TOL_DEG),
        "P2": bool(not p2.bad[mask].any()),
        "P3": bool(p3[mask].max(initial=0.0) <= P3_TOL_DEG),
        "P4": not bool(_p4_bad(p4.jump, p4.lipschitz, limit)[mask].any()),
        "P6": _p6_holds(p6_margin),
    }


def _p4_bad(jump: np.ndarray, lipschitz: np.ndarray, limit: float) -> np.ndarray:
    """Per pose: a jump, an infinite ratio or a Lipschitz estimate over ``limit`` (the one P4
    rule of the table, the findings and the explorer's overlay; nan counts as no ratio)."""
    with np.errstate(invalid="ignore"):
        return jump | np.isinf(lipschitz) | (np.nan_to_num(lipschitz, nan=0.0, posinf=np.inf) > limit)


def _lipschitz_summary(lip: np.ndarray, gimbal: np.ndarray) -> tuple[float, dict[str, float], float]:
    """Max outside gimbal lock, its 50/90/99 % quantiles, and the max at gimbal lock (nan where empty)."""
    lip_out = lip[~gimbal & np.isfinite(lip)]
    lip_g = lip[gimbal & np.isfinite(lip)]
    q = {f"q{p}": float(np.quantile(lip_out, p / 100)) if len(lip_out) else float("nan") for p in (50, 90, 99)}
    return (
        float(lip_out.max()) if len(lip_out) else float("nan"),
        q,
        float(lip_g.max()) if len(lip_g) else float("nan"),
    )


def _p4_worst(grid: RotationGrid, p4: _P4, gimbal: np.ndarray, max_worst: int) -> list[dict]:
    lip = p4.lipschitz
    eul = grid.euler_deg
    order = np.argsort(-np.where(np.isnan(lip), -np.inf, lip) - np.where(gimbal, 0, 1e12))
    out = []
    for i in order[:max_worst]:
        if np.isnan(lip[i]):
            continue
        rec: dict[str, Any] = {
            "pose": int(i),
            "euler_deg": _pose(eul, int(i)),
            "lipschitz": float(lip[i]) if np.isfinite(lip[i]) else "inf",
            "gimbal": bool(gimbal[i]),
            "jump": bool(p4.jump[i]),
        }
        j = int(p4.partner[i])
        if j >= 0:
            rec["partner_pose"] = j
            rec["partner_euler_deg"] = _pose(eul, j)
        out.append(rec)
    return out


def _p4_part(grid: RotationGrid, p4: _P4, gimbal: np.ndarray, limit: float, max_worst: int) -> P4Part:
    """The result's P4 part: the per-pose estimates, their summary over and at gimbal lock, the worst poses."""
    lip_max, quantiles, lip_gmax = _lipschitz_summary(p4.lipschitz, gimbal)
    return P4Part(
        lipschitz=p4.lipschitz, lipschitz_max=lip_max, lipschitz_quantiles=quantiles, lipschitz_gimbal_max=lip_gmax,
        lipschitz_limit=limit, jump=p4.jump, partner=p4.partner, pairs=p4.pairs, worst=_p4_worst(grid, p4, gimbal, max_worst),
    )


@dataclass
class _Core:
    """P1 and P3 per pose and the values ``S`` at every pose."""

    S: np.ndarray
    p1: np.ndarray
    p3: np.ndarray
    p3_same_class: int  # poses failing P3 whose C(C(R)) is another member of C(R)'s class


def _measure_core(subject: Subject, R: Rotations, rows: _Rows) -> _Core:
    """Encode, canonicalize twice (P1, P3) at the evaluated rows; per-pose arrays for every pose."""
    Rr = R[rows.idx]
    S = np.asarray(subject.encode(Rr), dtype=np.float64).reshape(len(Rr), -1)
    C = subject.decode(S) if subject.decode is not None else subject.canonicalize(Rr)
    CC = subject.canonicalize(C)
    p1 = np.degrees(subject.distance(Rr, C))
    p3 = np.degrees(rotation_angle(np.einsum("nji,njk->nik", C, CC)))
    bad = np.flatnonzero(p3 > P3_TOL_DEG)
    tie = np.degrees(subject.distance(C[bad], CC[bad])) <= P1_TOL_DEG if len(bad) else np.zeros(0, dtype=bool)
    same = int(np.isin(rows.back, bad[tie]).sum())  # counted per grid pose
    return _Core(S[rows.back], p1[rows.back], p3[rows.back], same)


def _one_blas_thread() -> contextlib.AbstractContextManager:
    """BLAS on one thread for the duration (with threadpoolctl; otherwise unchanged).

    The products here are small (``(22k, 13) @ (13, 39)`` in the decoder's steps, a
    ``(8192, d) @ (d, 1024)`` lookup): OpenBLAS's threads cost more than they bring, and on this
    shared 2-core machine the harmonic decoder ran 2.2-2.8x faster on one thread (wall and CPU),
    SARR's canonicalize 1.6x.
    """
    return threadpool_limits(limits=1, user_api="blas") if threadpool_limits is not None else contextlib.nullcontext()


def measure(
    subject: Subject,
    grid: RotationGrid,
    sym: SymmetryClass | RotationGroup,
    space: str,
    h_deg: float = 1.0,
    gimbal_deg: float = 5.0,
    max_worst: int = 10,
    p6_grid_pairs: int = P6_GRID_PAIRS,
    p6_random_pairs: int = P6_RANDOM_PAIRS,
) -> CheckResult:
    """Measure P1-P4 and P6 of ``subject`` on ``grid`` (the generic core of :func:`check`).

    Args:
        subject: the representation (:func:`sarr_subject`, :func:`harmonic_subject`).
        grid: the rotations.
        sym: the class or group, recorded in the result.
        space: the space's name, recorded in the result.
        h_deg: the small turn (degrees) of the P4 Lipschitz estimate.
        gimbal_deg: poses with ``|beta|`` this close to 90 deg count as gimbal.
        max_worst: how many worst pairs/poses to list.
        p6_grid_pairs, p6_random_pairs: how many random pairs of grid poses and of random SO(3)
            rotations P6 compares (besides the grid's neighbour pairs and coinciding values).
    """
    t0 = time.perf_counter()
    R = np.asarray(grid.matrices, dtype=np.float64)
    rows = _Rows.of(subject, grid)
    Re = None if subject.euler_frame is None else R @ subject.euler_frame.T
    gimbal = _gimbal_mask(grid, Re, gimbal_deg)
    with warnings.catch_warnings(), _one_blas_thread():
        warnings.simplefilter("ignore", RuntimeWarning)  # known failures are measured, not warned
        core = _measure_core(subject, R, rows)
        p2 = _measure_p2(subject, grid, rows, core.S, max_worst)
        p4 = _measure_p4(subject, grid, rows, core.S, h_deg)
        p6 = _measure_p6(subject, grid, rows, core.S, p4, gimbal, p6_grid_pairs, p6_random_pairs, max_worst)
    out = ~gimbal
    limit = _p4_limit(subject, Re, out)
    holds = _holds_on(np.ones(len(R), dtype=bool), core.p1, p2, core.p3, p4, limit, p6.margin)
    holds_out = _holds_on(out, core.p1, p2, core.p3, p4, limit, p6.margin_out)
    findings = Findings(space, holds, holds_out, _p4_bad(p4.jump, p4.lipschitz, limit) & out, p6.bad_pairs, p6.random_bad, R, p4.width_deg)
    expected = subject.explain(findings) if subject.explain else dict.fromkeys(PROPERTIES)
    return CheckResult(
        sym=sym,
        space=space,
        grid=grid,
        p1=P1Part(core.p1, float(core.p1.max(initial=0.0))),
        p2=p2,
        p3=P3Part(core.p3, float(core.p3.max(initial=0.0)), core.p3_same_class),
        p4=_p4_part(grid, p4, gimbal, limit, max_worst),
        p6=P6Part(p6.margin, p6.margin_out, p6.by_source, p6.pairs, p6.bad, p6.worst),
        gimbal=gimbal,
        holds=holds,
        holds_outside_gimbal=holds_out,
        expected=expected,
        representation=subject.name,
        seconds=time.perf_counter() - t0,
    )
