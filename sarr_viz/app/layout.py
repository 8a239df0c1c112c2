"""Pure layout maths of the Euler-box view: where poses, glyphs, planes and the camera go.

Scene axis x is alpha, y is beta, z is gamma, in degrees scaled by
:data:`SCENE_UNITS_PER_DEG` (360 degrees = 3.6 scene units).  The T-LESS spaces show alpha
wrapped to ``[-180, 180)`` so that ``T = T1 ∪ T2`` is one contiguous sheet; SO(3) grids
show the grid's own ranges (alpha, gamma in ``[0, 360)``, beta in ``[-180, 180)``).

Nothing here touches viser: :class:`~sarr_viz.app.scene.EulerBoxView` draws what these
functions compute, and tests check them without a browser.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy.spatial.transform import Rotation

from ..grids import RotationGrid, make_grid
from ..sarr import symmetry_boundaries

__all__ = [
    "SCENE_UNITS_PER_DEG",
    "AXIS_NAMES",
    "AXIS_SYMBOLS",
    "GridLayout",
    "layout_grid",
    "display_angles",
    "display_low",
    "glyph_subset",
    "glyph_scale",
    "matrix_to_wxyz",
    "boundary_planes",
    "box",
    "AXIS_NAME_PADS",
    "planes_mesh",
    "pick_along_ray",
    "ticks",
    "shell_indices",
    "drawn_indices",
    "CameraPose",
    "camera_pose",
    "wrapped_segments",
]

SCENE_UNITS_PER_DEG = 0.01
AXIS_NAMES = ("alpha", "beta", "gamma")
AXIS_SYMBOLS = ("α", "β", "γ")
# Lower end of the displayed interval of each axis, per kind of space (degrees).
_DISPLAY_LOW = {"tless": (-180.0, -180.0, 0.0), "so3": (0.0, -180.0, 0.0)}


def _space_kind(space: str) -> str:
    return "tless" if space in ("T", "T1", "T2") else "so3"


def display_low(space: str) -> tuple[float, float, float]:
    """The lower end (degrees) of each displayed axis of ``space`` (:func:`display_angles` wraps to ``[low, low + 360)``)."""
    lo = _DISPLAY_LOW[_space_kind(space)]
    return (lo[0], lo[1], lo[2])


def display_angles(euler: np.ndarray, space: str) -> np.ndarray:
    """Euler angles (radians, ``(..., 3)``) -> displayed degrees, wrapped per axis.

    Alpha is wrapped to ``[-180, 180)`` on the T-LESS spaces and to ``[0, 360)`` on SO(3);
    beta to ``[-180, 180)``; gamma to ``[0, 360)``.
    """
    deg = np.degrees(np.asarray(euler, dtype=np.float64))
    if deg.shape[-1:] != (3,):
        raise ValueError(f"expected (..., 3) Euler angles, got shape {deg.shape}")
    low = np.asarray(_DISPLAY_LOW[_space_kind(space)])
    out = np.mod(deg - low, 360.0) + low
    # Values a hair below the upper end (float noise) belong at the lower end.
    out = np.where(out >= low + 360.0 - 1e-9, out - 360.0, out)
    return out


@dataclass(frozen=True)
class GridLayout:
    """A rotation grid placed in the Euler box.

    Attributes:
        grid: the rotations (``grid.euler`` radians, ``grid.matrices``).
        space: ``"T"``, ``"T1"``, ``"T2"`` or ``"so3"``.
        step: the grid step in degrees (gamma step on T-LESS spaces).
        angles_deg: ``(N, 3)`` displayed Euler angles in degrees.
        positions: ``(N, 3)`` float32 scene coordinates.
        lo, hi: ``(3,)`` smallest and largest displayed angle per axis (degrees).
        spacing: ``(3,)`` grid spacing per axis in degrees (0 on a flat axis).
        shapes: per block of the grid, its ``(n_alpha, n_beta, n_gamma)``.
    """

    grid: RotationGrid
    space: str
    step: float
    angles_deg: np.ndarray
    positions: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    spacing: np.ndarray
    shapes: tuple[tuple[int, int, int], ...] = field(default=())

    @property
    def flat(self) -> np.ndarray:
        return self.spacing == 0

    @property
    def center(self) -> np.ndarray:
        return (self.lo + self.hi) / 2 * SCENE_UNITS_PER_DEG

    @property
    def extent(self) -> float:
        """Largest side of the grid's box in scene units."""
        return float(np.max(self.hi - self.lo)) * SCENE_UNITS_PER_DEG

    @property
    def point_size(self) -> float:
        """Scene size of one point: a bit under the smallest grid spacing."""
        s = self.spacing[~self.flat]
        return float(0.7 * (s.min() if s.size else 5.0) * SCENE_UNITS_PER_DEG)

    def __len__(self) -> int:
        return len(self.grid)


