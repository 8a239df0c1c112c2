"""Measure where SARR holds: the properties P1-P4 of SPEC §4 on a rotation grid.

``check(sym, space)`` evaluates, at every grid pose ``R``:

* **P1** equivalence: ``d_G(R, canonicalize(R))`` (degrees).
* **P2** uniqueness: ``|SARR(R @ g) - SARR(R)|`` for every ``g`` in ``G`` (sampled for a
  continuous group), and for every pair of grid poses that are visually identical to each
  other (``d_G = 0``: found with a KD-tree, not by canonicalizing).
* **P3** idempotence: ``angle(canonicalize(canonicalize(R)), canonicalize(R))`` (degrees).
* **P4** continuity: a local Lipschitz estimate ``|SARR(R) - SARR(R')| / d_G(R, R')`` over the
  grid neighbours (with wrap-around) and over small turns ``R' = R @ exp(+-h e_k)`` about
  each object axis, which cross the symmetry boundary wherever a pose lies on it; a jump
  test at ``h = 1e-6`` rad finds discontinuities.

Poses at or next to gimbal lock (``beta = +-90 deg``, where any Euler-based representation is
discontinuous) are masked in ``gimbal`` and reported separately.  Per-pose arrays are
aligned with ``result.grid.euler`` so plots and the web app can colour violations.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Iterable, Sequence

import numpy as np

from .grids import RotationGrid, make_grid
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

__all__ = ["CheckResult", "check", "check_all", "format_table", "PROPERTIES", "DEFAULT_SPACES"]

PROPERTIES = ("P1", "P2", "P3", "P4")
DEFAULT_SPACES = ("T", "so3")

# Tolerances: poses closer than these count as equal.
P1_TOL_DEG = 1e-3
P3_TOL_DEG = 1e-3
P2_TOL = 1e-6  # max abs difference of SARR components
JUMP_H = 1e-6  # rad, the step of the jump test
JUMP_TOL = 1e-3  # |dSARR| above this over JUMP_H (an effective L of 1000) is a jump
P4_SLACK = 1.5  # L may exceed the largest finite kappa by this factor (nu terms)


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
        p4_worst: the poses with the largest Lipschitz estimate (non-gimbal first).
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
            "P1": {"max_deg": _f(self.p1_max_deg), "holds": self.holds["P1"]},
            "P2": {
                "violations": int(self.p2_violations),
                "pairs_checked": int(self.p2_pairs_checked),
                "grid_pairs": int(self.p2_grid_pairs),
                "bad_poses": int(self.p2_bad.sum()),
                "bad_poses_gimbal": int((self.p2_bad & self.gimbal).sum()),
                "max_diff": _f(float(self.p2_diff.max()) if len(self.p2_diff) else 0.0),
                "worst": self.p2_worst,
                "holds": self.holds["P2"],
            },
            "P3": {"max_deg": _f(self.p3_max_deg), "holds": self.holds["P3"]},
            "P4": {
                "lipschitz_max": _f(self.lipschitz_max),
                "lipschitz_quantiles": {k: _f(v) for k, v in self.lipschitz_quantiles.items()},
                "lipschitz_limit": _f(self.lipschitz_limit),
                "largest_finite_kappa": _largest_finite(self.sym.kappa),
                "jumps": int((self.jump & ~self.gimbal).sum()),
                "jumps_gimbal": int((self.jump & self.gimbal).sum()),
                "lipschitz_gimbal_max": _f(self.lipschitz_gimbal_max),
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
                "euler_deg": np.round(self.grid.euler_deg, 6).tolist(),
                "p1_deg": _list(self.p1_deg),
                "p2_bad": self.p2_bad.tolist(),
                "p3_deg": _list(self.p3_deg),
                "lipschitz": _list(self.lipschitz),
                "jump": self.jump.tolist(),
                "gimbal": self.gimbal.tolist(),
            }
            if self.mesh_p1_mm is not None:
                d["per_pose"]["mesh_p1_mm"] = _list(self.mesh_p1_mm)
        return d


def _f(x: float) -> float | None:
    x = float(x)
    if math.isnan(x):
        return None
    if math.isinf(x):
        return None
    return round(x, 9)


def _list(a: np.ndarray) -> list:
    return [None if not np.isfinite(v) else round(float(v), 9) for v in a]


def _largest_finite(kappa: Sequence[float]) -> int:
    fin = [int(k) for k in kappa if not math.isinf(k)]
    return max(fin) if fin else 1


# --------------------------------------------------------------------------------------
# Helpers


def _axis_turns(h: float) -> np.ndarray:
    """``(6, 3, 3)``: turns by +h about the object's x, y, z axes, then by -h."""
    return np.stack([axis_rotation(axis, sign * h) for sign in (1.0, -1.0) for axis in range(3)])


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


