"""Rotations on the sphere: a model axis's direction and the in-plane angle about it.

The orbit views (``sarr-viz plot so3`` and the explorer's sphere view, in the style of
Implicit-PDF's Mollweide plots) place
a rotation ``Q`` (model -> camera, SPEC §1) on the sphere by the direction one model axis
points to in the camera frame and colours it by the rotation about that direction:

* **Shown axis** ``a``: a unit vector of the model frame -- x, y, z, or the group's main axis
  (``RotationGroup.main_axis``: the n-fold axis of C_n and D_n, the continuous axis of Cinf
  and Dinf), its sign chosen so its largest component is positive.
* **Reference axis** ``b``: the model axis that follows ``a``'s largest component in the
  order x -> y -> z -> x, made perpendicular to ``a`` (``a = z`` gives ``b = x``, ``a = x``
  gives ``b = y``, ``a = y`` gives ``b = z``).
* **Direction** ``d = Q a`` (camera frame), drawn at longitude ``atan2(d_y, d_x)`` and latitude
  ``asin(d_z)``: latitude +90 deg is the axis pointing along the camera's viewing direction
  (+z, away from the camera), -90 deg towards the camera.
* **In-plane angle** ``psi``: the angle of ``t = Q b`` (which is perpendicular to ``d``) about
  ``d``, counter-clockwise seen from outside the sphere (right-handed about ``d``), measured
  from the local north ``r = (e_z - d_z d) / |e_z - d_z d|``:
  ``psi = atan2((r x t) . d, r . t)`` in ``[0, 2 pi)``.  On a map with north up and east to
  the right, ``psi`` turns counter-clockwise from up.  At the poles (``d = +-e_z``, where
  north is undefined) the reference is the camera's x axis ``e_x``.

``(d, psi)`` determines ``Q`` (:func:`pose_from_direction` is the inverse), so the orbit
``{Q g : g in G}`` of a finite group has exactly ``|G|`` distinct ``(d, psi)``; ``g`` turning
about ``a`` by ``phi`` keeps ``d`` and adds ``phi`` to ``psi``, so a C_n orbit about the shown
axis is one direction with n in-plane angles ``360/n`` apart.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal, Sequence

import numpy as np

from .errors import InputError
from .groups import RotationGroup
from .sarr import euler_to_matrix

__all__ = [
    "AxisChoice",
    "AXIS_CHOICES",
    "DEFAULT_POSES_DEG",
    "PoseOrbit",
    "shown_axis",
    "direction_inplane",
    "pose_from_direction",
    "orbit_directions",
    "orbit_loops",
    "pose_orbit",
    "lonlat",
    "spoke_ends",
    "map_polyline",
    "parse_pose",
]

AxisChoice = Literal["x", "y", "z", "main"]
AXIS_CHOICES = ("x", "y", "z", "main")
# Three poses with no special relation to x, y, z (Euler degrees, intrinsic XYZ).
DEFAULT_POSES_DEG = ((20.0, 30.0, 40.0), (70.0, -25.0, 160.0), (-50.0, 55.0, 280.0))
_POLE_TOL = 1e-9
_E = np.eye(3)


# --------------------------------------------------------------------------------------
# Axis, direction, in-plane angle


def _unit(v: Any, what: str) -> np.ndarray:
    u = np.asarray(v, dtype=np.float64)
    n = np.linalg.norm(u)
    if u.shape != (3,) or not np.isfinite(u).all() or n < 1e-12:
        raise InputError(f"{what} must be a non-zero 3-vector, got {v!r}")
    return u / n


def shown_axis(group: RotationGroup, axis: AxisChoice | str | Sequence[float] = "main") -> tuple[np.ndarray, np.ndarray, str]:
    """The model axis ``a`` to show, its reference axis ``b`` and a label (see the module docstring).

    Args:
        group: the symmetry (for ``"main"``).
        axis: ``"x"``, ``"y"``, ``"z"``, ``"main"`` or a 3-vector in the model frame.

    Returns:
        ``(a, b, label)``: ``(3,)`` unit vectors, ``b`` perpendicular to ``a``; the label is
        ``"z"`` for a coordinate axis, else the vector, e.g. ``"(0.577, 0.577, 0.577)"``.

    Raises:
        InputError: an unknown axis name or a zero vector.
    """
    if isinstance(axis, str):
        if axis not in AXIS_CHOICES:
            raise InputError(f"unknown axis {axis!r}; choose x, y, z or main (the group's main axis)")
        a = group.main_axis if axis == "main" else _E["xyz".index(axis)].copy()
    else:
        a = _unit(axis, "the shown axis")
    a = _unit(a, "the shown axis")
    i = int(np.argmax(np.abs(a)))
    if a[i] < 0:
        a = -a
    b0 = _E[(i + 1) % 3]
    b = b0 - np.dot(b0, a) * a
    b /= np.linalg.norm(b)
    hit = [k for k in range(3) if abs(abs(a[k]) - 1.0) < 1e-9]
    label = "xyz"[hit[0]] if hit else "(" + ", ".join(f"{v:.3g}" for v in a) + ")"
    return a, b, label


def _north(d: np.ndarray) -> np.ndarray:
    """The local north ``(..., 3)`` at directions ``d``; the camera's x axis at the poles."""
    n = np.broadcast_to(_E[2], d.shape) - d[..., 2:3] * d
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    pole = norm < _POLE_TOL
    return np.where(pole, np.broadcast_to(_E[0], d.shape), n / np.where(pole, 1.0, norm))