def layout_grid(space: str, step: float | None = None) -> GridLayout:
    """Build and place the grid of a space (``T``, ``T1``, ``T2`` or ``so3``) at ``step`` deg."""
    grid = make_grid(space, step)
    if step is None:
        step = 5.0 if space in ("T", "T1", "T2") else 10.0
    angles = display_angles(grid.euler, space)
    lo = angles.min(axis=0)
    hi = angles.max(axis=0)
    spacing = np.zeros(3)
    shapes = []
    for _, axes in grid.blocks:
        shapes.append((len(axes[0]), len(axes[1]), len(axes[2])))
        for i, a in enumerate(axes):
            if len(a) > 1:
                d = float(np.degrees(np.min(np.diff(np.sort(a)))))
                spacing[i] = d if spacing[i] == 0 else min(spacing[i], d)
    positions = (angles * SCENE_UNITS_PER_DEG).astype(np.float32)
    return GridLayout(grid, space, float(step), angles, positions, lo, hi, spacing, tuple(shapes))


# --------------------------------------------------------------------------------------
# Glyphs


def _cuts_on_axis(planes: Sequence[tuple[int, float]], axis: int) -> list[float]:
    return sorted(v for a, v in planes if a == axis)


def _centred_rows(values: np.ndarray, spacing: float, n: int, cuts: Sequence[float], full_turn: bool) -> np.ndarray:
    """Positions (into ``values``) of every ``n``-th value, centred in each fold interval.

    The intervals run between the symmetry boundaries ``cuts`` (and the ends of the axis,
    half a spacing beyond its first and last value); in each, rows are ``n * spacing``
    apart with equal margins at both ends, so every boundary has a glyph row at the same
    distance on either side.  On an axis that spans a full turn a boundary at its lower
    end also closes the last interval (360 degrees further up).
    """
    order = np.argsort(values)
    v = values[order]
    gap = n * spacing
    inner = [c for c in cuts if v[0] - 1e-9 <= c <= v[-1] + 1e-9]
    edges = [v[0] - spacing / 2, *inner, v[-1] + spacing / 2]
    if full_turn and inner and abs(inner[0] - v[0]) < 1e-9:
        edges[-1] = inner[0] + 360.0
    picked: list[int] = []
    for lo_e, hi_e in zip(edges[:-1], edges[1:]):
        inside = np.flatnonzero((v >= lo_e - 1e-9) & (v < hi_e - 1e-9))
        if not len(inside):
            continue
        rows = max(1, int(math.floor((hi_e - lo_e) / gap + 1e-9)))
        margin = ((hi_e - lo_e) - (rows - 1) * gap) / 2
        for r in range(rows):
            target = lo_e + margin + r * gap
            k = inside[np.argmin(np.abs(v[inside] - target))]
            picked.append(int(k))
    return np.unique(order[np.asarray(picked, dtype=np.int64)])


def _face_rows(count: int, n: int, axis: int, flat: bool) -> np.ndarray:
    """Every ``n``-th of ``count`` values: centred on a flat sheet; on a solid grid from the
    faces the default camera sees (low alpha, low beta, high gamma)."""
    if count <= 1:
        return np.zeros(1, dtype=np.int64)
    if flat:
        first = (count - 1) % n // 2
    else:
        first = (count - 1) % n if axis == 2 else 0
    return np.arange(first, count, n, dtype=np.int64)


