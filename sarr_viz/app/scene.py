"""The explorer's 3D scene: the rotation grid as points in Euler-angle space, glyphs, planes.

Layout: scene axis x is alpha, y is beta, z is gamma, in degrees scaled by
:data:`SCENE_UNITS_PER_DEG` (360 degrees = 3.6 scene units).  The T-LESS spaces show alpha
wrapped to ``[-180, 180)`` so that ``T = T1 ∪ T2`` is one contiguous sheet; SO(3) grids show
the grid's own ranges (alpha, gamma in ``[0, 360)``, beta in ``[-180, 180)``).

The pure functions here (layout, glyph subsets, boundary planes, ray picking) are used by
:class:`GridView`, which owns the viser scene nodes of one client.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Literal, Sequence

import numpy as np

from ..colors import BOUNDARY_COLOR, CANONIC_COLOR, GT_COLOR, PRED_COLOR
from ..grids import RotationGrid, make_grid
from ..sarr import symmetry_boundaries

__all__ = [
    "SCENE_UNITS_PER_DEG",
    "AXIS_NAMES",
    "GridLayout",
    "layout_grid",
    "display_angles",
    "glyph_subset",
    "glyph_scale",
    "matrix_to_wxyz",
    "boundary_planes",
    "planes_mesh",
    "pick_along_ray",
    "GridView",
]

SCENE_UNITS_PER_DEG = 0.01
AXIS_NAMES = ("alpha", "beta", "gamma")
AXIS_SYMBOLS = ("α", "β", "γ")
AXIS_COLORS = ((220, 50, 50), (40, 160, 60), (50, 90, 220))
# Lower end of the displayed interval of each axis, per kind of space (degrees).
_DISPLAY_LOW = {"tless": (-180.0, -180.0, 0.0), "so3": (0.0, -180.0, 0.0)}
NEUTRAL_GLYPH = (205, 205, 215)
VIOLATION_COLOR = (230, 20, 60)
SELECT_COLOR = (255, 215, 0)


def _space_kind(space: str) -> str:
    return "tless" if space in ("T", "T1", "T2") else "so3"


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
    """A rotation grid placed in the scene.

    Attributes:
        grid: the rotations (``grid.euler`` radians, ``grid.matrices``).
        space: ``"T"``, ``"T1"``, ``"T2"`` or ``"so3"``.
        step: the grid step in degrees (gamma step on T-LESS spaces).
        angles_deg: ``(N, 3)`` displayed Euler angles in degrees.
        positions: ``(N, 3)`` float32 scene coordinates.
        lo, hi: ``(3,)`` smallest and largest displayed angle per axis (degrees).
        spacing: ``(3,)`` grid spacing per axis in degrees (0 on a flat axis).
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
        shapes.append(tuple(len(a) for a in axes))
        for i, a in enumerate(axes):
            if len(a) > 1:
                d = float(np.degrees(np.min(np.diff(np.sort(a)))))
                spacing[i] = d if spacing[i] == 0 else min(spacing[i], d)
    positions = (angles * SCENE_UNITS_PER_DEG).astype(np.float32)
    return GridLayout(grid, space, float(step), angles, positions, lo, hi, spacing, tuple(shapes))


def glyph_subset(layout: GridLayout, sparsity: Sequence[int]) -> np.ndarray:
    """Indices of the grid points that carry a glyph: every ``sparsity[i]``-th value per axis.

    Args:
        layout: the placed grid (structured: its blocks give the per-axis product shape).
        sparsity: ``(3,)`` positive integers for alpha, beta, gamma.

    Returns:
        ``(M,)`` int64 indices into the grid, in grid order.
    """
    sp = [max(1, int(s)) for s in sparsity]
    if len(sp) != 3:
        raise ValueError(f"sparsity needs 3 entries (alpha, beta, gamma), got {len(sp)}")
    grid = layout.grid
    if not grid.blocks:  # unstructured (random) grid: every n-th point
        return np.arange(0, len(grid), int(np.prod(sp)), dtype=np.int64)
    out = []
    flat = bool(layout.flat.any())
    for start, axes in grid.blocks:
        shape = tuple(len(a) for a in axes)
        idx = np.arange(int(np.prod(shape))).reshape(shape) + start
        sl = []
        for axis, (n, s) in enumerate(zip(shape, sp)):
            if n <= 1:
                first = 0
            elif flat:
                first = (n - 1) % s // 2  # centred: a sheet shows every glyph anyway
            else:
                # A solid grid hides inner glyphs: put glyph layers on the faces the default
                # camera sees (low alpha, low beta, high gamma), so they poke out of them.
                first = (n - 1) % s if axis == 2 else 0
            sl.append(slice(first, None, s))
        out.append(idx[tuple(sl)].ravel())
    return np.concatenate(out).astype(np.int64)


