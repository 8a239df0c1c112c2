"""Measure where a representation holds: the properties P1-P4 of SPEC §4 on a rotation grid.

``check(sym, space)`` measures SARR; :func:`measure` does the same for any representation
given as a :class:`Subject` (an encoder, a decoder to rotations and a distance ``d_G``).
At every grid pose ``R``:

* **P1** equivalence: ``d_G(R, canonicalize(R))`` (degrees).
* **P2** uniqueness: ``|encode(R @ g) - encode(R)|`` for every ``g`` in ``G`` (sampled for a
  continuous group), and for every pair of grid poses that are visually identical to each
  other (``d_G = 0``: found with a KD-tree, not by canonicalizing).
* **P3** idempotence: ``angle(canonicalize(canonicalize(R)), canonicalize(R))`` (degrees).
* **P4** continuity: a local Lipschitz estimate ``|encode(R) - encode(R')| / d_G(R, R')`` over
  the grid's neighbours (found by rotation distance on the whole grid, so pairs straddle
  every seam: alpha and gamma at 0/360 deg, T's T1/T2 seam, beta across +-90 deg) and over
  small turns ``R' = R @ exp(+-h e_k)`` about each object axis, which cross the symmetry
  boundary wherever a pose lies on it; a jump test at ``h = 1e-6`` rad finds
  discontinuities.

Poses at or next to gimbal lock (``beta = +-90 deg``, where any Euler-based representation is
discontinuous) are masked in ``gimbal`` and reported separately.  Per-pose arrays are
aligned with ``result.grid.euler`` so plots and the web app can colour violations.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from . import sarr
from .grids import RotationGrid, make_grid
from .io.jsonfile import to_jsonable
from .symmetry import (
    ALL_CLASSES,
    SymLike,
    SymmetryClass,
    axis_rotation,
    format_kappa,
    kappa_to_json,
    known_failure,
    needs_y_fold,
    resolve,
    rotation_angle,
    symmetry_group,
    visual_distance,
)

__all__ = [
    "CheckResult",
    "Subject",
    "sarr_subject",
    "measure",
    "check",
    "check_all",
    "format_table",
    "PROPERTIES",
    "DEFAULT_SPACES",
]

PROPERTIES = ("P1", "P2", "P3", "P4")
DEFAULT_SPACES = ("T", "so3")

# Tolerances: poses closer than these count as equal.
P1_TOL_DEG = 1e-3
P3_TOL_DEG = 1e-3
P2_TOL = 1e-6  # max abs difference of representation components
JUMP_H = 1e-6  # rad, the step of the jump test
JUMP_TOL = 1e-3  # |d encode| above this over JUMP_H (an effective L of 1000) is a jump
P4_SLACK = 1.5  # L may exceed the largest finite kappa by this factor (nu terms)

GIMBAL_REASON = "only at gimbal lock (beta = +-90 deg), where Euler-based representations are discontinuous (SPEC §4)"
FOLD_REASON = (
    "the class-V fold makes SARR discontinuous where alpha crosses 0/180 deg: T crosses it at the T1/T2 seam "
    "(alpha 355 -> 5 deg; the paper takes T = T1 for class V, SPEC §2), SO(3) all along it (paper §3.7)"
)


@dataclass
class CheckResult:
    """P1-P4 measured on one grid for one class.

    Per-pose arrays have shape ``(N,)`` and follow ``grid.euler`` row order.

    Attributes:
        sym: the class checked.
        space: the space's name as asked (``"T"``, ``"so3"``, ...).
        grid: the rotation grid.
        p1_deg: ``d_G(R, canonicalize(R))`` per pose, degrees.
        p1_max_deg: its maximum.
        p2_diff: per pose, the largest SARR difference to any visually identical pose.
        p2_bad: per pose, ``p2_diff > P2_TOL``.
        p2_violations: number of (pose, g) and (pose, pose) pairs with differing SARR.
        p2_pairs_checked: how many such pairs were compared.
        p2_grid_pairs: how many of them pair a grid pose with the first grid pose that looks
            identical to it (found geometrically; one pair per pose that has a twin).
        p2_worst: the worst pairs, up to ``max_worst`` of each kind (``partner`` is ``"R @ g"``
            or ``"grid pose"``), as dicts with poses in degrees and the SARR difference.
        p3_deg: per pose, ``angle(C(C(R)), C(R))`` degrees; ``p3_max_deg`` its maximum.
        lipschitz: per pose local Lipschitz estimate w.r.t. ``d_G`` (nan where undefined).
        lipschitz_max: max over non-gimbal poses; ``lipschitz_quantiles`` 50/90/99 %.
        lipschitz_gimbal_max: max over gimbal poses (nan if none).
        lipschitz_limit: the bound P4 is held to (largest finite kappa x slack / cos beta).
        jump: per pose, a discontinuity found by the jump test.
        gimbal: per pose, at or next to gimbal lock.
        holds: property -> whether it holds on the whole grid.
        holds_outside_gimbal: the same with gimbal poses left out.
        expected: property -> why its failure is expected (SPEC §3/§4), or None.
        p4_worst: the poses with the largest Lipschitz estimate (non-gimbal first), each with
            the neighbour it was measured against where that was a grid pose.
        p4_pairs: how many pairs of neighbouring grid rotations P4 compared.
        mesh_report: with ``mesh``: the geometry's verdict (``kappa_mesh``, ``p1_max_mm``,
            ``p2_violations``, ``fits``, ``why``); ``holds`` then also has ``P1_mesh``/``P2_mesh``.
        mesh_p1_mm: with ``mesh``: per pose, how far (mm) the canonic pose looks from ``R``.
        seconds: wall time of the check.
    """

    sym: SymmetryClass
    space: str
    grid: RotationGrid
    p1_deg: np.ndarray
    p1_max_deg: float
    p2_diff: np.ndarray
    p2_bad: np.ndarray
    p2_violations: int
    p2_pairs_checked: int
    p2_grid_pairs: int
    p2_worst: list[dict]
    p3_deg: np.ndarray
    p3_max_deg: float
    lipschitz: np.ndarray
    lipschitz_max: float
    lipschitz_quantiles: dict[str, float]
    lipschitz_gimbal_max: float
    lipschitz_limit: float
    jump: np.ndarray
    gimbal: np.ndarray
    holds: dict[str, bool]
    holds_outside_gimbal: dict[str, bool]
    expected: dict[str, str | None]
    p4_worst: list[dict] = field(default_factory=list)
    p4_pairs: int = 0
    mesh_report: dict | None = None
    mesh_p1_mm: np.ndarray | None = None
    frame_change: bool = False
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        """Every property holds, or fails only where SPEC says it is expected to."""
        return all(v or self.expected.get(p) for p, v in self.holds.items())

    @property
    def all_hold(self) -> bool:
        return all(self.holds.values())

    def status(self, prop: str) -> str:
        """``"holds"``, ``"fails (expected)"`` or ``"FAILS"``."""
        if self.holds[prop]:
            return "holds"
        return "fails (expected)" if self.expected.get(prop) else "FAILS"

    def to_dict(self, per_pose: bool = False) -> dict:
        """A JSON-ready record (``class``, ``kappa``, ``space`` and the figures).

        Args:
            per_pose: also include the per-pose arrays (lists, ``null`` for nan).
        """
        d: dict[str, Any] = {
            "class": self.sym.name,
            "kappa": kappa_to_json(self.sym.kappa),
            "space": self.space,
            "grid": self.grid.name,
            "frame_change": self.frame_change,
            "poses": len(self.grid),
            "P1": {"max_deg": self.p1_max_deg, "holds": self.holds["P1"]},
            "P2": {
                "violations": int(self.p2_violations),
                "pairs_checked": int(self.p2_pairs_checked),
                "grid_pairs": int(self.p2_grid_pairs),
                "bad_poses": int(self.p2_bad.sum()),
                "bad_poses_gimbal": int((self.p2_bad & self.gimbal).sum()),
                "max_diff": float(self.p2_diff.max()) if len(self.p2_diff) else 0.0,
                "worst": self.p2_worst,
                "holds": self.holds["P2"],
            },
            "P3": {"max_deg": self.p3_max_deg, "holds": self.holds["P3"]},
            "P4": {
                "lipschitz_max": self.lipschitz_max,
                "lipschitz_quantiles": self.lipschitz_quantiles,
                "lipschitz_limit": self.lipschitz_limit,
                "largest_finite_kappa": _largest_finite(self.sym.kappa),
                "neighbour_pairs": int(self.p4_pairs),
                "jumps": int((self.jump & ~self.gimbal).sum()),
                "jumps_gimbal": int((self.jump & self.gimbal).sum()),
                "lipschitz_gimbal_max": self.lipschitz_gimbal_max,
                "worst": self.p4_worst,
                "holds": self.holds["P4"],
            },
            "gimbal_poses": int(self.gimbal.sum()),
            "holds": dict(self.holds),
            "holds_outside_gimbal": dict(self.holds_outside_gimbal),
            "expected": dict(self.expected),
            "ok": self.ok,
            "seconds": round(self.seconds, 3),
        }
        if self.mesh_report is not None:
            d["mesh"] = self.mesh_report
        if per_pose:
            d["per_pose"] = {
                "euler_deg": np.round(self.grid.euler_deg, 6),
                "p1_deg": self.p1_deg,
                "p2_bad": self.p2_bad,
                "p3_deg": self.p3_deg,
                "lipschitz": self.lipschitz,
                "jump": self.jump,
                "gimbal": self.gimbal,
            }
            if self.mesh_p1_mm is not None:
                d["per_pose"]["mesh_p1_mm"] = self.mesh_p1_mm
        return to_jsonable(d, digits=9)


def _largest_finite(kappa: Sequence[float]) -> int:
    fin = [int(k) for k in kappa if not math.isinf(k)]
    return max(fin) if fin else 1


# --------------------------------------------------------------------------------------
# What is measured: a representation of rotations under a symmetry group


Rotations = np.ndarray  # (N, 3, 3)


@dataclass(frozen=True)
class Subject:
    """A representation P1-P4 are measured for (SARR here; any encoder/decoder pair fits).

    Attributes:
        name: a label, e.g. ``"sarr"``.
        encode: ``(N, 3, 3) -> (N, d)``: the representation's values, flattened.
        canonicalize: ``(N, 3, 3) -> (N, 3, 3)``: the rotation ``decode(encode(R))``.
        distance: ``d_G(R1, R2)`` in radians, ``(N, 3, 3), (N, 3, 3) -> (N,)``.
        group_elements: ``(n, 3, 3)`` turns ``g`` (identity excluded) for P2's
            ``encode(R @ g) == encode(R)``; a sample where the group is continuous.
        identical_pairs: ``grid -> (M, 2)`` pairs ``(rep, i)`` of grid poses that look identical.
        lipschitz_scale: the P4 bound before slack and the ``1 / cos(beta)`` factor.
        euler_frame: ``F`` such that the representation's Euler angles are those of
            ``R @ F.T`` (gimbal lock is there); None for a representation without gimbal lock.
        explain: ``(space, holds, holds_outside_gimbal, p4_bad, R, width_deg) -> {prop: reason}``:
            why each failing property is expected to fail, or None (a failure then shows NO!).
    """

    name: str
    encode: Callable[[Rotations], np.ndarray]
    canonicalize: Callable[[Rotations], Rotations]
    distance: Callable[[Rotations, Rotations], np.ndarray]
    group_elements: np.ndarray
    identical_pairs: Callable[[RotationGrid], np.ndarray]
    lipschitz_scale: float = 1.0
    euler_frame: np.ndarray | None = None
    explain: Callable[..., dict[str, str | None]] | None = None


def _group_samples(sym: SymmetryClass, n_continuous: int) -> np.ndarray:
    """Explicit group elements to test P2 with (identity excluded)."""
    G = symmetry_group(sym.kappa)
    if G.is_so3:
        from scipy.spatial.transform import Rotation

        els = Rotation.random(2 * n_continuous, random_state=12345).as_matrix()
    elif G.is_finite:
        els = G.elements
    else:
        # Turns at irregular angles (not multiples of the grid step) about the axis, per coset.
        phis = (np.arange(1, n_continuous + 1) * (2 * math.pi * 0.6180339887498949)) % (2 * math.pi)
        turns = np.stack([axis_rotation(G.continuous_axis, p) for p in phis])  # type: ignore[arg-type]
        els = np.concatenate([np.eye(3)[None], turns])
        els = np.einsum("hij,pjk->hpik", G.elements, els).reshape(-1, 3, 3)
    keep = rotation_angle(els) > 1e-9
    return els[keep]


def sarr_subject(sym: SymLike, frame_change: bool = False, n_continuous: int = 12) -> Subject:
    """SARR of a class as a :class:`Subject`.

    Args:
        sym: class name, kappa or :class:`SymmetryClass`.
        frame_change: for kappa with a known frame change (CUB_XZ, CUB_YZ, SPEC §3) encode
            ``SARR(R @ F.T)`` with the changed kappa and canonicalize with ``frame_change=True``.
        n_continuous: group elements sampled per coset of a continuous group for P2.
    """
    cls = resolve(sym)
    fc = sarr.frame_change_for(cls) if frame_change else None
    F = fc.F if fc is not None else np.eye(3)
    sym_f = fc.after if fc is not None else cls

    def encode(R: Rotations) -> np.ndarray:
        # sarr.forward is looked up at call time (tests swap it for broken representations).
        M = R if fc is None else R @ F.T
        return np.asarray(sarr.forward(M, sym_f)).reshape(*R.shape[:-2], 6)

    return Subject(
        name="sarr",
        encode=encode,
        canonicalize=lambda R: sarr.canonicalize(R, cls, frame_change=fc is not None),
        distance=lambda R1, R2: visual_distance(R1, R2, cls),
        group_elements=_group_samples(cls, n_continuous),
        identical_pairs=lambda grid: _visually_identical_pairs(grid, cls),
        lipschitz_scale=float(_largest_finite(cls.kappa)),
        euler_frame=F,
        explain=_sarr_explain(cls, fc is not None),
    )


def _sarr_explain(cls: SymmetryClass, frame_changed: bool) -> Callable[..., dict[str, str | None]]:
    """Why each failing property of SARR is expected to fail (SPEC §3, §4, paper §3.7), or None."""
    why = None if frame_changed else known_failure(cls.kappa)  # the frame change is the fix

    def explain(space: str, holds: dict, holds_out: dict, p4_bad: np.ndarray, R: Rotations, width_deg: float) -> dict:
        exp: dict[str, str | None] = {p: None for p in PROPERTIES}
        for p in PROPERTIES:
            if holds[p]:
                continue
            if holds_out.get(p, False):
                exp[p] = GIMBAL_REASON
            elif why:
                # The per-axis fold cannot express G(kappa); in T it shows too, since the turns g
                # of P2 take T poses to identical-looking poses elsewhere in SO(3).
                exp[p] = f"SPEC §3 (known failure for this kappa): {why}"
            elif p == "P4" and needs_y_fold(cls.kappa) and holds_out["P1"] and holds_out["P2"]:
                # Expected only where every violation lies next to the fold boundary (measured).
                if _next_to_fold_boundary(R[p4_bad], width_deg).all():
                    exp[p] = FOLD_REASON
        return exp

    return explain


def _next_to_fold_boundary(R: Rotations, width_deg: float) -> np.ndarray:
    """Whether each rotation is within ``width_deg`` of the class-V fold boundary alpha = 0/180 deg.

    The boundary is where ``R e_z`` lies in the x-z plane (``R[1, 2] = 0``); the rotation
    angle to it is ``asin(|R[1, 2]|)``.
    """
    return np.degrees(np.arcsin(np.clip(np.abs(R[:, 1, 2]), 0.0, 1.0))) <= width_deg + 1e-6


def _visually_identical_pairs(grid: RotationGrid, sym: SymmetryClass) -> np.ndarray:
    """``(M, 2)`` pairs ``(rep, i)``: every grid pose ``i`` that looks identical (``d_G = 0``)
    to an earlier one, paired with the first pose ``rep`` of its group of identical poses.

    Found geometrically, not by canonicalizing: for a finite group the poses ``R @ g`` are
    looked up among the grid's matrices (KD-tree); for a continuous axis the axis direction
    in camera coordinates (up to sign where the group flips it) identifies a pose's orbit.
    Star pairs keep the work linear in the grid size (an orbit of 72 poses gives 71 pairs).
    """
    R = grid.matrices
    N = len(R)
    G = symmetry_group(sym.kappa)
    if G.is_so3:  # every pose looks the same
        labels = np.zeros(N, dtype=np.int64)
    elif G.is_finite:
        labels = _finite_orbit_labels(grid, G.elements)
    else:
        ax = G.continuous_axis
        key = R[:, :, ax].copy()  # the symmetry axis in camera coordinates
        if len(G.elements) > 1:  # flips: the axis only up to sign
            lead = np.argmax(np.abs(key) > 1e-9, axis=1)
            key *= np.where(key[np.arange(N), lead] < 0, -1.0, 1.0)[:, None]
        _, labels = np.unique(np.round(key, 7) + 0.0, axis=0, return_inverse=True)
        labels = labels.reshape(-1)
    return _star_pairs(labels)


def _finite_orbit_labels(grid: RotationGrid, elements: np.ndarray) -> np.ndarray:
    """Per pose, a label shared by exactly the grid poses ``R @ g`` (``g`` in ``elements``) of its orbit.

    Duplicated rotations share their :attr:`~RotationGrid.distinct` representative; the
    representatives' turns ``R @ g`` are looked up by quaternion.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    U = len(grid.reps)
    ii, jj = [np.arange(U)], [np.arange(U)]
    for g in elements:
        j = grid.index.find_turned(g)
        ii.append(np.flatnonzero(j >= 0))
        jj.append(j[j >= 0])
    a, b = np.concatenate(ii), np.concatenate(jj)
    _, labels = connected_components(coo_matrix((np.ones(len(a)), (a, b)), shape=(U, U)), directed=False)
    rep_slot = np.empty(len(grid), dtype=np.int64)
    rep_slot[grid.reps] = np.arange(U)
    return labels[rep_slot[grid.distinct]]