def _sarr_diff(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Max abs component difference of ``(..., 2, 3)`` SARR arrays."""
    return np.abs(A - B).reshape(*A.shape[:-2], 6).max(axis=-1)


def _gimbal_mask(grid: RotationGrid, R: np.ndarray, gimbal_deg: float) -> np.ndarray:
    """Poses with ``|beta|`` within ``gimbal_deg`` of 90 deg (at least the locked poses and
    their grid neighbours)."""
    cb = np.hypot(R[:, 0, 0], R[:, 0, 1])
    mask = cb < math.sin(math.radians(gimbal_deg)) + 1e-12
    lock = cb < 1e-9
    if lock.any() and len(grid.blocks):
        pairs = grid.neighbours()
        if len(pairs):
            near = lock[pairs[:, 0]] | lock[pairs[:, 1]]
            mask[pairs[near, 0]] = True
            mask[pairs[near, 1]] = True
    return mask


def _visually_identical_pairs(R: np.ndarray, sym: SymmetryClass) -> np.ndarray:
    """``(M, 2)`` pairs ``(rep, i)``: every grid pose ``i`` that looks identical (``d_G = 0``)
    to an earlier one, paired with the first pose ``rep`` of its group of identical poses.

    Found geometrically, not by canonicalizing: for a finite group the poses ``R @ g`` are
    looked up among the grid's matrices (KD-tree); for a continuous axis the axis direction
    in camera coordinates (up to sign where the group flips it) identifies a pose's orbit.
    Star pairs keep the work linear in the grid size (an orbit of 72 poses gives 71 pairs).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    N = len(R)
    G = symmetry_group(sym.kappa)
    if G.is_so3:  # every pose looks the same
        labels = np.zeros(N, dtype=np.int64)
    elif G.is_finite:
        tree = cKDTree(R.reshape(N, 9))
        ii, jj = [], []
        for g in G.elements:  # identity included: the SO(3) grid covers SO(3) twice
            d, j = tree.query((R @ g).reshape(N, 9), k=4, distance_upper_bound=1e-7)
            ok = np.isfinite(d) & (j < N)
            ii.append(np.repeat(np.arange(N)[:, None], j.shape[1], axis=1)[ok])
            jj.append(j[ok])
        a, b = np.concatenate(ii), np.concatenate(jj)
        graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(N, N))
        _, labels = connected_components(graph, directed=False)
    else:
        ax = G.continuous_axis
        key = R[:, :, ax].copy()  # the symmetry axis in camera coordinates
        if len(G.elements) > 1:  # flips: the axis only up to sign
            lead = np.argmax(np.abs(key) > 1e-9, axis=1)
            key *= np.where(key[np.arange(N), lead] < 0, -1.0, 1.0)[:, None]
        _, labels = np.unique(np.round(key, 7) + 0.0, axis=0, return_inverse=True)
        labels = labels.reshape(-1)
    # Representative: the first pose of each group.
    order = np.argsort(labels, kind="stable")
    first = np.ones(N, dtype=bool)
    first[1:] = labels[order][1:] != labels[order][:-1]
    rep_of_label = np.empty(labels.max() + 1 if N else 0, dtype=np.int64)
    rep_of_label[labels[order][first]] = order[first]
    rep = rep_of_label[labels]
    others = np.flatnonzero(rep != np.arange(N))
    return np.stack([rep[others], others], axis=1).astype(np.int64)


