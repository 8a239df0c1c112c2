"""SARR: the Symmetry-Aware Rotation Representation (forward, inverse, canonicalize).

One implementation serves numpy arrays and torch tensors: every public function returns
the type it was given (``sarr_viz.sarr_torch`` re-exports the same names for clarity).

Conventions (SPEC §1): ``R`` maps model to camera coordinates; Euler angles are
intrinsic XYZ, ``R = Rx(alpha) @ Ry(beta) @ Rz(gamma)``, in radians; symmetries act on
the right.  SARR arrays are ``(..., 2, 3)``: row 0 sines, row 1 cosines, columns
alpha, beta, gamma.

Choices documented here (SPEC §3, §4):

* ``nu`` uses the **raw** Euler angle, ``nu_x = cos(alpha)`` (not the clamped
  ``alpha|C`` of the paper's eq. 15).  With the clamped angle the map is not invariant
  under ``Rx(pi)`` for ``kappa = 2,2,2``; ``tests/test_sarr.py`` checks both facts.
* The inverse uses the corrected Algorithm 1 (errata 1, 2): the beta test is
  ``s_beta / nu_alpha < 0`` with ``arccos(c_beta) / kappa_beta`` otherwise, the gamma test
  ``s_gamma / (nu_alpha nu_beta) < 0`` with ``(2pi - arccos(c_gamma)) / kappa_gamma``.
* Kappa of the form ``(1, 2, kz)`` (T-LESS and ITODD class V) first fold alpha into
  ``[0, pi)`` with the y-symmetry ``R -> R @ Ry(pi)``.  Within 1e-4 rad of gimbal lock
  (1e-2 in single precision) alpha is too ill-conditioned for that test to pick the same
  twin for ``R`` and ``R @ Ry(pi)``; there the fold keeps the twin with ``sin(beta) >= 0``.
* ``canonicalize`` is computed from the Euler angles, where the sign information survives
  the ``nu = 0`` singular set, and equals ``inverse(forward(R))`` wherever that is defined.
* Angles within a tiny tolerance of a canonical interval's upper end snap to its lower end
  (1e-9 rad for float64, 1e-5 rad for single precision), so grid poses exactly on a
  symmetry boundary are idempotent.
* At gimbal lock (``cos beta ~ 0``) the coupled angle goes to the axis with the larger
  kappa (gamma for a z-symmetric object), so the z-symmetry still folds there; that rule is
  :func:`gimbal_axis`, the one for every Euler-based map.
* :func:`symmetry_boundaries` is the one rule for where the canonic angles jump (the
  figures' boundary lines and the explorer's boundary planes).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any, Literal, Sequence

import numpy as np

from ._backend import check_rotations as _check_rot
from ._backend import is_single_precision, namespace, project_so3
from .symmetry import SymLike, format_kappa, known_failure, needs_y_fold, parse_kappa

__all__ = [
    "matrix_to_euler",
    "euler_to_matrix",
    "forward",
    "forward_from_euler",
    "inverse",
    "inverse_to_euler",
    "canonicalize",
    "canonicalize_euler",
    "matrix_to_canonical_euler",
    "gimbal_axis",
    "symmetry_boundaries",
    "project_to_so3",
    "FRAME_CHANGES",
    "COMPONENTS",
    "component_index",
]

TWO_PI = 2.0 * math.pi
COMPONENTS = ("s_alpha", "s_beta", "s_gamma", "c_alpha", "c_beta", "c_gamma")
_GIMBAL_TOL = {False: 1e-9, True: 1e-6}
_SNAP_TOL = {False: 1e-9, True: 1e-5}
# Within this of gimbal lock (|cos beta| below it) the class-V fold decides by beta, not alpha.
_FOLD_NEAR_LOCK = {False: 1e-4, True: 1e-2}


def component_index(name: str) -> tuple[int, int]:
    """``"s_gamma" -> (0, 2)``: (row, column) of a named SARR component."""
    if name not in COMPONENTS:
        raise ValueError(f"unknown SARR component {name!r}; choose from {', '.join(COMPONENTS)}")
    row = 0 if name.startswith("s_") else 1
    col = ("alpha", "beta", "gamma").index(name[2:])
    return row, col


def _check_angles(a: Any) -> None:
    shape = tuple(a.shape)
    if len(shape) < 1 or shape[-1] != 3:
        raise ValueError(f"expected (..., 3) Euler angles, got shape {shape}")


# --------------------------------------------------------------------------------------
# Euler angles


def _euler(xp: Any, R: Any, single: bool, gimbal_to: Literal["alpha", "gamma"]) -> tuple[Any, Any, Any, Any]:
    """``(alpha, beta, gamma, cos_beta)``: the angles and the ``cos(beta)`` gimbal lock was decided on."""
    r00, r01, r02 = R[..., 0, 0], R[..., 0, 1], R[..., 0, 2]
    r11, r12 = R[..., 1, 1], R[..., 1, 2]
    r21, r22 = R[..., 2, 1], R[..., 2, 2]
    # cos(beta) from the first row: sqrt(1e-300) keeps the torch gradient finite at 0.
    cb = xp.sqrt(r00 * r00 + r01 * r01 + 1e-300)
    beta = xp.atan2(xp.clip(r02, -1.0, 1.0), cb)
    lock = cb < _GIMBAL_TOL[single]
    # Double-where: feed atan2 harmless values on the branch not taken (no NaN gradients).
    y_a = xp.where(lock, 0.0, -r12)
    x_a = xp.where(lock, 1.0, r22)
    y_g = xp.where(lock, 0.0, -r01)
    x_g = xp.where(lock, 1.0, r00)
    alpha = xp.atan2(y_a, x_a)
    gamma = xp.atan2(y_g, x_g)
    # At gimbal lock only alpha +- gamma is defined: R = Rx(a + s g) Ry(s pi/2), s = sign(beta).
    s = xp.where(r02 >= 0, 1.0, -1.0)
    y_l = xp.where(lock, r21, 0.0)
    x_l = xp.where(lock, r11, 1.0)
    coupled = xp.atan2(y_l, x_l)
    if gimbal_to == "alpha":
        alpha = xp.where(lock, coupled, alpha)
        gamma = xp.where(lock, 0.0 * gamma, gamma)
    else:
        alpha = xp.where(lock, 0.0 * alpha, alpha)
        gamma = xp.where(lock, s * coupled, gamma)
    return alpha, beta, gamma, cb


def matrix_to_euler(R: Any, gimbal: Literal["alpha", "gamma"] = "alpha") -> Any:
    """Intrinsic XYZ Euler angles of rotation matrices.

    Args:
        R: ``(..., 3, 3)`` rotations (numpy or torch).
        gimbal: at gimbal lock (``beta = +-pi/2``) only ``alpha +- gamma`` is defined; put it
            in ``"alpha"`` (gamma = 0, as scipy does) or in ``"gamma"`` (alpha = 0).

    Returns:
        ``(..., 3)`` angles ``(alpha, beta, gamma)`` in radians; alpha, gamma in
        ``(-pi, pi]``, beta in ``[-pi/2, pi/2]``.  Finite for any finite input.
    """
    _check_rot(R)
    xp = namespace(R)
    Rf = xp.asarray(R)
    a, b, g, _ = _euler(xp, Rf, is_single_precision(xp, R), gimbal)
    return xp.out(xp.stack([a, b, g], -1), R)


def euler_to_matrix(angles: Any) -> Any:
    """``R = Rx(alpha) @ Ry(beta) @ Rz(gamma)`` from ``(..., 3)`` radians -> ``(..., 3, 3)``."""
    _check_angles(angles)
    xp = namespace(angles)
    A = xp.asarray(angles)
    R = _euler_to_matrix(xp, A[..., 0], A[..., 1], A[..., 2])
    return xp.out(R, angles)


def _euler_to_matrix(xp: Any, a: Any, b: Any, g: Any) -> Any:
    ca, sa, cb, sb, cg, sg = xp.cos(a), xp.sin(a), xp.cos(b), xp.sin(b), xp.cos(g), xp.sin(g)
    row0 = xp.stack([cb * cg, -cb * sg, sb], -1)
    row1 = xp.stack([sa * sb * cg + ca * sg, ca * cg - sa * sb * sg, -sa * cb], -1)
    row2 = xp.stack([sa * sg - ca * sb * cg, ca * sb * sg + sa * cg, ca * cb], -1)
    return xp.stack([row0, row1, row2], -2)


def project_to_so3(R: Any) -> Any:
    """Nearest rotation (SVD, det +1) to each ``(..., 3, 3)`` matrix.

    torch tensors keep their dtype and device and have finite gradients at exact rotations
    (a damped polar-factor backward, :func:`sarr_viz._backend.project_so3`).
    """
    _check_rot(R)
    return project_so3(R)


# --------------------------------------------------------------------------------------
# The per-kappa constants


@dataclass(frozen=True)
class _Plan:
    kappa: tuple[float, float, float]
    lam: tuple[float, float, float]  # 0 for a continuous axis
    period: tuple[float, float, float]  # 2pi / kappa (0 for a continuous axis)
    nu: tuple[bool, bool]  # whether nu_alpha, nu_beta are active (1 < kappa < inf)
    fold: bool  # class-V fold
    gimbal_to: Literal["alpha", "gamma"]


def gimbal_axis(kappa: Sequence[float]) -> Literal["alpha", "gamma"]:
    """Where the coupled angle goes at gimbal lock (``beta = +-pi/2``) for ``kappa``.

    Only ``alpha +- gamma`` is defined there; it goes to the axis with the larger kappa
    (gamma for a z-symmetric object), so that axis's symmetry still folds at gimbal lock.
    The one rule for canonicalize, forward and every representation built on Euler angles.
    """
    return "gamma" if kappa[2] > kappa[0] else "alpha"


def _plan(sym: SymLike) -> _Plan:
    kappa = parse_kappa(sym)
    lam = tuple(0.0 if math.isinf(k) else float(k) for k in kappa)
    period = tuple(0.0 if math.isinf(k) else TWO_PI / k for k in kappa)
    nu = (1 < kappa[0] < math.inf, 1 < kappa[1] < math.inf)
    return _Plan(kappa, lam, period, nu, needs_y_fold(kappa), gimbal_axis(kappa))  # type: ignore[arg-type]


def _mod_snap(xp: Any, x: Any, period: float, tol: float) -> tuple[Any, Any]:
    """``x mod period`` in ``[0, period)`` and the number of periods taken off."""
    r = xp.remainder(x, period)
    k = xp.floor((x - r) / period + 0.5)
    hi = r > period - tol
    r = xp.where(hi, 0.0 * r, r)
    k = xp.where(hi, k + 1.0, k)
    return r, k


def _fold_sign(xp: Any, theta: Any, theta_c: Any, k: Any, kappa: float, period: float) -> Any:
    """``sign(cos(theta) / cos(theta_c))``: how nu flips between raw and canonic angle."""
    if kappa == 2:
        # cos(theta_c + k pi) = (-1)^k cos(theta_c), exactly, zeros included.
        return 1.0 - 2.0 * xp.remainder(k, 2.0)
    prod = xp.cos(theta) * xp.cos(theta_c)
    ref = xp.sign(xp.cos(k * period + period / 4.0))
    return xp.where(xp.abs(prod) > 1e-12, xp.sign(prod), ref)


def _prepare_angles(xp: Any, a: Any, b: Any, g: Any, plan: _Plan, single: bool, cos_b: Any = None) -> tuple[Any, Any, Any]:
    """The class-V fold ``R -> R @ Ry(pi)`` where it applies; other kappa pass through.

    One decision for a pose and its twin ``R @ Ry(pi)`` (issue 13.2): away from gimbal lock
    fold alpha from ``(pi - tol, 2pi - tol)`` onto ``[0, pi)``; within ``_FOLD_NEAR_LOCK`` of it,
    where alpha carries ``1e-16 / cos(beta)`` of rounding and the alpha test would pick
    different twins, keep the twin with ``sin(beta) >= 0`` (the twin's beta is ``-beta``).
    ``cos_b``: the ``cos(beta)`` the Euler extraction decided gimbal lock on (so both agree);
    None for angles given as such.
    """
    if not plan.fold:
        return a, b, g
    tol = _SNAP_TOL[single]
    am = xp.remainder(a, TWO_PI)
    cos_b = xp.abs(xp.cos(b)) if cos_b is None else cos_b
    by_alpha = (am > math.pi - tol) & (am < TWO_PI - tol)
    m = xp.where(cos_b < _FOLD_NEAR_LOCK[single], xp.sin(b) < 0, by_alpha)
    # R @ Ry(pi) = (a - pi, -b, pi - g).  At gimbal lock only a +- g is defined and the
    # angles have the locked form (a or g zero); (a, -b, -g) is the same turn in that form.
    lock = cos_b < _GIMBAL_TOL[single]
    a = xp.where(m & ~lock, am - math.pi, a)
    g = xp.where(m, xp.where(lock, -g, math.pi - g), g)
    b = xp.where(m, -b, b)
    return a, b, g


def _forward_angles(xp: Any, a: Any, b: Any, g: Any, plan: _Plan) -> Any:
    lx, ly, lz = plan.lam
    nu_a = xp.cos(a) if plan.nu[0] else 1.0
    nu_b = xp.cos(b) if plan.nu[1] else 1.0
    sa, ca = xp.sin(lx * a), xp.cos(lx * a)
    sb, cb = xp.sin(ly * b) * nu_a, xp.cos(ly * b)
    sg, cg = xp.sin(lz * g) * nu_a * nu_b, xp.cos(lz * g)
    return xp.stack([xp.stack([sa, sb, sg], -1), xp.stack([ca, cb, cg], -1)], -2)


def _warn_known(plan: _Plan) -> None:
    why = known_failure(plan.kappa)
    if why and plan.kappa not in _WARNED:
        _WARNED.add(plan.kappa)
        warnings.warn(
            f"SARR does not hold on SO(3) for kappa {format_kappa(plan.kappa)}: {why}",
            RuntimeWarning,
            stacklevel=3,
        )


_WARNED: set[tuple[float, float, float]] = set()


def _angles_of(R: Any, plan: _Plan) -> tuple[Any, bool, Any, Any, Any, Any]:
    """``(xp, single, alpha, beta, gamma, cos beta)`` of ``(..., 3, 3)`` rotations, the coupled
    angle at gimbal lock going where ``plan`` says (:func:`gimbal_axis`)."""
    xp = namespace(R)
    single = is_single_precision(xp, R)
    return (xp, single, *_euler(xp, xp.asarray(R), single, plan.gimbal_to))


def forward(R: Any, sym: SymLike) -> Any:
    """SARR of rotation matrices.

    Args:
        R: ``(..., 3, 3)`` rotations, numpy or torch (differentiable; finite gradients
            also at gimbal lock).  Slightly non-orthonormal input gives finite output;
            use :func:`project_to_so3` to clean it first.
        sym: kappa tuple such as ``(1, 1, math.inf)``, a class name such as ``"tless:II"``,
            or a :class:`~sarr_viz.symmetry.SymmetryClass`.

    Returns:
        ``(..., 2, 3)``: ``[[s_a, s_b, s_g], [c_a, c_b, c_g]]`` with
        ``s_a = sin(l_x a)``, ``s_b = sin(l_y b) nu_x``, ``s_g = sin(l_z g) nu_x nu_y``,
        ``c_i = cos(l_i theta_i)``; ``l_i = 0`` on a continuous axis.  Same dtype as ``R``.
    """
    _check_rot(R)
    plan = _plan(sym)
    xp, single, a, b, g, cb = _angles_of(R, plan)
    a, b, g = _prepare_angles(xp, a, b, g, plan, single, cb)
    return xp.out(_forward_angles(xp, a, b, g, plan), R)


def forward_from_euler(angles: Any, sym: SymLike) -> Any:
    """SARR of ``(..., 3)`` intrinsic XYZ Euler angles (radians) -> ``(..., 2, 3)``.

    Same as ``forward(euler_to_matrix(angles), sym)`` up to the Euler branch: the angles are
    used as given (after the class-V fold), which is what grids want.
    """
    _check_angles(angles)
    plan = _plan(sym)
    xp = namespace(angles)
    A = xp.asarray(angles)
    single = is_single_precision(xp, angles)
    a, b, g = _prepare_angles(xp, A[..., 0], A[..., 1], A[..., 2], plan, single)
    return xp.out(_forward_angles(xp, a, b, g, plan), angles)


def _canonical_angles(xp: Any, a: Any, b: Any, g: Any, plan: _Plan, single: bool, cos_b: Any = None) -> tuple[Any, Any, Any]:
    a, b, g = _prepare_angles(xp, a, b, g, plan, single, cos_b)
    tol = _SNAP_TOL[single]
    out = []
    sign = 1.0
    for axis, theta in enumerate((a, b, g)):
        theta = sign * theta
        k_axis = plan.kappa[axis]
        if math.isinf(k_axis):
            out.append(0.0 * theta)
            continue
        P = plan.period[axis]
        theta_c, k = _mod_snap(xp, theta, P, tol)
        out.append(theta_c)
        if axis < 2 and plan.nu[axis]:
            sign = sign * _fold_sign(xp, theta, theta_c, k, k_axis, P)
    return out[0], out[1], out[2]


def canonicalize_euler(angles: Any, sym: SymLike) -> Any:
    """Canonic Euler angles ``(alpha|C, beta|C, gamma|C)`` of ``(..., 3)`` Euler angles.

    Each angle lies in ``[0, 2pi/kappa)`` (0 on a continuous axis); the rotation they
    define is equivalent to the input under ``G(kappa)`` wherever SPEC §3 says SARR holds.
    """
    _check_angles(angles)
    plan = _plan(sym)
    xp = namespace(angles)
    A = xp.asarray(angles)
    single = is_single_precision(xp, angles)
    a, b, g = _canonical_angles(xp, A[..., 0], A[..., 1], A[..., 2], plan, single)
    return xp.out(xp.stack([a, b, g], -1), angles)


def matrix_to_canonical_euler(R: Any, sym: SymLike) -> Any:
    """Canonic Euler angles of rotations: ``(..., 3, 3) -> (..., 3)``, each in ``[0, 2pi/kappa_i)``.

    The angles are taken with :func:`gimbal_axis`'s rule, so
    ``euler_to_matrix(matrix_to_canonical_euler(R, k)) == canonicalize(R, k)``.
    """
    _check_rot(R)
    plan = _plan(sym)
    xp, single, a, b, g, cb = _angles_of(R, plan)
    a, b, g = _canonical_angles(xp, a, b, g, plan, single, cb)
    return xp.out(xp.stack([a, b, g], -1), R)


def symmetry_boundaries(
    sym: SymLike,
    lo_deg: Sequence[float] | np.ndarray = (0.0, -180.0, 0.0),
    hi_deg: Sequence[float] | np.ndarray = (360.0, 180.0, 360.0),
    closed: bool = True,
) -> dict[int, list[float]]:
    """Where the canonic Euler angles jump: the one rule for the figures and the explorer.

    A finite ``kappa_i > 1`` folds angle ``i`` into ``[0, 360 / kappa_i)``, so it jumps at the
    multiples of ``360 / kappa_i``; the class-V fold (SPEC §3) adds alpha at the multiples of
    180 deg.  Continuous and trivial axes have none.

    Args:
        sym: kappa, class name or :class:`~sarr_viz.symmetry.SymmetryClass`.
        lo_deg, hi_deg: ``(3,)`` the range of alpha, beta, gamma to list (degrees).
        closed: include boundaries on the range's ends (else only those strictly inside).

    Returns:
        ``{0: [...], 1: [...], 2: [...]}``: sorted degrees for alpha, beta, gamma.
    """
    kappa = parse_kappa(sym)
    out: dict[int, list[float]] = {}
    for axis in range(3):
        lo, hi = float(lo_deg[axis]), float(hi_deg[axis])
        periods = [360.0 / kappa[axis]] if math.isfinite(kappa[axis]) and kappa[axis] > 1 else []
        if axis == 0 and needs_y_fold(kappa):
            periods.append(180.0)
        vals = set()
        for period in periods:
            for j in range(math.ceil((lo - 1e-9) / period), math.floor((hi + 1e-9) / period) + 1):
                v = round(j * period, 9) + 0.0
                if closed or lo + 1e-9 < v < hi - 1e-9:
                    vals.add(v)
        out[axis] = sorted(vals)
    return out


# Fixed changes of object frame that put a 4-fold axis on z (SPEC §3): with F below,
# an object of kappa `before` has kappa `after` in the frame x' = F x, and a pose R becomes
# R @ F.T.  For CUB_XZ, F = Rx(pi/2) maps y to z; for CUB_YZ, F = Ry(-pi/2) maps x to z.
@dataclass(frozen=True)
class FrameChange:
    F: np.ndarray
    before: tuple[float, float, float]
    after: tuple[float, float, float]


FRAME_CHANGES: dict[str, FrameChange] = {
    "CUB_XZ": FrameChange(np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]), (2.0, 4.0, 2.0), (2.0, 2.0, 4.0)),
    "CUB_YZ": FrameChange(np.array([[0.0, 0, -1], [0, 1, 0], [1, 0, 0]]), (4.0, 2.0, 2.0), (2.0, 2.0, 4.0)),
}


def frame_change_for(sym: SymLike) -> FrameChange | None:
    """The frame change that makes SARR work for this kappa, if one is known."""
    kappa = parse_kappa(sym)
    for fc in FRAME_CHANGES.values():
        if fc.before == kappa:
            return fc
    return None


def canonicalize(R: Any, sym: SymLike, frame_change: bool = False) -> Any:
    """The canonic rotation ``R|C``: ``inverse(forward(R))``, computed from the angles.

    Args:
        R: ``(..., 3, 3)`` rotations (numpy or torch).
        sym: kappa, class name or :class:`~sarr_viz.symmetry.SymmetryClass`.
        frame_change: for kappa with a known fix (CUB_XZ, CUB_YZ) canonicalize in the frame
            where the 4-fold axis is z, which makes the result correct on SO(3).

    Returns:
        ``(..., 3, 3)`` rotations with canonic Euler angles, same type and dtype as ``R``.
        Warns once for kappa where SARR is known not to hold on SO(3) (SPEC §3).
    """
    _check_rot(R)
    fc = frame_change_for(sym) if frame_change else None
    if fc is not None:
        xp = namespace(R)
        F = fc.F if xp.name == "numpy" else xp.t.as_tensor(fc.F, dtype=R.dtype, device=R.device)
        Ft = F.T
        return canonicalize(R @ Ft, fc.after) @ F
    plan = _plan(sym)
    if known_failure(plan.kappa):
        _warn_known(plan)
    xp, single, a, b, g, cb = _angles_of(R, plan)
    a, b, g = _canonical_angles(xp, a, b, g, plan, single, cb)
    return xp.out(_euler_to_matrix(xp, a, b, g), R)


def inverse_to_euler(S: Any, sym: SymLike) -> Any:
    """Canonic Euler angles from SARR values (corrected Algorithm 1, SPEC §3).

    Args:
        S: ``(..., 2, 3)`` SARR arrays (need not be exactly consistent: cosines are
            clipped to [-1, 1], the sign tests use the de-nu'd sines).
        sym: kappa, class name or class.

    Returns:
        ``(..., 3)`` angles, each in ``[0, 2pi/kappa)``, 0 on a continuous axis.
    """
    shape = tuple(S.shape)
    if len(shape) < 2 or shape[-2:] != (2, 3):
        raise ValueError(f"expected (..., 2, 3) SARR arrays, got shape {shape}")
    plan = _plan(sym)
    xp = namespace(S)
    Sf = xp.asarray(S)
    tol = _SNAP_TOL[is_single_precision(xp, S)]
    angles = []
    # The de-nu'd sine s / (nu_x nu_y) has the sign of s times the signs of the nu so far.
    nu_sign = 1.0
    for axis in range(3):
        s, c = Sf[..., 0, axis], Sf[..., 1, axis]
        k_axis = plan.kappa[axis]
        if math.isinf(k_axis):
            theta = 0.0 * c
        else:
            base = xp.arccos_clipped(c)  # finite torch gradients at c = +-1 (identity, half-turns)
            theta = xp.where(s * nu_sign < 0, TWO_PI - base, base) / k_axis
            theta = xp.where(theta > plan.period[axis] - tol, 0.0 * theta, theta)
        angles.append(theta)
        if axis < 2 and plan.nu[axis]:
            nu_sign = nu_sign * xp.sign(xp.cos(theta))
    return xp.out(xp.stack(angles, -1), S)


def inverse(S: Any, sym: SymLike) -> Any:
    """Canonic rotation matrices ``R|C`` from ``(..., 2, 3)`` SARR arrays -> ``(..., 3, 3)``."""
    return euler_to_matrix(inverse_to_euler(S, sym))