def glyph_subset(layout: GridLayout, sparsity: Sequence[int], planes: Sequence[tuple[int, float]] = ()) -> np.ndarray:
    """Indices of the grid points that carry a glyph: every ``sparsity[i]``-th value per axis.

    Along an axis with symmetry boundaries (``planes``, as from :func:`boundary_planes`),
    and on a flat sheet, the rows are centred in each fold interval so that each boundary
    has a row of glyphs on both sides at the same distance.  Other axes of a solid grid
    put glyph layers on the faces the default camera sees (low alpha, low beta, high
    gamma), so they poke out of them.

    Args:
        layout: the placed grid (structured: its blocks give the per-axis product shape).
        sparsity: ``(3,)`` positive integers for alpha, beta, gamma.
        planes: ``(axis, angle_deg)`` symmetry boundaries.

    Returns:
        ``(M,)`` int64 indices into the grid, in grid order.
    """
    sp = [max(1, int(s)) for s in sparsity]
    if len(sp) != 3:
        raise ValueError(f"sparsity needs 3 entries (alpha, beta, gamma), got {len(sp)}")
    grid = layout.grid
    if not grid.blocks:  # unstructured (random) grid: every n-th point
        return np.arange(0, len(grid), int(np.prod(sp)), dtype=np.int64)
    flat = bool(layout.flat.any())
    out = []
    for start, axes in grid.blocks:
        shape = tuple(len(a) for a in axes)
        idx = np.arange(int(np.prod(shape))).reshape(shape) + start
        rows = []
        for axis in range(3):
            cuts = _cuts_on_axis(planes, axis)
            shown = display_angles(np.stack([axes[axis]] * 3, axis=1), layout.space)[:, axis]
            if shape[axis] > 1 and (cuts or flat):
                full = bool(grid.periodic[axis]) and abs(shape[axis] * layout.spacing[axis] - 360.0) < 1e-6
                rows.append(_centred_rows(shown, float(layout.spacing[axis]), sp[axis], cuts, full))
            else:
                rows.append(_face_rows(shape[axis], sp[axis], axis, flat))
        out.append(idx[np.ix_(*rows)].ravel())
    return np.sort(np.concatenate(out)).astype(np.int64)


def glyph_scale(radius_model: float, layout: GridLayout, index: np.ndarray, fill: float = 0.8) -> float:
    """Scale factor that makes a mesh of bounding radius ``radius_model`` (mm) fit between glyphs.

    The glyph's bounding sphere gets the diameter ``fill`` times the smallest distance
    between neighbouring glyph rows (along any axis that is not flat), so rotated glyphs
    never overlap.

    Args:
        radius_model: the mesh's largest vertex distance from its origin (mm).
        layout: the placed grid.
        index: ``(M,)`` the glyph poses (from :func:`glyph_subset`).
        fill: fraction of the gap the glyph's diameter takes.

    Returns:
        Scene units per mm.
    """
    if radius_model <= 0 or not math.isfinite(radius_model):
        raise ValueError(f"mesh radius must be positive, got {radius_model}")
    gaps = []
    ang = layout.angles_deg[np.asarray(index, dtype=np.int64)]
    for i in range(3):
        if layout.flat[i]:
            continue
        vals = np.unique(np.round(ang[:, i], 6))
        if len(vals) > 1:
            gaps.append(float(np.min(np.diff(vals))))
    gap_deg = min(gaps) if gaps else 20.0
    return float(fill * gap_deg * SCENE_UNITS_PER_DEG / (2.0 * radius_model))


def matrix_to_wxyz(R: np.ndarray) -> np.ndarray:
    """``(..., 3, 3)`` rotations -> ``(..., 4)`` unit quaternions, scalar first (viser's wxyz)."""
    R = np.asarray(R, dtype=np.float64)
    if R.shape[-2:] != (3, 3):
        raise ValueError(f"expected (..., 3, 3) rotations, got shape {R.shape}")
    flat = R.reshape(-1, 3, 3)
    q = Rotation.from_matrix(flat).as_quat(scalar_first=True)
    return q.reshape(*R.shape[:-2], 4)


# --------------------------------------------------------------------------------------
# Symmetry boundaries, the box, picking


def boundary_planes(kappa: Sequence[float], layout: GridLayout) -> list[tuple[int, float]]:
    """Symmetry boundaries inside the grid's box as ``(axis, angle_deg)`` planes.

    A finite ``kappa_i > 1`` folds axis ``i`` into ``[0, 360/kappa_i)``: the planes at the
    multiples of ``360/kappa_i`` are where the canonic angle jumps.  The y-fold of the
    ``(1, 2, k)`` classes adds alpha = 0 and 180 degrees.  Planes perpendicular to a flat
    axis (the data lie in them) are left out.
    """
    bounds = symmetry_boundaries(kappa, layout.lo, layout.hi)
    return [(axis, v) for axis in range(3) if not layout.flat[axis] for v in bounds[axis]]