def _expected_failures(sym: SymmetryClass, space: str, holds: dict, holds_out: dict, frame_changed: bool = False) -> dict:
    """Why each failing property is expected to fail (SPEC §3, §4, paper §3.7), or None."""
    exp: dict[str, str | None] = {p: None for p in PROPERTIES}
    on_so3 = space.lower().startswith("so") or space.lower().startswith("random")
    why = None if frame_changed else known_failure(sym.kappa)  # the frame change is the fix
    for p in PROPERTIES:
        if holds[p]:
            continue
        if holds_out.get(p, False):
            exp[p] = "only at gimbal lock (beta = +-90 deg), where Euler-based representations are discontinuous (SPEC §4)"
        elif why:
            # The per-axis fold cannot express G(kappa); in T it shows too, since the turns g
            # of P2 take T poses to identical-looking poses elsewhere in SO(3).
            exp[p] = f"SPEC §3 (known failure for this kappa): {why}"
        elif p == "P4" and on_so3 and needs_y_fold(sym.kappa) and holds_out["P1"] and holds_out["P2"]:
            exp[p] = (
                "the class-V fold makes SARR discontinuous at the fold boundary alpha = 0/180 deg on SO(3) "
                "(paper §3.7: SARR is guaranteed inside T only)"
            )
    return exp