def _star_pairs(labels: np.ndarray) -> np.ndarray:
    """``(M, 2)`` pairs ``(first pose of its label, pose)`` for every pose that is not the first."""
    N = len(labels)
    if N == 0:
        return np.zeros((0, 2), dtype=np.int64)
    first = np.full(labels.max() + 1, N, dtype=np.int64)
    np.minimum.at(first, labels, np.arange(N))
    rep = first[labels]
    others = np.flatnonzero(rep != np.arange(N))
    return np.stack([rep[others], others], axis=1).astype(np.int64)


# --------------------------------------------------------------------------------------
# The measurements, one step each


def _sarr_diff(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Max abs component difference of ``(..., d)`` values."""
    return np.abs(A - B).max(axis=-1)


def _right(R: Rotations, g: np.ndarray) -> Rotations:
    """``R @ g`` for ``(N, 3, 3)`` rotations and one ``(3, 3)`` turn (einsum: no BLAS threads to wait for)."""
    return np.einsum("nij,jk->nik", R, g)


def _axis_turns(h: float) -> np.ndarray:
    """``(6, 3, 3)``: turns by +h about the object's x, y, z axes, then by -h."""
    return np.stack([axis_rotation(axis, sign * h) for sign in (1.0, -1.0) for axis in range(3)])


def _ratio(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    """``num / den``; nan where both vanish (visually identical, same value), inf where only den does."""
    out = np.full(num.shape, np.nan)
    pos = den > 1e-12
    out[pos] = num[pos] / den[pos]
    out[~pos & (num > P2_TOL)] = np.inf
    return out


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


def _p2_group(subject: Subject, R: Rotations, S: np.ndarray, max_worst: int) -> tuple[np.ndarray, int, list[tuple[float, int, int]]]:
    """P2 (a): ``encode(R @ g)`` vs ``encode(R)``: per-pose worst difference, violations, worst (diff, pose, g)."""
    diff = np.zeros(len(R))
    violations = 0
    worst: list[tuple[float, int, int]] = []
    for gi, g in enumerate(subject.group_elements):
        d = _sarr_diff(subject.encode(_right(R, g)), S)
        bad = d > P2_TOL
        violations += int(bad.sum())
        diff = np.maximum(diff, d)
        if bad.any():
            top = np.argsort(-d)[:max_worst]
            worst.extend((float(d[i]), int(i), gi) for i in top if bad[i])
    return diff, violations, worst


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


@dataclass
class _P2:
    diff: np.ndarray
    violations: int
    checked: int
    grid_pairs: int
    worst: list[dict]


def _measure_p2(subject: Subject, grid: RotationGrid, S: np.ndarray, max_worst: int) -> _P2:
    R = grid.matrices
    diff, violations, per_g = _p2_group(subject, R, S, max_worst)
    pairs = subject.identical_pairs(grid)
    v_grid, per_pair = _p2_grid(S, pairs, diff, max_worst)
    els = subject.group_elements
    eul = grid.euler_deg
    worst = [
        {
            "pose": i,
            "euler_deg": _pose(eul, i),
            "partner": "R @ g",
            "partner_euler_deg": np.round(np.degrees(sarr.matrix_to_euler(R[i] @ els[gi])), 6).tolist(),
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
    return _P2(diff, violations + v_grid, len(R) * len(els) + len(pairs), len(pairs), worst)


def _pose(eul: np.ndarray, i: int) -> list[float]:
    return [round(float(v), 6) for v in eul[i]]


@dataclass
class _P4:
    lipschitz: np.ndarray
    jump: np.ndarray
    partner: np.ndarray  # per pose, the grid pose of its largest pair estimate (-1: a small turn)
    pairs: int
    width_deg: float  # the largest angle between compared poses (degrees)


def _pair_lipschitz(subject: Subject, grid: RotationGrid, S: np.ndarray, nb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per pose, the largest ``|dS| / d_G`` over its neighbour pairs (nan: none) and that neighbour (-1: none).

    ``nb`` pairs distinct rotations; a pose that repeats another rotation gets its values.
    """
    R = grid.matrices
    N = len(R)
    i, j = nb[:, 0], nb[:, 1]
    L = _ratio(np.linalg.norm(S[i] - S[j], axis=1), subject.distance(R[i], R[j]))
    pose, other, val = np.concatenate([i, j]), np.concatenate([j, i]), np.concatenate([L, L])
    order = np.lexsort((-np.nan_to_num(val, nan=-1.0), pose))  # by pose, largest value first
    first = np.unique(pose[order], return_index=True)[1]
    lip = np.full(N, np.nan)
    partner = np.full(N, -1, dtype=np.int64)
    top = order[first]
    lip[pose[top]] = val[top]
    partner[pose[top]] = other[top]
    return lip[grid.distinct], partner[grid.distinct]


def _measure_p4(subject: Subject, grid: RotationGrid, S: np.ndarray, h_deg: float) -> _P4:
    """Lipschitz estimates over small turns and over the grid's neighbour pairs, and the jump test."""
    R = grid.matrices
    N = len(R)
    lip = np.full(N, np.nan)
    eye = np.eye(3)[None]
    for dR in _axis_turns(math.radians(h_deg)):
        # The group acts on the right, so d_G(R, R @ dR) = d_G(I, dR) for every pose.
        den = np.full(N, float(subject.distance(eye, dR[None])[0]))
        lip = np.fmax(lip, _ratio(np.linalg.norm(subject.encode(_right(R, dR)) - S, axis=1), den))
    partner = np.full(N, -1, dtype=np.int64)
    nb = grid.neighbours()
    width = h_deg
    if len(nb):
        pair_lip, pair_partner = _pair_lipschitz(subject, grid, S, nb)
        wins = ~np.isnan(pair_lip) & ~(np.nan_to_num(lip, nan=-1.0) >= pair_lip)
        partner = np.where(wins, pair_partner, -1)
        lip = np.fmax(lip, pair_lip)
        if grid.step_deg is not None:  # structured: pairs are at most one step apart
            width = max(width, grid.step_deg)
        else:
            gap = rotation_angle(np.einsum("nji,njk->nik", R[nb[:, 0]], R[nb[:, 1]]))
            width = max(width, float(np.degrees(gap.max())))
    jump = np.zeros(N, dtype=bool)
    for dR in _axis_turns(JUMP_H):
        jump |= _sarr_diff(subject.encode(_right(R, dR)), S) > JUMP_TOL
    return _P4(lip, jump, partner, int(len(nb)), width)


def _p4_limit(subject: Subject, Re: Rotations | None, out: np.ndarray) -> float:
    """The bound P4 is held to: scale x slack / the smallest ``cos(beta)`` outside gimbal lock."""
    cmin = 1.0
    if Re is not None and out.any():
        cmin = float(np.hypot(Re[out, 0, 0], Re[out, 0, 1]).min())
    return P4_SLACK * subject.lipschitz_scale / max(cmin, 1e-3)


def _holds_on(mask: np.ndarray, p1: np.ndarray, p2_bad: np.ndarray, p3: np.ndarray, p4: _P4, limit: float) -> dict[str, bool]:
    lip = p4.lipschitz
    lm = lip[mask & np.isfinite(lip)]
    return {
        "P1": bool(p1[mask].max(initial=0.0) <= P1_TOL_DEG),
        "P2": bool(not p2_bad[mask].any()),
        "P3": bool(p3[mask].max(initial=0.0) <= P3_TOL_DEG),
        "P4": not bool(p4.jump[mask].any()) and not bool(np.isinf(lip[mask]).any()) and (len(lm) == 0 or float(lm.max()) <= limit),
    }


def _p4_bad(p4: _P4, limit: float) -> np.ndarray:
    """Per pose: a jump, an infinite ratio or a Lipschitz estimate over ``limit``."""
    with np.errstate(invalid="ignore"):
        return p4.jump | np.isinf(p4.lipschitz) | (np.nan_to_num(p4.lipschitz, nan=0.0) > limit)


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


def measure(
    subject: Subject,
    grid: RotationGrid,
    sym: SymmetryClass,
    space: str,
    h_deg: float = 1.0,
    gimbal_deg: float = 5.0,
    max_worst: int = 10,
) -> CheckResult:
    """Measure P1-P4 of ``subject`` on ``grid`` (the generic core of :func:`check`).

    Args:
        subject: the representation (:func:`sarr_subject` for SARR).
        grid: the rotations.
        sym: the class, recorded in the result.
        space: the space's name, recorded in the result.
        h_deg: the small turn (degrees) of the P4 Lipschitz estimate.
        gimbal_deg: poses with ``|beta|`` this close to 90 deg count as gimbal.
        max_worst: how many worst pairs/poses to list.
    """
    t0 = time.perf_counter()
    R = np.asarray(grid.matrices, dtype=np.float64)
    N = len(R)
    Re = None if subject.euler_frame is None else R @ subject.euler_frame.T
    gimbal = _gimbal_mask(grid, Re, gimbal_deg)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # known failures are measured, not warned
        S = subject.encode(R)
        C = subject.canonicalize(R)
        CC = subject.canonicalize(C)
        p1 = np.degrees(subject.distance(R, C))
        p3 = np.degrees(rotation_angle(np.einsum("nji,njk->nik", C, CC)))
        p2 = _measure_p2(subject, grid, S, max_worst)
        p4 = _measure_p4(subject, grid, S, h_deg)
    p2_bad = p2.diff > P2_TOL
    out = ~gimbal
    limit = _p4_limit(subject, Re, out)
    holds = _holds_on(np.ones(N, dtype=bool), p1, p2_bad, p3, p4, limit)
    holds_out = _holds_on(out, p1, p2_bad, p3, p4, limit)
    p4_bad = _p4_bad(p4, limit) & out
    expected = subject.explain(space, holds, holds_out, p4_bad, R, p4.width_deg) if subject.explain else dict.fromkeys(PROPERTIES)
    lip_max, quantiles, lip_gmax = _lipschitz_summary(p4.lipschitz, gimbal)
    return CheckResult(
        sym=sym,
        space=space,
        grid=grid,
        p1_deg=p1,
        p1_max_deg=float(p1.max(initial=0.0)),
        p2_diff=p2.diff,
        p2_bad=p2_bad,
        p2_violations=p2.violations,
        p2_pairs_checked=p2.checked,
        p2_grid_pairs=p2.grid_pairs,
        p2_worst=p2.worst,
        p3_deg=p3,
        p3_max_deg=float(p3.max(initial=0.0)),
        lipschitz=p4.lipschitz,
        lipschitz_max=lip_max,
        lipschitz_quantiles=quantiles,
        lipschitz_gimbal_max=lip_gmax,
        lipschitz_limit=limit,
        jump=p4.jump,
        gimbal=gimbal,
        holds=holds,
        holds_outside_gimbal=holds_out,
        expected=expected,
        p4_worst=_p4_worst(grid, p4, gimbal, max_worst),
        p4_pairs=p4.pairs,
        seconds=time.perf_counter() - t0,
    )


# --------------------------------------------------------------------------------------
# The check


def _add_mesh_report(res: CheckResult, mesh: Any, mesh_tol_mm: float | None, frame_change: bool) -> None:
    """Judge P1/P2 from the geometry too (``P1_mesh``, ``P2_mesh``; SPEC §6's distance rule)."""
    from .geometry.detect import mesh_fit

    R = res.grid.matrices
    C = sarr.canonicalize(R, res.sym, frame_change=frame_change)
    report = mesh_fit(mesh, res.sym, R, C, tol_mm=mesh_tol_mm)
    res.mesh_p1_mm = np.asarray(report.pop("p1_mm"), dtype=np.float64)
    res.mesh_report = report
    # Judged by the geometry: the canonic pose must look like R (P1), and the mesh's own
    # symmetries must not change SARR (P2).
    res.holds["P1_mesh"] = res.holds_outside_gimbal["P1_mesh"] = report["p1_bad_poses"] == 0
    res.holds["P2_mesh"] = res.holds_outside_gimbal["P2_mesh"] = report["p2_violations"] == 0
    res.expected["P1_mesh"] = res.expected["P2_mesh"] = None


def _default_gimbal_deg(space: str, step: float | None) -> float:
    """Half the grid step, at least 1 deg (SO(3) default step 10, else 5)."""
    return max(1.0, 0.5 * (step or (10.0 if space.lower().startswith("so") else 5.0)))


def check(
    sym: SymLike,
    space: str = "T",
    step: float | None = None,
    n: int = 5000,
    seed: int = 0,
    mesh: Any = None,
    grid: RotationGrid | None = None,
    n_continuous: int = 12,
    h_deg: float = 1.0,
    gimbal_deg: float | None = None,
    max_worst: int = 10,
    mesh_tol_mm: float | None = None,
    frame_change: bool = False,
) -> CheckResult:
    """Measure P1-P4 of SARR for a class on a rotation space.

    Args:
        sym: class name, kappa (``"1,1,inf"``, ``(1, 1, inf)``) or :class:`SymmetryClass`.
        space: ``"T"``, ``"T1"``, ``"T2"``, ``"so3"`` (Euler grid) or ``"random"``.
        step: grid step in degrees (gamma step for T, default 5; SO(3) default 10).
        n, seed: size and seed of a ``"random"`` grid.
        mesh: a ``trimesh.Trimesh`` (or path): also measure from the geometry itself
            whether ``sym`` fits the mesh (see :func:`sarr_viz.geometry.detect.mesh_fit`),
            stored in ``result.mesh_report``.
        grid: use this grid instead of ``space``/``step`` (the result's space is its name).
        n_continuous: group elements sampled per coset of a continuous group for P2.
        h_deg: the small turn (degrees) of the P4 Lipschitz estimate.
        gimbal_deg: poses with ``|beta|`` this close to 90 deg count as gimbal (default:
            half the grid step, at least 1 deg; the locked poses' grid neighbours always do).
        max_worst: how many worst pairs/poses to list.
        mesh_tol_mm: tolerance for ``mesh`` mode (default: strict detection tolerance).
        frame_change: for kappa with a known frame change (CUB_XZ, CUB_YZ, SPEC §3) measure
            SARR in the frame that puts the 4-fold axis on z: ``SARR(R @ F.T)`` with the
            changed kappa, and ``canonicalize(R, frame_change=True)``.

    Returns:
        :class:`CheckResult`.
    """
    t0 = time.perf_counter()
    cls = resolve(sym)
    g_ = grid if grid is not None else make_grid(space, step=step, n=n, seed=seed)
    space_name = space if grid is None else g_.name
    changed = frame_change and sarr.frame_change_for(cls) is not None
    subject = sarr_subject(cls, frame_change=changed, n_continuous=n_continuous)
    res = measure(
        subject, g_, cls, space_name, h_deg=h_deg,
        gimbal_deg=gimbal_deg if gimbal_deg is not None else _default_gimbal_deg(space, step), max_worst=max_worst,
    )
    res.frame_change = changed
    if mesh is not None:
        _add_mesh_report(res, mesh, mesh_tol_mm, changed)
    res.seconds = time.perf_counter() - t0
    return res


def check_all(
    classes: Iterable[SymLike] | None = None,
    spaces: Sequence[str] = DEFAULT_SPACES,
    step: float | None = 10,
    progress: bool = False,
    **kwargs: Any,
) -> list[CheckResult]:
    """:func:`check` for every shipped class (or ``classes``) on every space.

    ``step`` applies to the SO(3) grid (T keeps its own 5 deg gamma step).  Each space's
    grid (and its neighbour graph) is built once and shared by all classes.
    """
    items = list(classes) if classes is not None else list(ALL_CLASSES.values())
    jobs = [(c, s) for c in items for s in spaces]
    it: Iterable = jobs
    if progress:
        from tqdm import tqdm

        it = tqdm(jobs, desc="check", unit="class-space")
    grids: dict[str, RotationGrid] = {}
    out = []
    for c, s in it:
        st = step if s.lower().startswith("so") else None
        if s not in grids:
            grids[s] = make_grid(s, step=st, n=kwargs.get("n", 5000), seed=kwargs.get("seed", 0))
        res = check(c, s, step=st, grid=grids[s], **{k: v for k, v in kwargs.items() if k not in ("n", "seed")})
        res.space = s
        out.append(res)
    return out


def format_table(results: Sequence[CheckResult]) -> str:
    """The human-readable "where SARR holds" table."""
    head = ["class", "kappa", "space", "poses", "P1 max deg", "P2 viol.", "P3 max deg", "P4 L max", "L lim", "gimbal L", "P1", "P2", "P3", "P4"]
    with_mesh = any(r.mesh_report is not None for r in results)
    if with_mesh:
        head += ["mesh fits"]
    rows = []
    mark = {"holds": "yes", "fails (expected)": "no*", "FAILS": "NO!"}
    for r in results:
        rows.append(
            [
                r.sym.name + (" (frame change)" if r.frame_change else ""),
                format_kappa(r.sym.kappa),
                r.space,
                str(len(r.grid)),
                f"{r.p1_max_deg:.3g}",
                str(r.p2_violations),
                f"{r.p3_max_deg:.3g}",
                "const" if math.isnan(r.lipschitz_max) else f"{r.lipschitz_max:.3g}",
                f"{r.lipschitz_limit:.3g}",
                "-" if math.isnan(r.lipschitz_gimbal_max) else f"{r.lipschitz_gimbal_max:.3g}",
            ]
            + [mark[r.status(p)] for p in PROPERTIES]
            + ([("yes" if r.mesh_report["fits"] else "NO!") if r.mesh_report else "-"] if with_mesh else [])
        )
    widths = [max(len(h), *(len(row[i]) for row in rows)) if rows else len(h) for i, h in enumerate(head)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(head, widths)), "  ".join("-" * w for w in widths)]
    lines += ["  ".join(c.ljust(w) for c, w in zip(row, widths)) for row in rows]
    by_reason: dict[str, list[str]] = {}
    for r in results:
        for p in PROPERTIES:
            if not r.holds[p] and r.expected.get(p):
                by_reason.setdefault(str(r.expected[p]), []).append(f"{r.sym.name} {r.space} {p}")
    notes = [f"* {reason}: {', '.join(where)}" for reason, where in by_reason.items()]
    for r in results:
        if r.mesh_report is not None:
            m = r.mesh_report
            notes.append(
                f"mesh: kappa of the mesh {','.join(str(k) for k in m['kappa_mesh'])}; canonic poses up to {m['p1_max_mm']:.3g} mm "
                f"off (tolerance {m['tolerance_mm']:.3g} mm); {m['p2_violations']} SARR changes under the mesh's symmetries"
                + (f": {m['why']}" if m["why"] else ": the kappa fits the mesh")
            )
    lines.append("")
    lines.append("yes = holds on every pose; no* = fails where expected (reason below); NO! = fails unexpectedly")
    lines += notes
    return "\n".join(lines)


def violation_masks(result: CheckResult) -> tuple[np.ndarray, np.ndarray]:
    """Which poses of a :func:`check` violate P2 and P4: ``(p2, p4)``, both ``(N,)`` bool.

    Args:
        result: a :class:`CheckResult` (per-pose arrays follow ``result.grid.euler``).

    Returns:
        ``p2``: the poses whose SARR differs from that of a visually identical pose
        (``result.p2_bad``).  ``p4``: the poses where the jump test finds a discontinuity
        or the local Lipschitz estimate is infinite or above ``result.lipschitz_limit``;
        poses at gimbal lock (``result.gimbal``, where every Euler-based representation
        is discontinuous) are left out of ``p4`` and counted apart by the caller.
    """
    p2 = np.asarray(result.p2_bad, dtype=bool)
    lip = np.asarray(result.lipschitz, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        over = np.isinf(lip) | (np.nan_to_num(lip, nan=0.0, posinf=np.inf) > result.lipschitz_limit)
    p4 = (np.asarray(result.jump, dtype=bool) | over) & ~np.asarray(result.gimbal, dtype=bool)
    return p2, p4
