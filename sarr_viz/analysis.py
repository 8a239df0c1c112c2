"""Measure where a representation holds: the properties P1-P4 (SPEC §4) and P6 (SPEC §9) on a rotation grid.

``check(sym, space)`` measures SARR, ``check(sym, space, representation="harmonic")`` the
harmonic embedding of SPEC §9 for any rotation group; :func:`measure` does the same for any
representation given as a :class:`Subject` (an encoder, a decoder to rotations and ``d_G``).
At every grid pose ``R``:

* **P1** equivalence: ``d_G(R, canonicalize(R))`` (degrees).
* **P2** uniqueness: ``|encode(R @ g) - encode(R)|`` for the elements ``g`` of ``G`` (sampled for
  a continuous group), and for every pair of grid poses that are visually identical to each
  other (``d_G = 0``: found with a KD-tree, not by canonicalizing).
* **P3** idempotence: ``angle(canonicalize(canonicalize(R)), canonicalize(R))`` (degrees).
* **P4** continuity: a local Lipschitz estimate ``|encode(R) - encode(R')| / d_G(R, R')`` over
  the grid's neighbours (found by rotation distance on the whole grid, so pairs straddle
  every seam: alpha and gamma at 0/360 deg, T's T1/T2 seam, beta across +-90 deg) and over
  small turns ``R' = R @ exp(+-h e_k)`` about each object axis, which cross the symmetry
  boundary wherever a pose lies on it; a jump test at ``h = 1e-6`` rad finds
  discontinuities.
* **P6** injectivity margin: the smallest ``|encode(R1) - encode(R2)| / d_G(R1, R2)`` over the
  grid's neighbour pairs, random pairs of grid poses, grid poses whose values coincide (found
  by hashing the values) and random SO(3) pairs; it must be positive (a representation that is
  unique but not injective cannot be decoded).

Poses at or next to gimbal lock (``beta = +-90 deg``, where any Euler-based representation is
discontinuous) are masked in ``gimbal`` and reported separately.  Per-pose arrays are
aligned with ``result.grid.euler`` so plots and the web app can colour violations.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import time
import warnings
from dataclasses import dataclass, field
from functools import cache
from typing import Any, Callable, Iterable, Sequence

import numpy as np
from scipy.spatial.transform import Rotation

try:  # optional: BLAS on one thread while measuring (see _one_blas_thread)
    from threadpoolctl import threadpool_limits
except ImportError:  # pragma: no cover - then BLAS keeps its own thread count
    threadpool_limits = None

from . import harmonic, sarr
from .errors import InputError
from .geometry.detect import mesh_fit
from .grids import RotationGrid, make_grid
from .groups import RotationGroup, axis_angle_rotation, group_distance, parse_group
from .io.jsonfile import to_jsonable
from .symmetry import (
    ALL_CLASSES,
    Kappa,
    SymLike,
    SymmetryClass,
    SymmetryError,
    format_kappa,
    kappa_to_json,
    known_failure,
    needs_y_fold,
    resolve,
    resolve_group,
    rotation_angle,
    visual_distance,
)

__all__ = [
    "CheckResult",
    "Findings",
    "Subject",
    "sarr_subject",
    "harmonic_subject",
    "measure",
    "check",
    "check_all",
    "named_groups",
    "random_frames",
    "format_table",
    "PROPERTIES",
    "REPRESENTATIONS",
    "DEFAULT_SPACES",
    "NAMED_GROUPS",
]

PROPERTIES = ("P1", "P2", "P3", "P4", "P6")
REPRESENTATIONS = ("sarr", "harmonic")
DEFAULT_SPACES = ("T", "so3")
# The groups `check --all` measures the harmonic embedding for (on the SO(3) grid), each
# aligned and in the frames of random_frames().
NAMED_GROUPS = (*(f"C{n}" for n in range(2, 13)), *(f"D{n}" for n in range(2, 13)), "T", "O", "I", "Cinf", "Dinf", "SO3")
FRAME_SEED = 2026  # the seed of random_frames()

# Tolerances: poses closer than these count as equal.
P1_TOL_DEG = 1e-3
P3_TOL_DEG = 1e-3
P2_TOL = 1e-6  # max abs difference of representation components
JUMP_H = 1e-6  # rad, the step of the jump test
JUMP_TOL = 1e-3  # |d encode| above this over JUMP_H (an effective L of 1000) is a jump
P4_SLACK = 1.5  # SARR's L may exceed the largest finite kappa by this factor (nu terms)
P6_TOL = 1e-6  # a ratio |d encode| / d_G at or below this counts as "not injective"
P6_MIN_DG = 1e-9  # rad: pairs closer than this (equivalent poses) have no ratio
P6_GRID_PAIRS = 10_000  # random pairs of grid poses per check
P6_RANDOM_PAIRS = 10_000  # random SO(3) pairs per check (docs/harmonic.md has 100k per group)

GIMBAL_REASON = "only at gimbal lock (beta = +-90 deg), where Euler-based representations are discontinuous (SPEC §4)"
FOLD_REASON = (
    "the class-V fold makes SARR discontinuous where alpha crosses 0/180 deg: T crosses it at the T1/T2 seam "
    "(alpha 355 -> 5 deg; the paper takes T = T1 for class V, SPEC §2), SO(3) all along it (paper §3.7)"
)
NU_REASON = (
    "only on the nu = 0 set (an Euler angle of exactly 90 deg about an axis with 1 < kappa < inf, SPEC §4 P5): "
    "there two poses that look different share one SARR vector"
)


@dataclass
class CheckResult:
    """P1-P4 and P6 measured on one grid for one representation of one class or group.

    Per-pose arrays have shape ``(N,)`` and follow ``grid.euler`` row order.

    Attributes:
        sym: the class (:class:`SymmetryClass`) or group (:class:`~sarr_viz.groups.RotationGroup`) checked.
        space: the space's name as asked (``"T"``, ``"so3"``, ...).
        grid: the rotation grid.
        p1_deg: ``d_G(R, canonicalize(R))`` per pose, degrees.
        p1_max_deg: its maximum.
        p2_diff: per pose, the largest difference of the values to any visually identical pose.
        p2_bad: per pose, ``p2_diff > P2_TOL``.
        p2_violations: number of (pose, g) and (pose, pose) pairs with differing values.
        p2_pairs_checked: how many such pairs were compared.
        p2_grid_pairs: how many of them pair a grid pose with the first grid pose that looks
            identical to it (found geometrically; one pair per pose that has a twin).
        p2_worst: the worst pairs, up to ``max_worst`` of each kind (``partner`` is ``"R @ g"``
            or ``"grid pose"``), as dicts with poses in degrees and the difference.
        p3_deg: per pose, ``angle(C(C(R)), C(R))`` degrees; ``p3_max_deg`` its maximum.
        p3_same_class: how many poses failing P3 have ``C(C(R))`` looking identical to ``C(R)``
            (``d_G = 0``): another member of the same class, i.e. the representative is not unique
            there (a tie), not a wrong decoding.
        lipschitz: per pose local Lipschitz estimate w.r.t. ``d_G`` (nan where undefined).
        lipschitz_max: max over non-gimbal poses; ``lipschitz_quantiles`` 50/90/99 %.
        lipschitz_gimbal_max: max over gimbal poses (nan if none).
        lipschitz_limit: the bound P4 is held to (SARR: largest finite kappa x slack / cos beta;
            harmonic: the largest band, the embedding's Lipschitz bound).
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
        representation: ``"sarr"`` or ``"harmonic"`` (the :class:`Subject`'s name).
        p4_partner: per pose, the grid pose of the pair that gives its Lipschitz estimate
            (-1 where a small turn gives it); None for a result built without it.
        p6_margin: the injectivity margin (``d_G`` in radians; nan where no pair of poses looks
            different, e.g. ``SO3``); ``p6_margin_outside_gimbal`` without gimbal poses.
        p6_sources: the margin per source (``neighbours``, ``grid_pairs``, ``collisions``, ``random``).
        p6_pairs: how many pairs each source compared.
        p6_bad: per pose, in a grid pair whose ratio is at most ``P6_TOL``.
        p6_worst: the pairs with the smallest ratios.
        shared_with: in :func:`check_all`, the row whose measurement this one repeats (the same
            group and embedding on the same grid), else None.
        seconds: wall time of the check.
    """

    sym: SymmetryClass | RotationGroup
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
    p3_same_class: int = 0
    mesh_report: dict | None = None
    mesh_p1_mm: np.ndarray | None = None
    frame_change: bool = False
    representation: str = "sarr"
    p4_partner: np.ndarray | None = None
    p6_margin: float = math.nan
    p6_margin_outside_gimbal: float = math.nan
    p6_sources: dict[str, float] = field(default_factory=dict)
    p6_pairs: dict[str, int] = field(default_factory=dict)
    p6_bad: np.ndarray | None = None
    p6_worst: list[dict] = field(default_factory=list)
    shared_with: str | None = None
    seconds: float = 0.0

    @property
    def group(self) -> RotationGroup:
        """The symmetry group checked (``G(kappa)`` for a class)."""
        return self.sym.group() if isinstance(self.sym, SymmetryClass) else self.sym

    @property
    def label(self) -> str:
        """The row's name: the class name, or the group's spec (``"T@0.31,-1.2,0.5"``)."""
        return self.sym.name if isinstance(self.sym, SymmetryClass) else self.sym.spec()

    @property
    def kappa(self) -> Kappa | None:
        """The class's kappa, or the kappa whose group is exactly the group checked (None: none)."""
        return self.sym.kappa if isinstance(self.sym, SymmetryClass) else self.sym.exact_kappa()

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
        """A JSON-ready record (``class``, ``kappa``, ``group``, ``repr``, ``space`` and the figures).

        ``class`` is :attr:`label`; ``kappa`` is null for a group no kappa expresses.

        Args:
            per_pose: also include the per-pose arrays (lists, ``null`` for nan).
        """
        kappa = self.kappa
        d: dict[str, Any] = {
            "class": self.label,
            "kappa": kappa_to_json(kappa) if kappa is not None else None,
            "group": self.group.to_json(),
            "repr": self.representation,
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
            "P3": {
                "max_deg": self.p3_max_deg,
                "bad_poses": int((self.p3_deg > P3_TOL_DEG).sum()),
                "same_class_poses": int(self.p3_same_class),
                "holds": self.holds["P3"],
            },
            "P4": {
                "lipschitz_max": self.lipschitz_max,
                "lipschitz_quantiles": self.lipschitz_quantiles,
                "lipschitz_limit": self.lipschitz_limit,
                "largest_finite_kappa": _largest_finite(kappa) if kappa is not None else None,
                "neighbour_pairs": int(self.p4_pairs),
                "jumps": int((self.jump & ~self.gimbal).sum()),
                "jumps_gimbal": int((self.jump & self.gimbal).sum()),
                "lipschitz_gimbal_max": self.lipschitz_gimbal_max,
                "worst": self.p4_worst,
                "holds": self.holds["P4"],
            },
            "P6": {
                "margin": self.p6_margin,
                "margin_outside_gimbal": self.p6_margin_outside_gimbal,
                "by_source": self.p6_sources,
                "pairs": self.p6_pairs,
                "bad_poses": int(self.p6_bad.sum()) if self.p6_bad is not None else 0,
                "worst": self.p6_worst,
                "holds": self.holds["P6"],
            },
            "gimbal_poses": int(self.gimbal.sum()),
            "holds": dict(self.holds),
            "holds_outside_gimbal": dict(self.holds_outside_gimbal),
            "expected": dict(self.expected),
            "ok": self.ok,
            "shared_with": self.shared_with,
            "seconds": round(self.seconds, 3),
        }
        if self.mesh_report is not None:
            d["mesh"] = self.mesh_report
        if per_pose:
            d["per_pose"] = self._per_pose()
        return to_jsonable(d, digits=9)

    def _per_pose(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "euler_deg": np.round(self.grid.euler_deg, 6),
            "p1_deg": self.p1_deg,
            "p2_bad": self.p2_bad,
            "p3_deg": self.p3_deg,
            "lipschitz": self.lipschitz,
            "jump": self.jump,
            "gimbal": self.gimbal,
        }
        if self.p6_bad is not None:
            out["p6_bad"] = self.p6_bad
        if self.mesh_p1_mm is not None:
            out["mesh_p1_mm"] = self.mesh_p1_mm
        return out


def _largest_finite(kappa: Sequence[float]) -> int:
    fin = [int(k) for k in kappa if not math.isinf(k)]
    return max(fin) if fin else 1


# --------------------------------------------------------------------------------------
# What is measured: a representation of rotations under a symmetry group


Rotations = np.ndarray  # (N, 3, 3)


@dataclass(frozen=True)
class Findings:
    """What a :class:`Subject`'s ``explain`` judges a check's failures by.

    Attributes:
        space: the space's name.
        holds, holds_outside_gimbal: property -> whether it holds (on all poses / off gimbal lock).
        p4_bad: ``(N,)`` poses off gimbal lock whose P4 estimate jumps or exceeds the bound.
        p6_pairs: ``(M, 2)`` grid pose pairs whose P6 ratio is at most ``P6_TOL``.
        p6_random_bad: how many random SO(3) pairs had such a ratio.
        R: ``(N, 3, 3)`` the grid's rotations.
        width_deg: the largest angle between poses P4 compared (degrees).
    """

    space: str
    holds: dict[str, bool]
    holds_outside_gimbal: dict[str, bool]
    p4_bad: np.ndarray
    p6_pairs: np.ndarray
    p6_random_bad: int
    R: Rotations
    width_deg: float


@dataclass(frozen=True)
class Subject:
    """A representation P1-P4 and P6 are measured for (SARR, the harmonic embedding, or any other).

    Attributes:
        name: a label, e.g. ``"sarr"``.
        encode: ``(N, 3, 3) -> (N, d)``: the representation's values, flattened.
        canonicalize: ``(N, 3, 3) -> (N, 3, 3)``: the rotation ``decode(encode(R))``.
        decode: optional ``(N, d) -> (N, 3, 3)`` with ``canonicalize(R) = decode(encode(R))``; given,
            P1 decodes the values already computed instead of encoding again.
        distance: ``d_G(R1, R2)`` in radians, ``(N, 3, 3), (N, 3, 3) -> (N,)``.
        group_elements: ``(n, 3, 3)`` turns ``g`` (identity excluded) for P2's
            ``encode(R @ g) == encode(R)``; a sample where the group is continuous.
        identical_pairs: ``grid -> (M, 2)`` pairs ``(rep, i)`` of grid poses that look identical.
        lipschitz_scale: the P4 bound before ``lipschitz_slack`` and the ``1 / cos(beta)`` factor.
        lipschitz_slack: the factor P4's bound allows over ``lipschitz_scale``.
        identity_radius: rad; grid pose pairs closer than this by plain angle have ``d_G`` equal to
            that angle (half the smallest turn of a finite group: ``angle(R1, R2 g) >= angle(g) -
            angle(R1, R2)`` exceeds ``angle(R1, R2)`` for every other ``g``), so ``distance`` is not
            called for them.  0: always call it.
        euler_frame: ``F`` such that the representation's Euler angles are those of
            ``R @ F.T`` (gimbal lock is there); None for a representation without gimbal lock.
        explain: ``Findings -> {prop: reason}``: why each failing property is expected to fail,
            or None (a failure then shows NO!).
        per_rotation: the values depend on the rotation matrix alone, so each distinct rotation
            of the grid is evaluated once (the SO(3) Euler grid lists every rotation twice).
            False for SARR, whose values are measured at every Euler triple.
        p2_per_pose: None: every element of ``group_elements`` at every pose; ``k``: ``k`` of
            them per pose, assigned round-robin (every element at about ``N k / n`` poses).
        turn_signs: the directions of P4's small turns (``(1, -1)``: both, to cross a boundary
            a pose lies on from either side).
    """

    name: str
    encode: Callable[[Rotations], np.ndarray]
    canonicalize: Callable[[Rotations], Rotations]
    distance: Callable[[Rotations, Rotations], np.ndarray]
    group_elements: np.ndarray
    identical_pairs: Callable[[RotationGrid], np.ndarray]
    lipschitz_scale: float = 1.0
    lipschitz_slack: float = P4_SLACK
    identity_radius: float = 0.0
    euler_frame: np.ndarray | None = None
    explain: Callable[[Findings], dict[str, str | None]] | None = None
    per_rotation: bool = False
    p2_per_pose: int | None = None
    turn_signs: tuple[float, ...] = (1.0, -1.0)
    decode: Callable[[np.ndarray], Rotations] | None = None


def _group_samples(G: RotationGroup, n_continuous: int) -> np.ndarray:
    """Explicit group elements to test P2 with (identity excluded)."""
    if G.is_so3:
        els = Rotation.random(2 * n_continuous, random_state=12345).as_matrix()
    elif G.is_finite:
        els = G.elements
    else:
        # Turns at irregular angles (not multiples of the grid step) about the axis, per coset.
        assert G.axis is not None
        phis = (np.arange(1, n_continuous + 1) * (2 * math.pi * 0.6180339887498949)) % (2 * math.pi)
        turns = axis_angle_rotation(np.broadcast_to(G.axis, (n_continuous, 3)), phis)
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

    G = cls.group()
    return Subject(
        name="sarr",
        encode=encode,
        canonicalize=lambda R: sarr.canonicalize(R, cls, frame_change=fc is not None),
        distance=lambda R1, R2: visual_distance(R1, R2, cls),
        group_elements=_group_samples(G, n_continuous),
        identical_pairs=lambda grid: _visually_identical_pairs(grid, G),
        lipschitz_scale=float(_largest_finite(cls.kappa)),
        euler_frame=F,
        explain=_sarr_explain(cls, F, fc.after if fc is not None else cls.kappa, fc is not None),
    )


def harmonic_subject(group: SymLike, n_continuous: int = 12, p2_per_pose: int = 3) -> Subject:
    """The harmonic embedding of a group (SPEC §9, :mod:`sarr_viz.harmonic`) as a :class:`Subject`.

    ``encode`` is ``harmonic.encode(R, G)``, ``canonicalize`` is ``decode(encode(R))`` (the class
    member nearest the identity), ``d_G`` is the group's.  The embedding is a polynomial in
    ``R``, continuous everywhere, with no gimbal lock and no symmetry boundary: no failure is
    expected, and P4's bound is its largest band (the Lipschitz bound of ``|h| = 1`` orbit
    maps with ``d_G`` in radians).  Its values depend on the rotation alone, so each distinct
    rotation of a grid is evaluated once; P2 turns each by ``p2_per_pose`` of the group's
    elements (round-robin), and looks for visually identical grid poses only for a continuous
    group (for a finite one a grid twin ``R' = R @ g`` is exactly what the turns test).

    Args:
        group: anything :func:`sarr_viz.symmetry.resolve_group` accepts (``prefer="group"``:
            a bare ``"I"`` is the icosahedral group here), or a :class:`SymmetryClass`.
        n_continuous: group elements sampled per coset of a continuous group for P2.
        p2_per_pose: P2 turns each pose by this many of the group's elements (round-robin).
    """
    G = resolve_group(group, prefer="group")
    bands = harmonic.embedding_info(G).bands

    def encode(R: Rotations) -> np.ndarray:
        return np.asarray(harmonic.encode(R, G))  # looked up at call time (tests swap it)

    def decode(y: np.ndarray) -> Rotations:
        return np.asarray(harmonic.decode(y, G))

    def twins(grid: RotationGrid) -> np.ndarray:
        return np.zeros((0, 2), dtype=np.int64) if G.is_finite else _visually_identical_pairs(grid, G)

    return Subject(
        name="harmonic",
        encode=encode,
        canonicalize=lambda R: decode(encode(R)),
        distance=lambda R1, R2: group_distance(R1, R2, G),
        group_elements=_group_samples(G, n_continuous),
        identical_pairs=twins,
        lipschitz_scale=float(max(bands, default=0)),
        lipschitz_slack=1.0 + 1e-6,
        identity_radius=0.5 * float(rotation_angle(G.elements[1:]).min()) if G.is_finite and len(G.elements) > 1 else 0.0,
        euler_frame=None,
        explain=None,
        per_rotation=True,
        p2_per_pose=p2_per_pose,
        turn_signs=(1.0,),
        decode=decode,
    )


def _sarr_explain(cls: SymmetryClass, F: np.ndarray, kappa_f: Kappa, frame_changed: bool) -> Callable[[Findings], dict[str, str | None]]:
    """Why each failing property of SARR is expected to fail (SPEC §3, §4, paper §3.7), or None."""
    why = None if frame_changed else known_failure(cls.kappa)  # the frame change is the fix

    def explain(f: Findings) -> dict[str, str | None]:
        exp: dict[str, str | None] = {p: None for p in PROPERTIES}
        for p in PROPERTIES:
            if f.holds[p]:
                continue
            if p == "P6" and f.p6_random_bad == 0 and _on_nu_zero(f.R @ F.T, kappa_f)[f.p6_pairs].any(axis=1).all():
                exp[p] = NU_REASON  # measured: every non-injective pair has a pose where nu = 0
            elif f.holds_outside_gimbal.get(p, False):
                exp[p] = GIMBAL_REASON
            elif why:
                # The per-axis fold cannot express G(kappa); in T it shows too, since the turns g
                # of P2 take T poses to identical-looking poses elsewhere in SO(3).
                exp[p] = f"SPEC §3 (known failure for this kappa): {why}"
            elif p == "P4" and needs_y_fold(cls.kappa) and f.holds_outside_gimbal["P1"] and f.holds_outside_gimbal["P2"]:
                # Expected only where every violation lies next to the fold boundary (measured).
                if _next_to_fold_boundary(f.R[f.p4_bad], f.width_deg).all():
                    exp[p] = FOLD_REASON
        return exp

    return explain


def _on_nu_zero(Re: Rotations, kappa: Sequence[float]) -> np.ndarray:
    """``(N,)``: whether SARR's ``nu_x = cos(alpha)`` or ``nu_y = cos(beta)`` vanishes (where active)."""
    eul = sarr.matrix_to_euler(Re)
    out = np.zeros(len(Re), dtype=bool)
    for axis in (0, 1):
        if 1 < kappa[axis] < math.inf:
            out |= np.abs(np.cos(eul[:, axis])) < 1e-6
    return out


def _next_to_fold_boundary(R: Rotations, width_deg: float) -> np.ndarray:
    """Whether each rotation is within ``width_deg`` of the class-V fold boundary alpha = 0/180 deg.

    The boundary is where ``R e_z`` lies in the x-z plane (``R[1, 2] = 0``); the rotation
    angle to it is ``asin(|R[1, 2]|)``.
    """
    return np.degrees(np.arcsin(np.clip(np.abs(R[:, 1, 2]), 0.0, 1.0))) <= width_deg + 1e-6


def _visually_identical_pairs(grid: RotationGrid, G: RotationGroup) -> np.ndarray:
    """``(M, 2)`` pairs ``(rep, i)``: every grid pose ``i`` that looks identical (``d_G = 0``)
    to an earlier one, paired with the first pose ``rep`` of its group of identical poses.

    Found geometrically, not by canonicalizing: for a finite group the poses ``R @ g`` are
    looked up among the grid's matrices (KD-tree); for a continuous axis the axis direction
    in camera coordinates (up to sign where the group flips it) identifies a pose's orbit.
    Star pairs keep the work linear in the grid size (an orbit of 72 poses gives 71 pairs).
    """
    R = grid.matrices
    N = len(R)
    if G.is_so3:  # every pose looks the same
        labels = np.zeros(N, dtype=np.int64)
    elif G.is_finite:
        labels = _finite_orbit_labels(grid, G.elements)
    else:
        assert G.axis is not None
        key = R @ G.axis  # the symmetry axis in camera coordinates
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


@dataclass
class _P2:
    diff: np.ndarray
    violations: int
    checked: int
    grid_pairs: int
    worst: list[dict]


def _measure_p2(subject: Subject, grid: RotationGrid, rows: _Rows, S: np.ndarray, max_worst: int) -> _P2:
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
    return _P2(diff, violations + v_grid, checked + len(pairs), len(pairs), worst)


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


_ANGLES: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _angles(R1: Rotations, R2: Rotations) -> np.ndarray:
    """``angle(R1, R2)`` per pair of ``(N, 3, 3)`` rotations (radians)."""
    return rotation_angle(np.einsum("nji,njk->nik", R1, R2))


def _pair_angles(grid: RotationGrid, pairs: np.ndarray) -> np.ndarray:
    """The rotation angle between the poses of each pair (cached per pairs array: the grid's neighbours repeat)."""
    hit = _ANGLES.get(id(pairs))
    if hit is not None and hit[0] is pairs:
        return hit[1]
    R = grid.matrices
    ang = _angles(R[pairs[:, 0]], R[pairs[:, 1]])
    if len(_ANGLES) > 8:
        _ANGLES.clear()
    _ANGLES[id(pairs)] = (pairs, ang)
    return ang


_SEGMENTS: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}


def _pair_segments(nb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Both directions of the pairs ``nb`` grouped by pose: ``(nb, order, starts, poses, others)`` (cached per array)."""
    hit = _SEGMENTS.get(id(nb))
    if hit is not None and hit[0] is nb:
        return hit
    pose, other = np.concatenate([nb[:, 0], nb[:, 1]]), np.concatenate([nb[:, 1], nb[:, 0]])
    order = np.argsort(pose, kind="stable")
    starts = np.flatnonzero(np.r_[True, np.diff(pose[order]) != 0])
    out = (nb, order, starts, pose[order][starts], other[order])
    if len(_SEGMENTS) > 8:
        _SEGMENTS.clear()
    _SEGMENTS[id(nb)] = out  # the grid caches nb, so the same array comes back for every row
    return out


def _pair_lipschitz(grid: RotationGrid, nb: np.ndarray, L: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per pose, the largest ratio ``L`` over its neighbour pairs ``nb`` (nan: none) and that neighbour (-1: none).

    ``nb`` pairs distinct rotations; a pose that repeats another rotation gets its values.
    """
    _, order, starts, poses, others = _pair_segments(nb)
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


def _holds_on(mask: np.ndarray, p1: np.ndarray, p2_bad: np.ndarray, p3: np.ndarray, p4: _P4, limit: float, p6_margin: float) -> dict[str, bool]:
    return {
        "P1": bool(p1[mask].max(initial=0.0) <= P1_TOL_DEG),
        "P2": bool(not p2_bad[mask].any()),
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
    N = len(R)
    rows = _Rows.of(subject, grid)
    Re = None if subject.euler_frame is None else R @ subject.euler_frame.T
    gimbal = _gimbal_mask(grid, Re, gimbal_deg)
    with warnings.catch_warnings(), _one_blas_thread():
        warnings.simplefilter("ignore", RuntimeWarning)  # known failures are measured, not warned
        core = _measure_core(subject, R, rows)
        p2 = _measure_p2(subject, grid, rows, core.S, max_worst)
        p4 = _measure_p4(subject, grid, rows, core.S, h_deg)
        p6 = _measure_p6(subject, grid, rows, core.S, p4, gimbal, p6_grid_pairs, p6_random_pairs, max_worst)
    p2_bad = p2.diff > P2_TOL
    out = ~gimbal
    limit = _p4_limit(subject, Re, out)
    holds = _holds_on(np.ones(N, dtype=bool), core.p1, p2_bad, core.p3, p4, limit, p6.margin)
    holds_out = _holds_on(out, core.p1, p2_bad, core.p3, p4, limit, p6.margin_out)
    findings = Findings(space, holds, holds_out, _p4_bad(p4.jump, p4.lipschitz, limit) & out, p6.bad_pairs, p6.random_bad, R, p4.width_deg)
    expected = subject.explain(findings) if subject.explain else dict.fromkeys(PROPERTIES)
    lip_max, quantiles, lip_gmax = _lipschitz_summary(p4.lipschitz, gimbal)
    return CheckResult(
        sym=sym,
        space=space,
        grid=grid,
        p1_deg=core.p1,
        p1_max_deg=float(core.p1.max(initial=0.0)),
        p2_diff=p2.diff,
        p2_bad=p2_bad,
        p2_violations=p2.violations,
        p2_pairs_checked=p2.checked,
        p2_grid_pairs=p2.grid_pairs,
        p2_worst=p2.worst,
        p3_deg=core.p3,
        p3_max_deg=float(core.p3.max(initial=0.0)),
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
        p4_partner=p4.partner,
        p3_same_class=core.p3_same_class,
        representation=subject.name,
        p6_margin=p6.margin,
        p6_margin_outside_gimbal=p6.margin_out,
        p6_sources=p6.by_source,
        p6_pairs=p6.pairs,
        p6_bad=p6.bad,
        p6_worst=p6.worst,
        seconds=time.perf_counter() - t0,
    )


# --------------------------------------------------------------------------------------
# The check


def _add_mesh_report(res: CheckResult, mesh: Any, mesh_tol_mm: float | None, frame_change: bool) -> None:
    """Judge P1/P2 from the geometry too (``P1_mesh``, ``P2_mesh``; SPEC §6's distance rule)."""
    assert isinstance(res.sym, SymmetryClass)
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


def _harmonic_target(sym: SymLike) -> SymmetryClass | RotationGroup:
    """A class where ``sym`` names one (``"II"``, a kappa, ``"CUBE"``), else its group (``"T"``, ``"D6@..."``)."""
    if isinstance(sym, (SymmetryClass, RotationGroup)):
        return sym
    try:
        return resolve(sym)
    except SymmetryError:
        return resolve_group(sym)


def _subject_for(sym: SymLike, representation: str, frame_change: bool, n_continuous: int) -> tuple[SymmetryClass | RotationGroup, Subject, bool]:
    """The row's class or group, the :class:`Subject` measured and whether SARR's frame change applies."""
    if representation == "harmonic":
        if frame_change:
            raise InputError("frame_change applies to SARR only (the harmonic embedding needs no frame change)")
        target = _harmonic_target(sym)
        return target, harmonic_subject(target, n_continuous=n_continuous), False
    if representation != "sarr":
        raise InputError(f"unknown representation {representation!r}; expected one of {', '.join(REPRESENTATIONS)}")
    cls = resolve(sym)
    changed = frame_change and sarr.frame_change_for(cls) is not None
    return cls, sarr_subject(cls, frame_change=changed, n_continuous=n_continuous), changed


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
    representation: str = "sarr",
) -> CheckResult:
    """Measure P1-P4 and P6 of SARR (or the harmonic embedding) for a class or group on a rotation space.

    Args:
        sym: class name, kappa (``"1,1,inf"``, ``(1, 1, inf)``), :class:`SymmetryClass`, group
            spec (``"O"``, ``"D6@0.1,0.2,0.3"``; a bare ``"I"`` is T-LESS class I here) or
            :class:`~sarr_viz.groups.RotationGroup`.  SARR needs a kappa (SPEC §9).
        space: ``"T"``, ``"T1"``, ``"T2"``, ``"so3"`` (Euler grid) or ``"random"``.
        step: grid step in degrees (gamma step for T, default 5; SO(3) default 10).
        n, seed: size and seed of a ``"random"`` grid.
        mesh: a ``trimesh.Trimesh`` (or path): also measure from the geometry itself
            whether ``sym`` fits the mesh (see :func:`sarr_viz.geometry.detect.mesh_fit`),
            stored in ``result.mesh_report`` (SARR only).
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
        representation: ``"sarr"`` or ``"harmonic"`` (:func:`harmonic_subject`).

    Returns:
        :class:`CheckResult`.

    Raises:
        SymmetryError: for SARR and a group no kappa expresses (use ``representation="harmonic"``).
        InputError: ``mesh`` or ``frame_change`` with the harmonic embedding.
    """
    t0 = time.perf_counter()
    if mesh is not None and representation != "sarr":
        raise InputError("mesh mode judges SARR's canonic poses; use representation 'sarr' with a mesh")
    target, subject, changed = _subject_for(sym, representation, frame_change, n_continuous)
    g_ = grid if grid is not None else make_grid(space, step=step, n=n, seed=seed)
    space_name = space if grid is None else g_.name
    res = measure(
        subject, g_, target, space_name, h_deg=h_deg,
        gimbal_deg=gimbal_deg if gimbal_deg is not None else _default_gimbal_deg(space, step), max_worst=max_worst,
    )
    res.frame_change = changed
    if mesh is not None:
        _add_mesh_report(res, mesh, mesh_tol_mm, changed)
    res.seconds = time.perf_counter() - t0
    return res


def random_frames(k: int = 3, seed: int = FRAME_SEED) -> list[str]:
    """``k`` fixed random frames as rotation vectors (radians, 2 decimals): ``["0.31,-1.2,0.5", ...]``."""
    rv = np.round(Rotation.random(k, random_state=seed).as_rotvec(), 2) + 0.0
    return [",".join(f"{v:g}" for v in r) for r in rv]


def named_groups(names: Sequence[str] = NAMED_GROUPS, frames: Sequence[str] | None = None) -> list[RotationGroup]:
    """Every group of ``names`` aligned and in each frame (default :func:`random_frames`): ``T``, ``T@0.31,-1.2,0.5``, ..."""
    fr = random_frames() if frames is None else list(frames)
    return [parse_group(name if f is None else f"{name}@{f}") for name in names for f in (None, *fr)]


def _shared(res: CheckResult, target: SymmetryClass | RotationGroup) -> CheckResult:
    """``res`` for another row with the same group and embedding on the same grid (measured once)."""
    return dataclasses.replace(
        res, sym=target, holds=dict(res.holds), holds_outside_gimbal=dict(res.holds_outside_gimbal),
        expected=dict(res.expected), shared_with=res.label, seconds=0.0,
    )


def _check_all_jobs(
    classes: Iterable[SymLike] | None, spaces: Sequence[str], representations: Sequence[str], groups: Iterable[SymLike] | None
) -> list[tuple[str, Any, str]]:
    """``(representation, class or group, space)``: every class on every space per representation, then the groups on SO(3)."""
    for rep in representations:
        if rep not in REPRESENTATIONS:
            raise InputError(f"unknown representation {rep!r}; expected one of {', '.join(REPRESENTATIONS)}")
    items = list(classes) if classes is not None else list(ALL_CLASSES.values())
    jobs = [(rep, c, s) for rep in representations for c in items for s in spaces]
    if "harmonic" in representations:
        so3 = [s for s in spaces if s.lower().startswith("so")]
        gs = named_groups() if groups is None else [resolve_group(g, prefer="group") for g in groups]
        jobs += [("harmonic", g, s) for g in gs for s in so3]
    return jobs


def check_all(
    classes: Iterable[SymLike] | None = None,
    spaces: Sequence[str] = DEFAULT_SPACES,
    step: float | None = 10,
    progress: bool = False,
    representations: Sequence[str] = REPRESENTATIONS,
    groups: Iterable[SymLike] | None = None,
    **kwargs: Any,
) -> list[CheckResult]:
    """:func:`check` for every shipped class (or ``classes``) on every space, per representation,
    and the harmonic embedding of the named groups on the SO(3) grid.

    Rows: SARR for every class and space; the harmonic embedding for every class and space;
    then the harmonic embedding for each of ``groups`` (default :func:`named_groups`: C2-C12,
    D2-D12, T, O, I, Cinf, Dinf, SO3, each aligned and in three fixed random frames) on each
    SO(3) space among ``spaces``.  ``step`` applies to the SO(3) grid (T keeps its own 5 deg
    gamma step).  Each space's grid (and its neighbour graph) is built once and shared; a
    harmonic row whose group and frame another row already measured on the same grid repeats
    that measurement (``shared_with``).  ``frame_change`` applies to the SARR rows.
    """
    jobs = _check_all_jobs(classes, spaces, representations, groups)
    it: Iterable = jobs
    if progress:
        from tqdm import tqdm

        it = tqdm(jobs, desc="check", unit="row")
    grids: dict[str, RotationGrid] = {}
    done: dict[tuple[str, str], CheckResult] = {}
    opts = {k: v for k, v in kwargs.items() if k not in ("n", "seed", "frame_change")}
    out = []
    for rep, target, s in it:
        st = step if s.lower().startswith("so") else None
        if s not in grids:
            grids[s] = make_grid(s, step=st, n=kwargs.get("n", 5000), seed=kwargs.get("seed", 0))
        if rep == "harmonic":
            target = _harmonic_target(target)
            key = ((target.group() if isinstance(target, SymmetryClass) else target).spec(), s)
            if key in done:
                out.append(_shared(done[key], target))
                continue
        fc = kwargs.get("frame_change", False) if rep == "sarr" else False
        res = check(target, s, step=st, grid=grids[s], representation=rep, frame_change=fc, **opts)
        res.space = s
        if rep == "harmonic":
            done[key] = res
        out.append(res)
    return out


_MARK = {"holds": "yes", "fails (expected)": "no*", "FAILS": "NO!"}


def _fmt(v: float, nan: str = "-") -> str:
    return nan if math.isnan(v) else f"{v:.3g}"


def _table_row(r: CheckResult, with_mesh: bool) -> list[str]:
    kappa = r.kappa
    row = [
        r.representation,
        r.label + (" (frame change)" if r.frame_change else ""),
        format_kappa(kappa) if kappa is not None else "-",
        r.group.type_name,
        r.space,
        str(len(r.grid)),
        f"{r.p1_max_deg:.3g}",
        str(r.p2_violations),
        f"{r.p3_max_deg:.3g}",
        _fmt(r.lipschitz_max, "const"),
        f"{r.lipschitz_limit:.3g}",
        _fmt(r.lipschitz_gimbal_max),
        _fmt(r.p6_margin, "n/a"),
    ]
    row += [_MARK[r.status(p)] for p in PROPERTIES]
    if with_mesh:
        row.append(("yes" if r.mesh_report["fits"] else "NO!") if r.mesh_report else "-")
    return row


def _table_notes(results: Sequence[CheckResult]) -> list[str]:
    by_reason: dict[str, list[str]] = {}
    for r in results:
        name = r.label if r.representation == "sarr" else f"{r.representation} {r.label}"
        for p in PROPERTIES:
            if not r.holds[p] and r.expected.get(p):
                by_reason.setdefault(str(r.expected[p]), []).append(f"{name} {r.space} {p}")
    notes = [f"* {reason}: {', '.join(where)}" for reason, where in by_reason.items()]
    ties = [f"{r.representation} {r.label} {r.space}" for r in results if not r.holds["P3"] and not r.expected.get("P3")
            and r.p3_same_class == int((r.p3_deg > P3_TOL_DEG).sum())]
    if ties:
        notes.append(
            "! P3 (unexpected) where C(C(R)) is, at every failing pose, another member of C(R)'s own class (d_G = 0): the "
            f"canonic pose is not unique there (two members equally near the identity), not a wrong decoding: {', '.join(ties)}"
        )
    for r in results:
        if r.mesh_report is not None:
            m = r.mesh_report
            notes.append(
                f"mesh: kappa of the mesh {','.join(str(k) for k in m['kappa_mesh'])}; canonic poses up to {m['p1_max_mm']:.3g} mm "
                f"off (tolerance {m['tolerance_mm']:.3g} mm); {m['p2_violations']} SARR changes under the mesh's symmetries"
                + (f": {m['why']}" if m["why"] else ": the kappa fits the mesh")
            )
    return notes


def format_table(results: Sequence[CheckResult]) -> str:
    """The human-readable "where it holds" table: one row per representation, class or group, and space."""
    head = ["repr", "class / group", "kappa", "G", "space", "poses", "P1 max deg", "P2 viol.", "P3 max deg", "P4 L max", "L lim", "gimbal L", "P6 margin"]
    head += list(PROPERTIES)
    with_mesh = any(r.mesh_report is not None for r in results)
    if with_mesh:
        head += ["mesh fits"]
    rows = [_table_row(r, with_mesh) for r in results]
    widths = [max(len(h), *(len(row[i]) for row in rows)) if rows else len(h) for i, h in enumerate(head)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(head, widths)).rstrip(), "  ".join("-" * w for w in widths)]
    lines += ["  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in rows]
    notes = _table_notes(results)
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
    jump = np.asarray(result.jump, dtype=bool)
    lip = np.asarray(result.lipschitz, dtype=np.float64)
    p4 = _p4_bad(jump, lip, result.lipschitz_limit) & ~np.asarray(result.gimbal, dtype=bool)
    return p2, p4