def glyph_scale(radius_model: float, layout: GridLayout, sparsity: Sequence[int], fill: float = 0.8) -> float:
    """Scale factor that makes a mesh of bounding radius ``radius_model`` fit between glyphs.

    The glyph's bounding sphere gets the diameter ``fill`` times the smallest spacing of
    neighbouring glyphs, so rotated glyphs never overlap.
    """
    gaps = [layout.spacing[i] * max(1, int(sparsity[i])) for i in range(3) if not layout.flat[i]]
    gap_deg = min(gaps) if gaps else 20.0
    if radius_model <= 0 or not math.isfinite(radius_model):
        raise ValueError(f"mesh radius must be positive, got {radius_model}")
    return float(fill * gap_deg * SCENE_UNITS_PER_DEG / (2.0 * radius_model))


def matrix_to_wxyz(R: np.ndarray) -> np.ndarray:
    """``(..., 3, 3)`` rotations -> ``(..., 4)`` unit quaternions, scalar first (viser's wxyz)."""
    from scipy.spatial.transform import Rotation

    R = np.asarray(R, dtype=np.float64)
    if R.shape[-2:] != (3, 3):
        raise ValueError(f"expected (..., 3, 3) rotations, got shape {R.shape}")
    flat = R.reshape(-1, 3, 3)
    q = Rotation.from_matrix(flat).as_quat(scalar_first=True)
    return q.reshape(*R.shape[:-2], 4)


def boundary_planes(kappa: Sequence[float], layout: GridLayout) -> list[tuple[int, float]]:
    """Symmetry boundaries inside the grid's box as ``(axis, angle_deg)`` planes.

    A finite ``kappa_i > 1`` folds axis ``i`` into ``[0, 360/kappa_i)``: the planes at the
    multiples of ``360/kappa_i`` are where the canonic angle jumps.  The y-fold of the
    ``(1, 2, k)`` classes adds alpha = 0 and 180 degrees.  Planes perpendicular to a flat
    axis (the data lie in them) are left out.
    """
    bounds = symmetry_boundaries(kappa, layout.lo, layout.hi)
    return [(axis, v) for axis in range(3) if not layout.flat[axis] for v in bounds[axis]]


def _box(layout: GridLayout, pad_deg: float) -> tuple[np.ndarray, np.ndarray]:
    lo = layout.lo.astype(np.float64).copy()
    hi = layout.hi.astype(np.float64).copy()
    for i in range(3):
        if layout.flat[i]:
            lo[i] -= 3 * pad_deg
            hi[i] += 3 * pad_deg
        else:
            lo[i] -= pad_deg
            hi[i] += pad_deg
    return lo, hi


def planes_mesh(planes: Sequence[tuple[int, float]], layout: GridLayout) -> tuple[np.ndarray, np.ndarray]:
    """One quad (two triangles) per plane spanning the grid's box: ``(V, 3)``, ``(F, 3)``."""
    pad = float(np.max(layout.spacing)) / 2 or 5.0
    lo, hi = _box(layout, pad)
    verts, faces = [], []
    for axis, value in planes:
        u, v = [a for a in range(3) if a != axis]
        corners = []
        for cu, cv in ((lo[u], lo[v]), (hi[u], lo[v]), (hi[u], hi[v]), (lo[u], hi[v])):
            p = np.zeros(3)
            p[axis], p[u], p[v] = value, cu, cv
            corners.append(p)
        b = len(verts)
        verts += corners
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


def _ticks(lo: float, hi: float) -> list[float]:
    span = hi - lo
    step = 45.0 if span <= 200 else 90.0
    first = math.ceil((lo - 1e-9) / step) * step
    out = []
    v = first
    while v <= hi + 1e-9:
        out.append(v)
        v += step
    return out