def box(layout: GridLayout, pad_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """The drawn box around the grid in degrees: ``(lo, hi)``, ``(3,)`` each, padded by
    ``pad_deg`` (three times that across a flat axis, so a sheet gets some depth)."""
    lo = layout.lo.astype(np.float64).copy()
    hi = layout.hi.astype(np.float64).copy()
    for i in range(3):
        p = 3 * pad_deg if layout.flat[i] else pad_deg
        lo[i] -= p
        hi[i] += p
    return lo, hi


# An axis's name sits this many box pads (:func:`box_pad`) beyond the axis's end; the front
# view frames the names too (the alpha name ran under the panel's edge, issue 21.4).
AXIS_NAME_PADS = 5.0


def box_pad(layout: GridLayout) -> float:
    """Half the largest grid spacing (degrees): the margin drawn around the grid."""
    return float(np.max(layout.spacing)) / 2 or 5.0


def planes_mesh(planes: Sequence[tuple[int, float]], layout: GridLayout) -> tuple[np.ndarray, np.ndarray]:
    """One quad (two triangles) per plane spanning the grid's box: ``(V, 3)``, ``(F, 3)``."""
    lo, hi = box(layout, box_pad(layout))
    verts: list[np.ndarray] = []
    faces: list[tuple[int, int, int]] = []
    for axis, value in planes:
        u, v = [a for a in range(3) if a != axis]
        b = len(verts)
        for cu, cv in ((lo[u], lo[v]), (hi[u], lo[v]), (hi[u], hi[v]), (lo[u], hi[v])):
            p = np.zeros(3)
            p[axis], p[u], p[v] = value, cu, cv
            verts.append(p)
        faces += [(b, b + 1, b + 2), (b, b + 2, b + 3)]
    if not verts:
        return np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint32)
    return (np.asarray(verts) * SCENE_UNITS_PER_DEG).astype(np.float32), np.asarray(faces, np.uint32)


def pick_along_ray(
    origin: Sequence[float], direction: Sequence[float], positions: np.ndarray, radius: float
) -> int | None:
    """The point nearest the viewer among those within ``radius`` of a ray.

    Args:
        origin, direction: the click ray in scene coordinates (direction need not be unit).
        positions: ``(N, 3)`` points.
        radius: pick tolerance in scene units.

    Returns:
        The index of the front-most point whose distance to the ray is below ``radius``, or
        None when the ray passes no point.
    """
    P = np.asarray(positions, dtype=np.float32)
    if P.ndim != 2 or P.shape[1] != 3:
        raise ValueError(f"expected (N, 3) positions, got shape {P.shape}")
    o = np.asarray(origin, dtype=np.float32)
    d = np.asarray(direction, dtype=np.float32)
    n = float(np.linalg.norm(d))
    if n == 0 or len(P) == 0:
        return None
    d = d / n
    rel = P - o
    t = rel @ d
    dist2 = np.einsum("ij,ij->i", rel, rel) - t * t
    ok = (dist2 < radius * radius) & (t > 0)
    if not ok.any():
        return None
    cand = np.flatnonzero(ok)
    return int(cand[np.argmin(t[cand])])


def ticks(lo: float, hi: float) -> list[float]:
    """Tick angles (degrees) along an axis from ``lo`` to ``hi``: every 45 or 90 degrees."""
    step = 45.0 if hi - lo <= 200 else 90.0
    first = math.ceil((lo - 1e-9) / step) * step
    n = int(math.floor((hi + 1e-9 - first) / step)) + 1
    return [first + i * step for i in range(max(n, 0))]


# --------------------------------------------------------------------------------------
# What the browser draws


def shell_indices(layout: GridLayout) -> np.ndarray:
    """Indices of the poses on the faces of the Euler box (the ones a viewer sees).

    Per block of a structured grid, the first and last value along each axis that has
    more than one value; a flat or unstructured grid is all surface (every index).

    Returns:
        ``(M,)`` int64 indices into the grid, in grid order.
    """
    grid = layout.grid
    if not grid.blocks or bool(layout.flat.any()):
        return np.arange(len(grid), dtype=np.int64)
    out = []
    for start, axes in grid.blocks:
        shape = tuple(len(a) for a in axes)
        on_face = np.zeros(shape, dtype=bool)
        for axis, n in enumerate(shape):
            if n > 1:
                sl: list[slice | int] = [slice(None)] * 3
                sl[axis] = 0
                on_face[tuple(sl)] = True
                sl[axis] = n - 1
                on_face[tuple(sl)] = True
        out.append(np.flatnonzero(on_face.ravel()) + start)
    return np.concatenate(out).astype(np.int64)


def drawn_indices(layout: GridLayout, budget: int) -> np.ndarray:
    """The poses sent to the browser: all of them when the grid fits the point budget,
    else the faces of the box (:func:`shell_indices`), thinned by a stride if even those
    exceed it.

    Args:
        layout: the placed grid.
        budget: largest number of points to send (>= 1).

    Returns:
        ``(M,)`` int64 indices into the grid, increasing, ``M <= max(budget, 1)``.
    """
    n = len(layout)
    if n <= budget:
        return np.arange(n, dtype=np.int64)
    shell = shell_indices(layout)
    if len(shell) <= budget:
        return shell
    stride = int(math.ceil(len(shell) / max(int(budget), 1)))
    return shell[::stride]