# --------------------------------------------------------------------------------------
# The check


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
    """Measure P1-P4 for a class on a rotation space.

    Args:
        sym: class name, kappa (``"1,1,inf"``, ``(1, 1, inf)``) or :class:`SymmetryClass`.
        space: ``"T"``, ``"T1"``, ``"T2"``, ``"so3"`` (Euler grid) or ``"random"``.
        step: grid step in degrees (gamma step for T, default 5; SO(3) default 10).
        n, seed: size and seed of a ``"random"`` grid.
        mesh: a ``trimesh.Trimesh`` (or path): also measure from the geometry itself
            whether ``sym`` fits the mesh (see :func:`sarr_viz.geometry.detect.mesh_fit`),
            stored in ``result.mesh_report``.
        grid: use this grid instead of ``space``/``step``.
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
    from . import sarr

    t0 = time.perf_counter()
    cls = resolve(sym)
    g_ = grid if grid is not None else make_grid(space, step=step, n=n, seed=seed)
    space_name = space if grid is None else g_.name
    R = np.asarray(g_.matrices, dtype=np.float64)
    N = len(R)
    if gimbal_deg is None:
        gimbal_deg = max(1.0, 0.5 * (step or (10.0 if space.lower().startswith("so") else 5.0)))

    import warnings

    fc = sarr.frame_change_for(cls) if frame_change else None
    if fc is not None:
        F_T, sym_f = fc.F.T, fc.after

        def fwd(M: np.ndarray) -> np.ndarray:
            return sarr.forward(M @ F_T, sym_f)
    else:

        def fwd(M: np.ndarray) -> np.ndarray:
            return sarr.forward(M, cls)

    # Gimbal lock of the Euler angles SARR is computed from (in the changed frame, if any).
    gimbal = _gimbal_mask(g_, R if fc is None else R @ fc.F.T, gimbal_deg)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # known failures are measured, not warned
        S = fwd(R)
        C = sarr.canonicalize(R, cls, frame_change=fc is not None)
        CC = sarr.canonicalize(C, cls, frame_change=fc is not None)

        # P1, P3
        p1 = np.degrees(visual_distance(R, C, cls))
        p3 = np.degrees(rotation_angle(np.einsum("nji,njk->nik", C, CC)))

        # P2 (a): SARR(R @ g) vs SARR(R), for the group's elements
        els = _group_samples(cls, n_continuous)
        p2_diff = np.zeros(N)
        worst_i = np.zeros(N, dtype=np.int64) - 1
        violations = 0
        per_g_worst: list[tuple[float, int, int]] = []  # (diff, pose, g index)
        for gi, g in enumerate(els):
            d = _sarr_diff(fwd(R @ g), S)
            bad = d > P2_TOL
            violations += int(bad.sum())
            upd = d > p2_diff
            p2_diff = np.where(upd, d, p2_diff)
            worst_i = np.where(upd, gi, worst_i)
            if bad.any():
                top = np.argsort(-d)[:max_worst]
                per_g_worst.extend((float(d[i]), int(i), gi) for i in top if bad[i])
        checked = N * len(els)

        # P2 (b): pairs of grid poses that are visually identical to each other
        pairs = _visually_identical_pairs(R, cls)
        pair_worst: list[tuple[float, int, int]] = []
        if len(pairs):
            dpair = _sarr_diff(S[pairs[:, 0]], S[pairs[:, 1]])
            bad = dpair > P2_TOL
            violations += int(bad.sum())
            checked += len(pairs)
            p2_diff[pairs[:, 1]] = np.maximum(p2_diff[pairs[:, 1]], dpair)  # each pose once
            np.maximum.at(p2_diff, pairs[bad, 0], dpair[bad])
            if bad.any():
                top = np.argsort(-dpair)[:max_worst]
                pair_worst = [(float(dpair[k]), int(pairs[k, 0]), int(pairs[k, 1])) for k in top if bad[k]]
        p2_bad = p2_diff > P2_TOL

        # P4: Lipschitz over grid neighbours and small turns about each object axis
        lip = np.full(N, np.nan)
        turns = _axis_turns(math.radians(h_deg))
        for dR in turns:
            Rp = R @ dR
            num = np.linalg.norm((fwd(Rp) - S).reshape(N, 6), axis=1)
            den = visual_distance(R, Rp, cls)
            L = _ratio(num, den)
            lip = np.fmax(lip, L)
        nb = g_.neighbours() if g_.blocks else np.zeros((0, 2), np.int64)
        if len(nb):
            num = np.linalg.norm((S[nb[:, 0]] - S[nb[:, 1]]).reshape(len(nb), 6), axis=1)
            den = visual_distance(R[nb[:, 0]], R[nb[:, 1]], cls)
            L = _ratio(num, den)
            np.fmax.at(lip, nb[:, 0], L)
            np.fmax.at(lip, nb[:, 1], L)
        jump = np.zeros(N, dtype=bool)
        for dR in _axis_turns(JUMP_H):
            d = np.abs(fwd(R @ dR) - S).reshape(N, 6).max(axis=1)
            jump |= d > JUMP_TOL

    # Summaries
    out = ~gimbal
    lip_out = lip[out & np.isfinite(lip)]
    lip_max = float(lip_out.max()) if len(lip_out) else float("nan")
    lip_g = lip[gimbal & np.isfinite(lip)]
    lip_gmax = float(lip_g.max()) if len(lip_g) else float("nan")
    q = {f"q{int(p)}": float(np.quantile(lip_out, p / 100)) if len(lip_out) else float("nan") for p in (50, 90, 99)}
    Re = R if fc is None else R @ fc.F.T
    cos_b = np.hypot(Re[:, 0, 0], Re[:, 0, 1])
    cmin = float(cos_b[out].min()) if out.any() else 1.0
    limit = P4_SLACK * _largest_finite(cls.kappa) / max(cmin, 1e-3)

    def holds_on(mask: np.ndarray) -> dict[str, bool]:
        lm = lip[mask & np.isfinite(lip)]
        return {
            "P1": bool(p1[mask].max(initial=0.0) <= P1_TOL_DEG),
            "P2": bool(not p2_bad[mask].any()),
            "P3": bool(p3[mask].max(initial=0.0) <= P3_TOL_DEG),
            "P4": not bool(jump[mask].any()) and not bool(np.isinf(lip[mask]).any()) and (len(lm) == 0 or float(lm.max()) <= limit),
        }

    holds = holds_on(np.ones(N, dtype=bool))
    holds_out = holds_on(out)
    expected = _expected_failures(cls, space_name, holds, holds_out, fc is not None)

    eul = g_.euler_deg

    def pose(i: int) -> list[float]:
        return [round(float(v), 6) for v in eul[i]]

    worst_pairs = []
    for d, i, gi in sorted(per_g_worst, reverse=True)[:max_worst]:
        worst_pairs.append(
            {
                "pose": i,
                "euler_deg": pose(i),
                "partner": "R @ g",
                "partner_euler_deg": [round(float(v), 6) for v in np.degrees(sarr.matrix_to_euler(R[i] @ els[gi]))],
                "g_angle_deg": round(float(np.degrees(rotation_angle(els[gi]))), 6),
                "diff": round(d, 9),
            }
        )
    for d, i, j in pair_worst:
        worst_pairs.append({"pose": i, "euler_deg": pose(i), "partner": "grid pose", "partner_pose": j, "partner_euler_deg": pose(j), "diff": round(d, 9)})
    # Up to max_worst of each kind (R @ g twins, twin grid poses), worst first.
    worst_pairs = sorted(worst_pairs, key=lambda r: -r["diff"])

    order = np.argsort(-np.where(np.isnan(lip), -np.inf, lip) - np.where(gimbal, 0, 1e12))
    p4_worst = [
        {"pose": int(i), "euler_deg": pose(int(i)), "lipschitz": _f(lip[i]) if np.isfinite(lip[i]) else "inf", "gimbal": bool(gimbal[i]), "jump": bool(jump[i])}
        for i in order[:max_worst]
        if not np.isnan(lip[i])
    ]

    mesh_report = None
    mesh_p1_mm = None
    if mesh is not None:
        from .geometry.detect import mesh_fit

        mesh_report = mesh_fit(mesh, cls, R, C, tol_mm=mesh_tol_mm)
        mesh_p1_mm = np.asarray(mesh_report.pop("p1_mm"), dtype=np.float64)
        # Judged by the geometry: the canonic pose must look like R (P1), and the mesh's own
        # symmetries must not change SARR (P2).
        holds["P1_mesh"] = holds_out["P1_mesh"] = mesh_report["p1_bad_poses"] == 0
        holds["P2_mesh"] = holds_out["P2_mesh"] = mesh_report["p2_violations"] == 0
        expected["P1_mesh"] = expected["P2_mesh"] = None

    return CheckResult(
        sym=cls,
        space=space_name,
        grid=g_,
        p1_deg=p1,
        p1_max_deg=float(p1.max(initial=0.0)),
        p2_diff=p2_diff,
        p2_bad=p2_bad,
        p2_violations=violations,
        p2_pairs_checked=checked,
        p2_grid_pairs=int(len(pairs)),
        p2_worst=worst_pairs,
        p3_deg=p3,
        p3_max_deg=float(p3.max(initial=0.0)),
        lipschitz=lip,
        lipschitz_max=lip_max,
        lipschitz_quantiles=q,
        lipschitz_gimbal_max=lip_gmax,
        lipschitz_limit=limit,
        jump=jump,
        gimbal=gimbal,
        holds=holds,
        holds_outside_gimbal=holds_out,
        expected=expected,
        p4_worst=p4_worst,
        mesh_report=mesh_report,
        mesh_p1_mm=mesh_p1_mm,
        frame_change=fc is not None,
        seconds=time.perf_counter() - t0,
    )


def _ratio(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    """``num / den``; nan where both vanish (visually identical, same SARR), inf where only den does."""
    out = np.full(num.shape, np.nan)
    pos = den > 1e-12
    out[pos] = num[pos] / den[pos]
    out[~pos & (num > P2_TOL)] = np.inf
    return out


def check_all(
    classes: Iterable[SymLike] | None = None,
    spaces: Sequence[str] = DEFAULT_SPACES,
    step: float | None = 10,
    progress: bool = False,
    **kwargs: Any,
) -> list[CheckResult]:
    """:func:`check` for every shipped class (or ``classes``) on every space.

    ``step`` applies to the SO(3) grid (T keeps its own 5 deg gamma step).
    """
    items = list(classes) if classes is not None else list(ALL_CLASSES.values())
    jobs = [(c, s) for c in items for s in spaces]
    it: Iterable = jobs
    if progress:
        from tqdm import tqdm

        it = tqdm(jobs, desc="check", unit="class-space")
    out = []
    for c, s in it:
        st = step if s.lower().startswith("so") else None
        out.append(check(c, s, step=st, **kwargs))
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
                by_reason.setdefault(r.expected[p], []).append(f"{r.sym.name} {r.space} {p}")  # type: ignore[index]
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