class GridView:
    """The scene nodes of one client (or of the shared scene in headless use).

    All methods must be called with the owning session's lock held.
    """

    ROOT = "/sarr"

    def __init__(self, scene: Any) -> None:
        self.scene = scene
        self.layout: GridLayout | None = None
        self.points: Any = None
        self.glyphs: Any = None
        self.glyph_axes: Any = None
        self.glyph_index = np.zeros(0, np.int64)
        self.glyph_radius = 0.0
        self.boundaries: list[Any] = []
        self.axes: list[Any] = []
        self.selection: list[Any] = []
        self.prediction_nodes: list[Any] = []
        self.visible = {"points": True, "glyphs": True, "axes": True, "boundaries": True, "glyph_axes": False}

    # -- the grid ------------------------------------------------------------------------
    def show_grid(self, layout: GridLayout, rgb: np.ndarray) -> None:
        """(Re)create the point cloud: float32 positions, one colour per point."""
        self.layout = layout
        if self.points is not None:
            self.points.remove()
        self.points = self.scene.add_point_cloud(
            f"{self.ROOT}/grid/points",
            layout.positions,
            np.ascontiguousarray(rgb, dtype=np.uint8),
            point_size=layout.point_size,
            point_shape="circle",
            precision="float32",
            point_shading="flat",
            visible=self.visible["points"],
        )
        self.show_axes(layout)

    def set_colors(self, rgb: np.ndarray) -> None:
        """Send only the colours of the existing point cloud (positions stay on the client)."""
        if self.points is None:
            raise RuntimeError("no grid shown yet")
        self.points.colors = rgb

    # -- glyphs --------------------------------------------------------------------------
    def show_glyphs(
        self,
        vertices: np.ndarray,
        faces: np.ndarray,
        index: np.ndarray,
        wxyz: np.ndarray,
        scale: float,
        colors: np.ndarray,
        on_click: Callable[[Any], None] | None,
    ) -> None:
        """One batched mesh: the glyph at the grid points ``index``, rotated by ``wxyz``."""
        assert self.layout is not None
        for h in (self.glyphs, self.glyph_axes):
            if h is not None:
                h.remove()
        self.glyph_index = np.asarray(index, np.int64)
        self.glyph_radius = float(scale * np.max(np.linalg.norm(vertices, axis=1))) if len(vertices) else 0.0
        pos = self.glyph_positions()
        self.glyphs = self.scene.add_batched_meshes_simple(
            f"{self.ROOT}/glyphs/mesh",
            np.asarray(vertices, np.float32) * np.float32(scale),
            np.asarray(faces, np.uint32),
            np.asarray(wxyz, np.float32),
            pos,
            batched_colors=np.asarray(colors, np.uint8),
            lod="off",
            cast_shadow=False,
            receive_shadow=False,
            visible=self.visible["glyphs"],
        )
        if on_click is not None:
            self.glyphs.on_click(on_click)
        self.glyph_axes = self.scene.add_batched_axes(
            f"{self.ROOT}/glyphs/axes",
            np.asarray(wxyz, np.float32),
            pos,
            axes_length=max(self.glyph_radius, 1e-3),
            axes_radius=max(self.glyph_radius, 1e-3) * 0.06,
            visible=self.visible["glyph_axes"],
        )

    def glyph_positions(self) -> np.ndarray:
        """Where the glyphs sit: at their grid points; on a flat sheet (``T``: beta = 0)
        just in front of it (towards -beta, where the camera is) so the points do not
        cut them in half."""
        assert self.layout is not None
        return self.lift(self.layout.positions[self.glyph_index])

    def lift(self, positions: np.ndarray) -> np.ndarray:
        """Scene points moved like the glyphs: in front of a flat sheet (a copy)."""
        assert self.layout is not None
        pos = np.array(positions, dtype=np.float32, copy=True)
        for axis in np.flatnonzero(self.layout.flat):
            pos[..., axis] -= np.float32(1.1 * self.glyph_radius)
        return pos

    def set_glyph_poses(self, wxyz: np.ndarray) -> None:
        if self.glyphs is not None:
            self.glyphs.batched_wxyzs = np.asarray(wxyz, np.float32)
            self.glyph_axes.batched_wxyzs = np.asarray(wxyz, np.float32)

    def set_glyph_colors(self, colors: np.ndarray) -> None:
        if self.glyphs is not None:
            self.glyphs.batched_colors = np.asarray(colors, np.uint8)

    # -- boundaries and axes -----------------------------------------------------------------
    def show_boundaries(self, planes: Sequence[tuple[int, float]]) -> None:
        """Translucent quads at the symmetry boundaries, with a label naming each."""
        assert self.layout is not None
        for h in self.boundaries:
            h.remove()
        self.boundaries = []
        if not planes:
            return
        V, F = planes_mesh(planes, self.layout)
        vis = self.visible["boundaries"]
        self.boundaries.append(
            self.scene.add_mesh_simple(
                f"{self.ROOT}/boundaries/planes",
                V,
                F,
                color=BOUNDARY_COLOR,
                opacity=0.18,
                side="double",
                cast_shadow=False,
                receive_shadow=False,
                visible=vis,
            )
        )
        # Outline each quad so planes seen edge-on still show.
        segs = []
        for q in range(len(planes)):
            c = V[4 * q : 4 * q + 4]
            segs += [(c[i], c[(i + 1) % 4]) for i in range(4)]
        self.boundaries.append(
            self.scene.add_line_segments(
                f"{self.ROOT}/boundaries/edges",
                np.asarray(segs, np.float32),
                BOUNDARY_COLOR,
                thickness=2.0,
                thickness_units="screen",
                visible=vis,
            )
        )
        for q, (axis, value) in enumerate(planes):
            if not self.layout.lo[axis] + 1e-6 < value < self.layout.hi[axis] - 1e-6:
                continue  # a plane on the grid's edge: the axis ticks already say where
            top = V[4 * q + 1]  # the (high, low) corner: front right, clear of the tick labels
            self.boundaries.append(
                self.scene.add_label(
                    f"{self.ROOT}/boundaries/label_{q}",
                    f"{AXIS_SYMBOLS[axis]} = {value:g}°",
                    position=tuple(float(x) for x in top),
                    font_screen_scale=0.8,
                    anchor="bottom-left",
                    visible=vis,
                )
            )

    def show_axes(self, layout: GridLayout) -> None:
        """Axis lines along the grid's lower edges, tick labels in degrees, back-face grid lines."""
        for h in self.axes:
            h.remove()
        self.axes = []
        pad = float(np.max(layout.spacing)) / 2 or 5.0
        lo, hi = _box(layout, pad)
        s = SCENE_UNITS_PER_DEG
        vis = self.visible["axes"]
        origin = lo.copy()
        for i in range(3):
            if layout.flat[i]:
                origin[i] = float(layout.lo[i])
        for i in range(3):
            if layout.flat[i]:
                p = origin.copy()
                p[i] = layout.lo[i]
                continue
            a, b = origin.copy(), origin.copy()
            b[i] = hi[i]
            self.axes.append(
                self.scene.add_line_segments(
                    f"{self.ROOT}/axes/{AXIS_NAMES[i]}",
                    (np.asarray([[a, b]]) * s).astype(np.float32),
                    AXIS_COLORS[i],
                    thickness=3.0,
                    thickness_units="screen",
                    visible=vis,
                )
            )
            for t in _ticks(layout.lo[i], layout.hi[i]):
                p = origin.copy()
                p[i] = t
                self.axes.append(
                    self.scene.add_label(
                        f"{self.ROOT}/axes/{AXIS_NAMES[i]}_tick_{t:g}",
                        f"{t:g}°",
                        position=tuple(float(x) * s for x in p),
                        font_screen_scale=0.75,
                        # Different anchors keep the three axes' labels apart at the corner.
                        anchor=("top-center", "top-right", "center-right")[i],
                        visible=vis,
                    )
                )
            p = origin.copy()
            p[i] = hi[i] + 5 * pad
            self.axes.append(
                self.scene.add_label(
                    f"{self.ROOT}/axes/{AXIS_NAMES[i]}_name",
                    f"{AXIS_SYMBOLS[i]} {AXIS_NAMES[i]} (deg)",
                    position=tuple(float(x) * s for x in p),
                    font_screen_scale=1.0,
                    anchor="center-center",
                    visible=vis,
                )
            )
        flat = [AXIS_SYMBOLS[i] + f" = {layout.lo[i]:g}°" for i in range(3) if layout.flat[i]]
        if flat:
            p = origin.copy()
            self.axes.append(
                self.scene.add_label(
                    f"{self.ROOT}/axes/flat",
                    ", ".join(flat) + f"  ({layout.space})",
                    position=tuple(float(x) * s for x in (p + np.array([0, 0, -6 * pad]))),
                    font_screen_scale=0.8,
                    anchor="top-left",
                    visible=vis,
                )
            )
        # Light grid lines on the faces behind the data, at the tick angles.
        segs = []
        free = [i for i in range(3) if not layout.flat[i]]
        for i in free:
            for j in free:
                if j == i:
                    continue
                k = 3 - i - j
                # The faces away from the default camera (which looks from low alpha,
                # low beta, high gamma), so the lines never cross the data.
                if layout.flat[k]:
                    plane_k = float(layout.lo[k]) + 4 * pad
                else:
                    plane_k = lo[k] if k == 2 else hi[k]
                for t in _ticks(layout.lo[j], layout.hi[j]):
                    a = np.zeros(3)
                    a[j], a[k], a[i] = t, plane_k, lo[i]
                    b = a.copy()
                    b[i] = hi[i]
                    segs.append((a, b))
        if segs:
            self.axes.append(
                self.scene.add_line_segments(
                    f"{self.ROOT}/axes/gridlines",
                    (np.asarray(segs) * s).astype(np.float32),
                    (190, 190, 200),
                    thickness=1.0,
                    thickness_units="screen",
                    visible=vis,
                )
            )

    # -- selection -----------------------------------------------------------------------
    def show_selection(
        self,
        position: np.ndarray,
        canonic_position: np.ndarray | None,
        vertices: np.ndarray,
        faces: np.ndarray,
        R_raw: np.ndarray,
        R_canonic: np.ndarray,
    ) -> None:
        """Mark the selected grid point (and its canonic twin) and show both poses large,
        side by side, to the left of the grid (the control panel covers the right)."""
        assert self.layout is not None
        self.clear_selection()
        lay = self.layout
        position = self.lift(position)
        if canonic_position is not None:
            canonic_position = self.lift(canonic_position)
        # A translucent ball around the glyph (or point): visible through and around it.
        marker = max(self.glyph_radius * 1.25, lay.point_size * 2.0, 0.04)
        for name, where, color in (("marker", position, SELECT_COLOR), ("canonic_marker", canonic_position, CANONIC_COLOR)):
            if where is None:
                continue
            self.selection.append(
                self.scene.add_icosphere(
                    f"{self.ROOT}/selection/{name}",
                    radius=marker,
                    color=color,
                    opacity=0.45,
                    position=tuple(float(x) for x in where),
                    cast_shadow=False,
                    receive_shadow=False,
                )
            )
        if canonic_position is not None:
            self.selection.append(
                self.scene.add_line_segments(
                    f"{self.ROOT}/selection/fold",
                    np.asarray([[position, canonic_position]], np.float32),
                    CANONIC_COLOR,
                    thickness=2.0,
                    thickness_units="screen",
                )
            )
        # Left of the grid: the control panel covers the right of the view.
        size = 0.22 * max(lay.extent, 1.0)
        x = lay.lo[0] * SCENE_UNITS_PER_DEG - 1.1 * size
        zc = lay.center[2] + 0.8 * size
        yc = lay.center[1]
        for name, R, color, dz in (("raw", R_raw, SELECT_COLOR, +0.6 * size), ("canonic", R_canonic, CANONIC_COLOR, -0.6 * size)):
            text = "selected pose" if name == "raw" else "canonic pose"
            self.selection += self._posed_mesh(
                f"{self.ROOT}/selection/{name}", vertices, faces, R, (x, yc, zc + dz), size, color,
                text, (x, yc, zc + dz + 0.6 * size), "bottom-center",
            )

    def _posed_mesh(
        self,
        name: str,
        vertices: np.ndarray,
        faces: np.ndarray,
        R: np.ndarray,
        position: tuple[float, float, float],
        size: float,
        color: tuple[int, int, int],
        text: str,
        text_position: tuple[float, float, float],
        anchor: str,
        opacity: float | None = None,
    ) -> list[Any]:
        """A mesh scaled to ``size`` (scene units), its axes and a label, all at pose ``R``."""
        r = float(np.max(np.linalg.norm(vertices, axis=1))) or 1.0
        q = tuple(float(x) for x in matrix_to_wxyz(R))
        return [
            self.scene.add_mesh_simple(
                f"{name}_mesh",
                np.asarray(vertices, np.float32) * np.float32(size / (2 * r)),
                np.asarray(faces, np.uint32),
                color=color,
                opacity=opacity,
                wxyz=q,
                position=position,
                cast_shadow=False,
                receive_shadow=False,
            ),
            self.scene.add_frame(f"{name}_axes", axes_length=size * 0.7, axes_radius=size * 0.02, wxyz=q, position=position),
            self.scene.add_label(f"{name}_label", text, position=text_position, anchor=anchor),  # type: ignore[arg-type]
        ]

    def clear_selection(self) -> None:
        for h in self.selection:
            h.remove()
        self.selection = []

    # -- predictions overlay -------------------------------------------------------------
    def show_prediction(
        self,
        vertices: np.ndarray,
        faces: np.ndarray,
        poses: Sequence[tuple[str, np.ndarray, tuple[int, int, int]]],
        anchor: np.ndarray,
        size: float,
    ) -> None:
        """Meshes with axes for one instance (GT green, canonic GT, prediction blue),
        placed side by side at ``anchor`` (scene units)."""
        self.clear_prediction()
        for n, (name, R, color) in enumerate(poses):
            pos = (float(anchor[0]), float(anchor[1]), float(anchor[2] - n * 1.3 * size))
            slug = name.lower().replace(" ", "_")
            self.prediction_nodes += self._posed_mesh(
                f"{self.ROOT}/prediction/{slug}", vertices, faces, R, pos, size, color,
                name, (pos[0] - 0.7 * size, pos[1], pos[2]), "center-right", opacity=0.9,
            )

    def show_prediction_cloud(self, gt_pos: np.ndarray, pred_pos: np.ndarray, ok: np.ndarray) -> None:
        """All instances as points in Euler space (GT green, prediction blue) joined by lines."""
        for h in getattr(self, "_pred_cloud", []):
            h.remove()
        self._pred_cloud = []
        if len(gt_pos) == 0:
            return
        assert self.layout is not None
        # Instances spread over all of SO(3), in front of a T sheet too: small fixed dots.
        ps = 0.025
        self._pred_cloud = [
            self.scene.add_point_cloud(
                f"{self.ROOT}/prediction/all_gt", np.asarray(gt_pos, np.float32), GT_COLOR,
                point_size=ps, precision="float32", point_shape="circle",
            ),
            self.scene.add_point_cloud(
                f"{self.ROOT}/prediction/all_pred", np.asarray(pred_pos[ok], np.float32), PRED_COLOR,
                point_size=ps, precision="float32", point_shape="circle",
            ),
        ]
        if ok.any():
            seg = np.stack([gt_pos[ok], pred_pos[ok]], axis=1).astype(np.float32)
            self._pred_cloud.append(
                self.scene.add_line_segments(
                    f"{self.ROOT}/prediction/all_lines", seg, (175, 175, 190),
                    thickness=1.0, thickness_units="screen",
                )
            )

    def clear_prediction(self) -> None:
        for h in self.prediction_nodes:
            h.remove()
        self.prediction_nodes = []

    def clear_prediction_cloud(self) -> None:
        self.show_prediction_cloud(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, bool))

    # -- visibility ----------------------------------------------------------------------
    def set_visible(self, part: Literal["points", "glyphs", "axes", "boundaries", "glyph_axes"], on: bool) -> None:
        self.visible[part] = bool(on)
        handles = {
            "points": [self.points],
            "glyphs": [self.glyphs],
            "glyph_axes": [self.glyph_axes],
            "axes": self.axes,
            "boundaries": self.boundaries,
        }[part]
        for h in handles:
            if h is not None:
                h.visible = bool(on)
