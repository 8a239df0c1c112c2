"""What is measured: a representation of rotations under a symmetry group (:class:`Subject`, SARR's and the harmonic embedding's)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
from scipy.spatial.transform import Rotation

try:  # optional: BLAS on one thread while measuring (see _one_blas_thread)
    from threadpoolctl import threadpool_limits
except ImportError:  # pragma: no cover - then BLAS keeps its own thread count
    threadpool_limits = None

from .. import sarr
from ..grids import RotationGrid
from ..groups import RotationGroup, axis_angle_rotation, group_distance
from ..representations import get_representation
from ..symmetry import (
    Kappa,
    SymLike,
    SymmetryClass,
    known_failure,
    needs_y_fold,
    resolve,
    resolve_group,
    rotation_angle,
    visual_distance,
)
from .result import FOLD_REASON, GIMBAL_REASON, NU_REASON, P4_SLACK, PROPERTIES, _largest_finite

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
    rep = get_representation("sarr")  # the trainer's: sarr.forward, looked up at call time (tests swap it)

    def encode(R: Rotations) -> np.ndarray:
        return np.asarray(rep.encode(R if fc is None else R @ F.T, sym_f))

    G = cls.group()
    return Subject(
        name=rep.name,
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
    rep = get_representation("harmonic")  # the trainer's: harmonic.encode, looked up at call time (tests swap it)

    def encode(R: Rotations) -> np.ndarray:
        return np.asarray(rep.encode(R, G))

    def decode(y: np.ndarray) -> Rotations:
        return np.asarray(rep.decode(y, G))

    def twins(grid: RotationGrid) -> np.ndarray:
        return np.zeros((0, 2), dtype=np.int64) if G.is_finite else _visually_identical_pairs(grid, G)

    return Subject(
        name=rep.name,
        encode=encode,
        canonicalize=lambda R: decode(encode(R)),
        distance=lambda R1, R2: group_distance(R1, R2, G),
        group_elements=_group_samples(G, n_continuous),
        identical_pairs=twins,
        lipschitz_scale=rep.lipschitz(G) or 0.0,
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