def direction_inplane(Q: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Direction ``d = Q a`` and in-plane angle ``psi`` of rotations (the module docstring's definition).

    Args:
        Q: ``(..., 3, 3)`` rotations, model -> camera.
        a, b: ``(3,)`` the shown axis and its perpendicular reference axis (model frame).

    Returns:
        ``d``: ``(..., 3)`` unit vectors in the camera frame; ``psi``: ``(...)`` radians in ``[0, 2 pi)``.
    """
    Q = np.asarray(Q, dtype=np.float64)
    if Q.shape[-2:] != (3, 3):
        raise ValueError(f"expected (..., 3, 3) rotations, got shape {Q.shape}")
    d = Q @ a
    t = Q @ b
    r = _north(d)
    psi = np.arctan2(np.sum(np.cross(r, t) * d, axis=-1), np.sum(r * t, axis=-1))
    return d, np.mod(psi, 2.0 * math.pi)


def pose_from_direction(d: np.ndarray, psi: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The rotations with ``Q a = d`` and in-plane angle ``psi``: the inverse of :func:`direction_inplane`.

    Args:
        d: ``(..., 3)`` unit directions (camera frame).
        psi: ``(...)`` in-plane angles in radians (broadcast against ``d``).
        a, b: ``(3,)`` the shown axis and its perpendicular reference axis (model frame).

    Returns:
        ``(..., 3, 3)`` rotations: ``Q = [d, t, d x t] [a, b, a x b]^T`` with
        ``t = cos(psi) r + sin(psi) (d x r)`` and ``r`` the local north.
    """
    d = np.asarray(d, dtype=np.float64)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    psi = np.asarray(psi, dtype=np.float64)
    r = _north(d)
    t = np.cos(psi)[..., None] * r + np.sin(psi)[..., None] * np.cross(d, r)
    cam = np.stack([d, t, np.cross(d, t)], axis=-1)
    model = np.stack([a, b, np.cross(a, b)], axis=-1)
    return cam @ model.T


def orbit_directions(R: np.ndarray, group: RotationGroup, axis: AxisChoice | str | Sequence[float] = "main", n_continuous: int = 360) -> tuple[np.ndarray, np.ndarray]:
    """Where each pose of the orbit ``{R @ g : g in G}`` sits on the sphere.

    Args:
        R: ``(..., 3, 3)`` poses (model -> camera).
        group: the symmetry.
        axis: the shown model axis (:func:`shown_axis`).
        n_continuous: samples per coset of a continuous group (Cinf, Dinf); SO3 gets
            ``4 n_continuous`` seeded random rotations (:meth:`RotationGroup.sample`).

    Returns:
        ``(points, inplane)``: ``(..., m, 3)`` directions ``R g a`` and ``(..., m)`` in-plane
        angles in ``[0, 2 pi)``.  Finite groups: ``m = |G|``, one per element in
        ``group.elements`` order.  Cinf / Dinf: ``m = cosets * n_continuous``, each coset's
        turns ``h @ turn(axis, 2 pi k / n)`` consecutive, so each coset traces a closed curve
        (the sample after the last is the first; :func:`orbit_loops` gives the count).
    """
    Q, a, b = _orbit_poses(R, group, axis, n_continuous)
    return direction_inplane(Q, a, b)


def _orbit_poses(R: np.ndarray, group: RotationGroup, axis: AxisChoice | str | Sequence[float], n_continuous: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(Q, a, b)``: the orbit ``R @ g`` ``(..., m, 3, 3)`` of :func:`orbit_directions` and the
    shown axis ``a`` with its reference ``b`` (:func:`shown_axis`), arguments checked."""
    R = np.asarray(R, dtype=np.float64)
    if R.shape[-2:] != (3, 3):
        raise ValueError(f"expected (..., 3, 3) rotations, got shape {R.shape}")
    if not (isinstance(n_continuous, int) and 3 <= n_continuous <= 100000):
        raise InputError(f"samples per continuous coset must be an integer in 3..100000, got {n_continuous!r}")
    a, b, _ = shown_axis(group, axis)
    return R[..., None, :, :] @ group.sample(n_continuous), a, b


def orbit_loops(group: RotationGroup) -> int:
    """How many closed curves :func:`orbit_directions` traces: the cosets of Cinf / Dinf, 0 otherwise."""
    return len(group.elements) if group.axis is not None else 0


@dataclass
class PoseOrbit:
    """One pose's orbit, ready to draw.

    Attributes:
        label: legend text, e.g. ``"pose 1: (20, 30, 40)°"``.
        R: ``(3, 3)`` the pose.
        directions: ``(m, 3)`` unit directions (camera frame).
        inplane: ``(m,)`` in-plane angles, radians.
        spokes: ``(m, 3)`` spoke ends: ``d`` turned a little towards ``Q b`` (:func:`spoke_ends`).
        loops: closed curves the samples form (0: ``m`` separate poses of a finite group).
        dense: every pose looks the same (SO3): the samples are random, not an orbit to read.
    """

    label: str
    R: np.ndarray
    directions: np.ndarray
    inplane: np.ndarray
    spokes: np.ndarray
    loops: int
    dense: bool


def spoke_ends(Q: np.ndarray, b: np.ndarray, a: np.ndarray, length_deg: float = 9.0) -> np.ndarray:
    """Ends of short arcs from ``d = Q a`` towards ``t = Q b``: ``cos(l) d + sin(l) t``, ``(..., 3)``."""
    d, t = np.asarray(Q) @ a, np.asarray(Q) @ b
    lr = math.radians(length_deg)
    return math.cos(lr) * d + math.sin(lr) * t


def pose_orbit(
    R: np.ndarray, group: RotationGroup, axis: AxisChoice | str | Sequence[float] = "main", n_continuous: int = 360, label: str = "", spoke_deg: float = 9.0
) -> PoseOrbit:
    """The orbit of one ``(3, 3)`` pose: directions, in-plane angles and spoke ends (see :class:`PoseOrbit`)."""
    R = np.asarray(R, dtype=np.float64).reshape(3, 3)
    Q, a, b = _orbit_poses(R, group, axis, n_continuous)
    d, psi = direction_inplane(Q, a, b)
    return PoseOrbit(label, R, d, psi, spoke_ends(Q, b, a, spoke_deg), orbit_loops(group), group.is_so3)


# --------------------------------------------------------------------------------------
# Map coordinates


def lonlat(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Longitude ``atan2(d_y, d_x)`` in ``(-pi, pi]`` and latitude ``asin(d_z)`` of ``(..., 3)`` directions."""
    d = np.asarray(d, dtype=np.float64)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    return np.arctan2(d[..., 1], d[..., 0]), np.arcsin(np.clip(d[..., 2], -1.0, 1.0))


def map_polyline(d: np.ndarray, closed: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A path of directions as map coordinates, broken where it crosses the seam (longitude +-pi).

    A segment crosses the seam where it passes the half-plane ``y = 0, x < 0``; the crossing
    point is inserted on both sides (at longitude +pi and -pi, same latitude) with a ``nan``
    between them, so the line reaches the map's edge and goes on from the other edge.

    Args:
        d: ``(n, 3)`` directions along the path.
        closed: join the last point back to the first.

    Returns:
        ``(lon, lat, source)``: radians with ``nan`` at the breaks, and for each output point
        the path sample it belongs to (the segment's start for inserted points, -1 at breaks).
    """
    d = np.asarray(d, dtype=np.float64).reshape(-1, 3)
    idx = np.arange(len(d))
    if closed and len(d) > 1:
        d, idx = np.concatenate([d, d[:1]]), np.concatenate([idx, idx[:1]])
    lon, lat = lonlat(d)
    p, q = d[:-1], d[1:]
    change = (p[:, 1] >= 0) != (q[:, 1] >= 0)
    t = np.where(change, p[:, 1] / np.where(change, p[:, 1] - q[:, 1], 1.0), 0.0)
    c = p + t[:, None] * (q - p)
    cross = np.flatnonzero(change & (c[:, 0] < 0))
    out_lon: list[Any] = []
    out_lat: list[Any] = []
    out_src: list[Any] = []
    start = 0
    for i in cross.tolist():
        side = math.pi if p[i, 1] >= 0 else -math.pi
        c_lat = float(lonlat(c[i])[1])
        out_lon += [lon[start : i + 1], [side, math.nan, -side]]
        out_lat += [lat[start : i + 1], [c_lat, math.nan, c_lat]]
        out_src += [idx[start : i + 1], [idx[i], -1, idx[i]]]
        start = i + 1
    out_lon.append(lon[start:])
    out_lat.append(lat[start:])
    out_src.append(idx[start:])
    return (np.concatenate(out_lon).astype(np.float64), np.concatenate(out_lat).astype(np.float64), np.concatenate(out_src).astype(np.int64))




def parse_pose(text: str | Sequence[float] | np.ndarray) -> np.ndarray:
    """A pose from Euler angles in degrees (intrinsic XYZ, SPEC §1): ``"30,0,45"`` -> ``(3, 3)``.

    Raises:
        InputError: not three finite numbers.
    """
    try:
        vals = [float(v) for v in text.replace(" ", "").split(",")] if isinstance(text, str) else [float(v) for v in text]
    except (TypeError, ValueError):
        vals = []
    if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
        raise InputError(f"invalid pose {text!r}: write Euler angles alpha,beta,gamma in degrees (intrinsic XYZ), e.g. 30,0,45")
    return euler_to_matrix(np.radians(np.array(vals)))
