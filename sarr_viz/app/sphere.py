"""Pure maths of the explorer's sphere view: directions, their poses, arcs, the camera.

The sphere view draws a rotation ``Q`` (model -> camera) at the direction ``d = Q a`` that the
shown model axis ``a`` points to in the camera frame (:mod:`sarr_viz.orbits` defines ``a``,
its reference axis ``b`` and the in-plane angle ``psi``; the same maths as ``sarr-viz plot
so3``).  Scene coordinates are the camera frame scaled by :data:`SPHERE_RADIUS` about
:data:`SPHERE_CENTER`: scene z up is the camera's viewing direction +z (latitude +90 deg).

The points are a Fibonacci sphere of directions; for the in-plane angle of the slider each
is the pose ``Q(d, psi)`` (:func:`sarr_viz.orbits.pose_from_direction`).  Glyphs sit at a
coarser Fibonacci set of directions, each pose oriented so its shown axis points outwards.

Nothing here touches viser: :class:`~sarr_viz.app.sphereview.SphereView` draws what these
functions compute.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..orbits import pose_from_direction
from .layout import CameraPose

__all__ = [
    "SPHERE_RADIUS",
    "SPHERE_CENTER",
    "DEFAULT_DIRECTIONS",
    "DEFAULT_GLYPHS",
    "SphereLayout",
    "fibonacci_directions",
    "sphere_layout",
    "sphere_poses",
    "direction_positions",
    "arc_segments",
    "ray_direction",
    "circle_segments",
    "sphere_camera",
]

SPHERE_RADIUS = 1.2
SPHERE_CENTER = np.array([0.0, 0.0, 0.0])
DEFAULT_DIRECTIONS = 4000  # about 3.2 deg apart: a few thousand points, far below the point budget
DEFAULT_GLYPHS = 60


def fibonacci_directions(n: int) -> np.ndarray:
    """``n`` nearly uniform unit vectors (a Fibonacci sphere): ``(n, 3)`` float64, none at a pole."""
    if int(n) < 1:
        raise ValueError(f"need at least one direction, got {n}")
    i = np.arange(int(n)) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = i * math.pi * (3.0 - math.sqrt(5.0))
    s = np.sqrt(1.0 - z * z)
    return np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=-1)


@dataclass(frozen=True)
class SphereLayout:
    """The directions a sphere view draws.

    Attributes:
        directions: ``(N, 3)`` unit vectors (camera frame) of the points.
        glyph_index: ``(G,)`` the points that carry a glyph (a coarse, even subset).
        radius: scene units; ``center``: ``(3,)`` scene point.
    """

    directions: np.ndarray
    glyph_index: np.ndarray
    radius: float = SPHERE_RADIUS
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def positions(self) -> np.ndarray:
        """``(N, 3)`` float32 scene positions of the points."""
        return direction_positions(self.directions, self)

    @property
    def spacing_deg(self) -> float:
        """Typical angle between neighbouring points (degrees)."""
        return math.degrees(math.sqrt(4.0 * math.pi / len(self.directions)))

    @property
    def point_size(self) -> float:
        return float(0.8 * math.radians(self.spacing_deg) * self.radius)

    @property
    def glyph_gap(self) -> float:
        """Scene distance between neighbouring glyphs."""
        return float(math.sqrt(4.0 * math.pi / max(len(self.glyph_index), 1)) * self.radius)

    def __len__(self) -> int:
        return len(self.directions)


def sphere_layout(n: int = DEFAULT_DIRECTIONS, n_glyphs: int = DEFAULT_GLYPHS, radius: float = SPHERE_RADIUS) -> SphereLayout:
    """``n`` Fibonacci directions, and for each of ``n_glyphs`` coarse Fibonacci directions
    the nearest of them (the glyph points)."""
    d = fibonacci_directions(n)
    coarse = fibonacci_directions(min(int(n_glyphs), int(n)))
    idx = np.unique(np.argmax(coarse @ d.T, axis=1)).astype(np.int64)
    return SphereLayout(d, idx, float(radius))


def sphere_poses(directions: np.ndarray, psi: float, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The poses ``Q(d, psi)`` of directions: ``(N, 3)`` -> ``(N, 3, 3)`` (``Q a = d``, in-plane
    angle ``psi`` radians about ``d``; :func:`sarr_viz.orbits.pose_from_direction`)."""
    d = np.asarray(directions, np.float64)
    return pose_from_direction(d, np.full(d.shape[:-1], float(psi)), a, b)


def direction_positions(d: np.ndarray, layout: SphereLayout, lift: float = 1.0) -> np.ndarray:
    """Scene positions ``(..., 3)`` float32 of directions at ``lift`` times the radius."""
    u = np.asarray(d, np.float64)
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    return (np.asarray(layout.center) + u * (layout.radius * lift)).astype(np.float32)