# --------------------------------------------------------------------------------------
# The camera


@dataclass(frozen=True)
class CameraPose:
    """Where the camera is: ``position`` and ``look_at`` in scene units, ``up`` a direction."""

    position: tuple[float, float, float]
    look_at: tuple[float, float, float]
    up: tuple[float, float, float]


def camera_pose(layout: GridLayout, fov: float = 0.9, view: str = "default") -> CameraPose:
    """The camera for a view of the Euler box.

    Args:
        layout: the placed grid.
        fov: the client's vertical field of view (radians).
        view: ``"default"`` (a sheet face on from a little above; a solid box from low
            alpha, low beta, high gamma, so the three axis lines lie on its silhouette)
            or ``"front"`` (the flat alpha-gamma view of the paper's Fig. 2: looking
            along +beta, alpha to the right, gamma up).

    Returns:
        :class:`CameraPose`; the grid sits left of centre, clear of the control panel.
    """
    if view not in ("default", "front"):
        raise ValueError(f"unknown camera view {view!r}; choose default or front")
    c = layout.center
    half = (layout.hi - layout.lo) / 2 * SCENE_UNITS_PER_DEG
    tan = math.tan(fov / 2)
    if view == "front":
        name = AXIS_NAME_PADS * box_pad(layout) * SCENE_UNITS_PER_DEG  # the gamma name above, the alpha name right
        d = 1.25 * max(half[2] + name, 0.62 * (half[0] + name)) / tan + half[1]
        direction = np.array([0.0, -1.0, 0.0])
    elif layout.flat[1]:
        d = 1.4 * max(half[2], 0.6 * half[0] + 0.5) / tan
        direction = np.array([0.18, -1.0, 0.22])
    else:
        d = 1.7 * float(np.linalg.norm(half)) / tan
        direction = np.array([-0.8, -1.1, 0.75])
    direction = direction / np.linalg.norm(direction)
    right = np.cross(-direction, np.array([0.0, 0.0, 1.0]))
    right = right / (np.linalg.norm(right) or 1.0)
    look = c + right * 0.3 * d * tan
    pos = look + direction * d
    return CameraPose(tuple(float(x) for x in pos), tuple(float(x) for x in look), (0.0, 0.0, 1.0))  # type: ignore[arg-type]


def wrapped_segments(start_deg: np.ndarray, end_deg: np.ndarray, low: Sequence[float], period: float = 360.0) -> tuple[np.ndarray, np.ndarray]:
    """Segments from each start to its end the shortest way on the torus of angles.

    Each axis is periodic (``[low, low + period)``); a pair farther apart than half a period
    on some axis is joined across that edge of the box instead of across the whole box: the
    path leaves at one edge and comes back at the opposite one (one piece more per edge crossed).

    Args:
        start_deg, end_deg: ``(K, 3)`` displayed angles in degrees (inside the box).
        low: ``(3,)`` the lower end of each axis.
        period: the period of every axis (degrees).

    Returns:
        ``(segments (S, 2, 3) degrees, owner (S,))``: the pieces and the pair each belongs to
        (``S`` = ``K`` where nothing wraps, at most ``4 K``).
    """
    a = np.asarray(start_deg, np.float64).reshape(-1, 3)
    b = np.asarray(end_deg, np.float64).reshape(-1, 3)
    lo = np.asarray(low, np.float64)
    delta = np.mod(b - a + period / 2, period) - period / 2  # the shortest change per axis
    with np.errstate(divide="ignore", invalid="ignore"):
        edge = np.where(delta > 0, lo + period, lo)  # the edge each axis heads to
        t = np.where(np.abs(delta) > 1e-12, (edge - a) / delta, np.inf)
    t = np.where((t > 0) & (t < 1), t, np.nan)
    ts = np.sort(np.concatenate([np.zeros((len(a), 1)), t, np.ones((len(a), 1))], axis=1), axis=1)  # nan last
    t0, t1 = ts[:, :-1], ts[:, 1:]
    keep = np.isfinite(t0) & np.isfinite(t1) & (t1 - t0 > 1e-12)
    owner, piece = np.nonzero(keep)
    p0 = a[owner] + t0[owner, piece, None] * delta[owner]
    p1 = a[owner] + t1[owner, piece, None] * delta[owner]
    mid = 0.5 * (p0 + p1)
    shift = np.mod(mid - lo, period) + lo - mid  # brings the piece into the box
    return np.stack([p0 + shift, p1 + shift], axis=1), owner
