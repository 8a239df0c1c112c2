"""The result of a check: the tolerances, the reasons of expected failures and :class:`CheckResult`."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

try:  # optional: BLAS on one thread while measuring (see _one_blas_thread)
    from threadpoolctl import threadpool_limits
except ImportError:  # pragma: no cover - then BLAS keeps its own thread count
    threadpool_limits = None

from ..grids import RotationGrid
from ..groups import RotationGroup
from ..io.jsonfile import to_jsonable
from ..representations import checked_representations
from ..symmetry import (
    IDENTICAL_TOL_DEG,
    Kappa,
    SymmetryClass,
    kappa_to_json,
)

PROPERTIES = ("P1", "P2", "P3", "P4", "P6")
REPRESENTATIONS = checked_representations()  # the codecs marked checked: ("sarr", "harmonic")
DEFAULT_SPACES = ("T", "so3")
# The groups `check --all` measures the harmonic embedding for (on the SO(3) grid), each
# aligned and in the frames of random_frames().
NAMED_GROUPS = (*(f"C{n}" for n in range(2, 13)), *(f"D{n}" for n in range(2, 13)), "T", "O", "I", "Cinf", "Dinf", "SO3")
FRAME_SEED = 2026  # the seed of random_frames()

# Tolerances: poses closer than these count as equal.
P1_TOL_DEG = IDENTICAL_TOL_DEG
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


@dataclass(frozen=True, eq=False)
class P1Part:
    """P1 (equivalence) as measured.

    Attributes:
        deg: ``(N,)`` per pose, ``d_G(R, canonicalize(R))`` in degrees.
        max_deg: its maximum.
    """

    deg: np.ndarray
    max_deg: float

    def summary(self) -> dict[str, Any]:
        """The figures of ``to_dict()["P1"]`` (without ``holds``)."""
        return {"max_deg": self.max_deg}


@dataclass(frozen=True, eq=False)
class P2Part:
    """P2 (uniqueness) as measured.

    Attributes:
        diff: ``(N,)`` per pose, the largest difference of the values to any visually identical pose.
        bad: ``(N,)`` per pose, ``diff > P2_TOL``.
        violations: number of (pose, g) and (pose, pose) pairs with differing values.
        pairs_checked: how many such pairs were compared.
        grid_pairs: how many of them pair a grid pose with the first grid pose that looks
            identical to it (found geometrically; one pair per pose that has a twin).
        worst: the worst pairs, up to ``max_worst`` of each kind (``partner`` is ``"R @ g"``
            or ``"grid pose"``), as dicts with poses in degrees and the difference.
    """

    diff: np.ndarray
    bad: np.ndarray
    violations: int
    pairs_checked: int
    grid_pairs: int
    worst: list[dict]

    def summary(self, gimbal: np.ndarray) -> dict[str, Any]:
        """The figures of ``to_dict()["P2"]`` (without ``holds``); ``gimbal``: ``(N,)`` the gimbal poses."""
        return {
            "violations": int(self.violations),
            "pairs_checked": int(self.pairs_checked),
            "grid_pairs": int(self.grid_pairs),
            "bad_poses": int(self.bad.sum()),
            "bad_poses_gimbal": int((self.bad & gimbal).sum()),
            "max_diff": float(self.diff.max()) if len(self.diff) else 0.0,
            "worst": self.worst,
        }


@dataclass(frozen=True, eq=False)
class P3Part:
    """P3 (idempotence) as measured.

    Attributes:
        deg: ``(N,)`` per pose, ``angle(C(C(R)), C(R))`` in degrees.
        max_deg: its maximum.
        same_class: how many poses failing P3 have ``C(C(R))`` looking identical to ``C(R)``
            (``d_G = 0``): another member of the same class, i.e. the representative is not unique
            there (a tie), not a wrong decoding.
    """

    deg: np.ndarray
    max_deg: float
    same_class: int = 0

    def summary(self) -> dict[str, Any]:
        """The figures of ``to_dict()["P3"]`` (without ``holds``)."""
        return {"max_deg": self.max_deg, "bad_poses": int((self.deg > P3_TOL_DEG).sum()), "same_class_poses": int(self.same_class)}


@dataclass(frozen=True, eq=False)
class P4Part:
    """P4 (continuity) as measured.

    Attributes:
        lipschitz: ``(N,)`` per pose, the local Lipschitz estimate w.r.t. ``d_G`` (nan where undefined).
        lipschitz_max: its max over non-gimbal poses; ``lipschitz_quantiles`` its 50/90/99 %.
        lipschitz_gimbal_max: the max over gimbal poses (nan if none).
        lipschitz_limit: the bound P4 is held to (SARR: largest finite kappa x slack / cos beta;
            harmonic: the largest band, the embedding's Lipschitz bound).
        jump: ``(N,)`` per pose, a discontinuity found by the jump test.
        partner: ``(N,)`` per pose, the grid pose of the pair that gives its Lipschitz estimate
            (-1 where a small turn gives it).
        pairs: how many pairs of neighbouring grid rotations were compared.
        worst: the poses with the largest Lipschitz estimate (non-gimbal first), each with
            the neighbour it was measured against where that was a grid pose.
    """

    lipschitz: np.ndarray
    lipschitz_max: float
    lipschitz_quantiles: dict[str, float]
    lipschitz_gimbal_max: float
    lipschitz_limit: float
    jump: np.ndarray
    partner: np.ndarray
    pairs: int = 0
    worst: list[dict] = field(default_factory=list)

    def summary(self, gimbal: np.ndarray, largest_finite_kappa: int | None) -> dict[str, Any]:
        """The figures of ``to_dict()["P4"]`` (without ``holds``); ``gimbal``: ``(N,)`` the gimbal poses."""
        return {
            "lipschitz_max": self.lipschitz_max,
            "lipschitz_quantiles": self.lipschitz_quantiles,
            "lipschitz_limit": self.lipschitz_limit,
            "largest_finite_kappa": largest_finite_kappa,
            "neighbour_pairs": int(self.pairs),
            "jumps": int((self.jump & ~gimbal).sum()),
            "jumps_gimbal": int((self.jump & gimbal).sum()),
            "lipschitz_gimbal_max": self.lipschitz_gimbal_max,
            "worst": self.worst,
        }


@dataclass(frozen=True, eq=False)
class P6Part:
    """P6 (injectivity) as measured.

    Attributes:
        margin: the injectivity margin (``d_G`` in radians; nan where no pair of poses looks
            different, e.g. ``SO3``); ``margin_outside_gimbal`` without gimbal poses.
        by_source: the margin per source (``neighbours``, ``grid_pairs``, ``collisions``, ``random``).
        pairs: how many pairs each source compared.
        bad: ``(N,)`` per pose, in a grid pair whose ratio is at most ``P6_TOL``.
        worst: the pairs with the smallest ratios.
    """

    margin: float
    margin_outside_gimbal: float
    by_source: dict[str, float]
    pairs: dict[str, int]
    bad: np.ndarray
    worst: list[dict] = field(default_factory=list)

    def summary(self) -> dict[str, Any]:
        """The figures of ``to_dict()["P6"]`` (without ``holds``)."""
        return {
            "margin": self.margin,
            "margin_outside_gimbal": self.margin_outside_gimbal,
            "by_source": self.by_source,
            "pairs": self.pairs,
            "bad_poses": int(self.bad.sum()),
            "worst": self.worst,
        }


@dataclass
class CheckResult:
    """P1-P4 and P6 measured on one grid for one representation of one class or group.

    Per-pose arrays have shape ``(N,)`` and follow ``grid.euler`` row order.

    Attributes:
        sym: the class (:class:`SymmetryClass`) or group (:class:`~sarr_viz.groups.RotationGroup`) checked.
        space: the space's name as asked (``"T"``, ``"so3"``, ...).
        grid: the rotation grid.
        p1, p2, p3, p4, p6: what each property's measurement found (:class:`P1Part`, :class:`P2Part`,
            :class:`P3Part`, :class:`P4Part`, :class:`P6Part`).
        gimbal: per pose, at or next to gimbal lock.
        holds: property -> whether it holds on the whole grid.
        holds_outside_gimbal: the same with gimbal poses left out.
        expected: property -> why its failure is expected (SPEC §3/§4), or None.
        mesh_report: with ``mesh``: the geometry's verdict (``kappa_mesh``, ``p1_max_mm``,
            ``p2_violations``, ``fits``, ``why``); ``holds`` then also has ``P1_mesh``/``P2_mesh``.
        mesh_p1_mm: with ``mesh``: per pose, how far (mm) the canonic pose looks from ``R``.
        frame_change: SARR measured in the frame of its frame change (SPEC §3).
        representation: ``"sarr"`` or ``"harmonic"`` (the :class:`Subject`'s name).
        shared_with: in :func:`check_all`, the row whose measurement this one repeats (the same
            group and embedding on the same grid), else None.
        seconds: wall time of the check.
    """

    sym: SymmetryClass | RotationGroup
    space: str
    grid: RotationGrid
    p1: P1Part
    p2: P2Part
    p3: P3Part
    p4: P4Part
    p6: P6Part
    gimbal: np.ndarray
    holds: dict[str, bool]
    holds_outside_gimbal: dict[str, bool]
    expected: dict[str, str | None]
    mesh_report: dict | None = None
    mesh_p1_mm: np.ndarray | None = None
    frame_change: bool = False
    representation: str = "sarr"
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
            "P1": {**self.p1.summary(), "holds": self.holds["P1"]},
            "P2": {**self.p2.summary(self.gimbal), "holds": self.holds["P2"]},
            "P3": {**self.p3.summary(), "holds": self.holds["P3"]},
            "P4": {**self.p4.summary(self.gimbal, _largest_finite(kappa) if kappa is not None else None), "holds": self.holds["P4"]},
            "P6": {**self.p6.summary(), "holds": self.holds["P6"]},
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
            "p1_deg": self.p1.deg,
            "p2_bad": self.p2.bad,
            "p3_deg": self.p3.deg,
            "lipschitz": self.p4.lipschitz,
            "jump": self.p4.jump,
            "gimbal": self.gimbal,
            "p6_bad": self.p6.bad,
        }
        if self.mesh_p1_mm is not None:
            out["mesh_p1_mm"] = self.mesh_p1_mm
        return out


def _largest_finite(kappa: Sequence[float]) -> int:
    fin = [int(k) for k in kappa if not math.isinf(k)]
    return max(fin) if fin else 1