def ray_direction(origin: Sequence[float], direction: Sequence[float], layout: SphereLayout, lift: float = 1.0) -> np.ndarray | None:
    """Where a click ray first meets the sphere (radius times ``lift``), as a unit direction
    from its centre (``(3,)``), or None when it misses."""
    o = np.asarray(origin, np.float64) - np.asarray(layout.center)
    d = np.asarray(direction, np.float64)
    n = float(np.linalg.norm(d))
    if n == 0:
        return None
    d = d / n
    r = layout.radius * lift
    b = float(o @ d)
    disc = b * b - (float(o @ o) - r * r)
    if disc < 0:
        return None
    t = -b - math.sqrt(disc)
    if t < 0:
        t = -b + math.sqrt(disc)  # the origin is inside the sphere
    if t < 0:
        return None
    hit = o + t * d
    return hit / np.linalg.norm(hit)


def arc_segments(d1: np.ndarray, d2: np.ndarray, max_step_deg: float = 8.0, max_steps: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """Great-circle arcs between pairs of directions, as line segments of equal angle.

    Each arc gets ``ceil(angle / max_step_deg)`` segments (at least 1, at most ``max_steps``),
    so short arcs (small errors) cost one segment.  Antipodal pairs take a great circle
    through a perpendicular direction.

    Args:
        d1, d2: ``(K, 3)`` unit directions.

    Returns:
        ``(segments (S, 2, 3) float64 unit vectors, owner (S,) int64)``: which pair each
        segment belongs to.
    """
    p = np.asarray(d1, np.float64).reshape(-1, 3)
    q = np.asarray(d2, np.float64).reshape(-1, 3)
    if p.shape != q.shape:
        raise ValueError(f"expected two (K, 3) arrays of one shape, got {p.shape} and {q.shape}")
    ang = np.arccos(np.clip(np.sum(p * q, axis=1), -1.0, 1.0))
    steps = np.clip(np.ceil(np.degrees(ang) / max_step_deg), 1, max_steps).astype(np.int64)
    # The unit tangent at p towards q: q's part perpendicular to p (any perpendicular if antipodal).
    u = q - np.sum(p * q, axis=1, keepdims=True) * p
    flat = np.linalg.norm(u, axis=1) < 1e-12
    if flat.any():
        pf = p[flat]
        alt = np.cross(pf, [0.0, 0.0, 1.0])
        small = np.linalg.norm(alt, axis=1) < 1e-9
        alt[small] = np.cross(pf[small], [1.0, 0.0, 0.0])
        u[flat] = alt
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    owner = np.repeat(np.arange(len(p)), steps)
    k = np.arange(int(steps.sum())) - np.repeat(np.cumsum(steps) - steps, steps)
    pts = []
    for j in (k, k + 1):
        t = (ang[owner] * j / steps[owner])[:, None]
        pts.append(np.cos(t) * p[owner] + np.sin(t) * u[owner])
    return np.stack(pts, axis=1), owner


def circle_segments(normal: np.ndarray, n: int = 96) -> np.ndarray:
    """A great circle (unit vectors) perpendicular to ``normal`` as ``(n, 2, 3)`` segments."""
    u = np.asarray(normal, np.float64)
    u = u / np.linalg.norm(u)
    e1 = np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    t = np.linspace(0.0, 2.0 * math.pi, n + 1)
    pts = np.cos(t)[:, None] * e1 + np.sin(t)[:, None] * e2
    return np.stack([pts[:-1], pts[1:]], axis=1)


def sphere_camera(layout: SphereLayout, fov: float = 0.9, view: str = "default") -> CameraPose:
    """The camera of a sphere view: ``"default"`` (oblique, from a little above the equator)
    or ``"front"`` (looking along +y with z up); the sphere sits left of centre, clear of
    the control panel (as :func:`sarr_viz.app.layout.camera_pose` places the Euler box)."""
    if view not in ("default", "front"):
        raise ValueError(f"unknown camera view {view!r}; choose default or front")
    direction = np.array([0.0, -1.0, 0.0]) if view == "front" else np.array([0.55, -1.0, 0.45])
    direction = direction / np.linalg.norm(direction)
    tan = math.tan(fov / 2)
    d = 2.4 * layout.radius / tan
    right = np.cross(-direction, np.array([0.0, 0.0, 1.0]))
    right = right / (np.linalg.norm(right) or 1.0)
    look = np.asarray(layout.center) + right * 0.3 * d * tan
    pos = look + direction * d
    return CameraPose(tuple(float(x) for x in pos), tuple(float(x) for x in look), (0.0, 0.0, 1.0))  # type: ignore[arg-type]
