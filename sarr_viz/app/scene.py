"""The explorer's 3D scene: views that draw rotation grids with viser.

A *view* places poses somewhere in the scene and owns the viser nodes that show them.
:class:`PoseView` is what a session needs from a view, so views can stand in for each
other; :class:`ViewNodes` holds what every view shares (the point cloud, the glyph batch
and its axes, notes, the selection, the orbit ghosts, the predictions overlay, visibility).
:class:`EulerBoxView` is the Euler-angle box (alpha, beta, gamma as x, y, z; the layout
maths is in :mod:`sarr_viz.app.layout`); :class:`~sarr_viz.app.sphereview.SphereView` the
sphere of viewing directions.  A session keeps both views' nodes and switches between
them with :meth:`ViewNodes.set_active` (visibility only: nothing is rebuilt).

Colours come in as ``(M, 3)`` uint8 per *drawn* pose (``view.drawn``: all grid poses, or
the faces of the box above the point budget), whatever their source (a SARR or harmonic
component, an error, a check verdict).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Literal, Protocol, Sequence

import numpy as np
from scipy.spatial.transform import Rotation

from ..colors import BOUNDARY_COLOR, CANONIC_COLOR, GT_COLOR, PRED_COLOR
from ..sarr import matrix_to_euler
from .layout import (
    AXIS_NAME_PADS,
    AXIS_NAMES,
    AXIS_SYMBOLS,
    SCENE_UNITS_PER_DEG,
    GridLayout,
    box,
    box_pad,
    display_angles,
    display_low,
    matrix_to_wxyz,
    pick_along_ray,
    planes_mesh,
    ticks,
    wrapped_segments,
)

__all__ = [
    "PoseView", "ViewNodes", "EulerBoxView", "Part", "PARTS", "NEUTRAL_GLYPH", "P2_COLOR", "P4_COLOR", "SELECT_COLOR", "GHOST_OPACITY", "DIMMED_OPACITY", "fade",
    "add_prediction_nodes", "add_selected_nodes", "OverlayStyle", "SELECTED_COLOR",
]

Part = Literal["points", "glyphs", "axes", "boundaries", "glyph_axes", "orbit"]
PARTS: tuple[Part, ...] = ("points", "glyphs", "axes", "boundaries", "glyph_axes", "orbit")
GHOST_OPACITY = 0.4
DIMMED_OPACITY = 0.12  # the ordinary glyphs while an orbit's ghosts are shown
AXIS_COLORS = ((220, 50, 50), (40, 160, 60), (50, 90, 220))
NEUTRAL_GLYPH = (205, 205, 215)
P2_COLOR = (230, 20, 60)
P4_COLOR = (255, 150, 0)
SELECT_COLOR = (255, 215, 0)
NOTE_COLOR = (90, 90, 100)


def fade(rgb: np.ndarray, keep: float = 0.4) -> np.ndarray:
    """Colours blended towards white, keeping ``keep`` of each (their hue stays readable)."""
    c = np.asarray(rgb, dtype=np.float32)
    return np.clip(c * keep + 255.0 * (1.0 - keep) + 0.5, 0, 255).astype(np.uint8)


class PoseView(Protocol):
    """What a session asks of a view (all calls with the session's lock held)."""

    kind: str
    active: bool
    drawn: np.ndarray
    glyph_index: np.ndarray
    points: Any

    def set_colors(self, rgb: np.ndarray) -> None: ...
    def set_glyph_poses(self, wxyz: np.ndarray) -> None: ...
    def set_glyph_colors(self, colors: np.ndarray) -> None: ...
    def place(self, R: np.ndarray) -> np.ndarray: ...
    def pick(self, origin: Sequence[float], direction: Sequence[float], glyphs: bool = True, points: bool = True) -> tuple[str, int] | None: ...
    def show_selection(self, R: np.ndarray, R_canonic: np.ndarray, index: int | None = None) -> None: ...
    def clear_selection(self) -> None: ...
    def show_orbit(self, Rg: np.ndarray, colors: np.ndarray, vertices: np.ndarray, faces: np.ndarray, scale: float) -> None: ...
    def clear_orbit(self) -> None: ...
    def show_prediction_cloud(
        self, R_gt: np.ndarray, R_pred: np.ndarray, ok: np.ndarray, line_rgb: np.ndarray, axes: np.ndarray | None = None,
        style: OverlayStyle | None = None,
    ) -> None: ...
    def clear_prediction_cloud(self) -> None: ...
    def show_prediction_highlight(self, style: OverlayStyle) -> None: ...
    def show_note(self, key: str, text: str | None, row: int = 0) -> None: ...
    def set_visible(self, part: Part, on: bool) -> None: ...
    def set_active(self, on: bool) -> None: ...


class ViewNodes:
    """The viser nodes every view has, and their visibility.

    A node is shown when its part is on (the user's toggles, :meth:`set_visible`) and the
    view is the active one (:meth:`set_active`); nodes created while the view is hidden
    are created hidden.  Subclasses place things: :meth:`glyph_positions`, :meth:`place`,
    :meth:`_note_position`, :meth:`_orbit_positions`.

    Attributes:
        kind: ``"euler"`` or ``"sphere"``.
        drawn: ``(M,)`` what each point of the cloud is (grid indices; sphere: direction indices).
        glyph_index: ``(G,)`` the same for the glyphs.
        points: the point cloud handle.
    """

    ROOT = "/sarr"
    kind = "view"

    def __init__(self, scene: Any) -> None:
        self.scene = scene
        self.active = True
        self.drawn = np.zeros(0, np.int64)
        self.points: Any = None
        self.glyphs: Any = None
        self.glyph_axes: Any = None
        self.glyph_index = np.zeros(0, np.int64)
        self.glyph_radius = 0.0
        self._glyph_wxyz = np.zeros((0, 4))
        self.axes: list[Any] = []
        self.selection: list[Any] = []
        self.orbit: list[Any] = []
        self.notes: dict[str, Any] = {}
        self.prediction_cloud: list[Any] = []
        self.prediction_highlight: list[Any] = []
        self.visible: dict[str, bool] = {p: p != "glyph_axes" for p in PARTS}

    # -- visibility ----------------------------------------------------------------------
    def _on(self, part: str) -> bool:
        return self.active and self.visible.get(part, True)

    def _handles(self) -> dict[str, list[Any]]:
        """Every node by part (``notes``, ``selection``, ``predictions``: always on while active)."""
        return {
            "points": [self.points],
            "glyphs": [self.glyphs],
            "glyph_axes": [self.glyph_axes],
            "axes": list(self.axes),
            "orbit": list(self.orbit),
            "notes": list(self.notes.values()),
            "selection": list(self.selection),
            "predictions": [*self.prediction_cloud, *self.prediction_highlight],
        }

    def set_visible(self, part: Part, on: bool) -> None:
        self.visible[part] = bool(on)
        for h in self._handles().get(part, []):
            if h is not None:
                h.visible = self._on(part)

    def set_active(self, on: bool) -> None:
        """Show this view's nodes (each as its part's toggle says) or hide them all."""
        if bool(on) == self.active:
            return
        self.active = bool(on)
        for part, handles in self._handles().items():
            for h in handles:
                if h is not None:
                    h.visible = self._on(part)

    @staticmethod
    def _clear(handles: list[Any]) -> list[Any]:
        for h in handles:
            h.remove()
        return []

    # -- placing (subclasses) ------------------------------------------------------------
    def place(self, R: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def glyph_positions(self) -> np.ndarray:
        raise NotImplementedError

    def _orbit_positions(self, Rg: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _note_position(self, row: int) -> tuple[float, float, float] | None:
        raise NotImplementedError

    def pick(self, origin: Sequence[float], direction: Sequence[float], glyphs: bool = True, points: bool = True) -> tuple[str, int] | None:
        raise NotImplementedError

    def show_selection(self, R: np.ndarray, R_canonic: np.ndarray, index: int | None = None) -> None:
        raise NotImplementedError

    # -- points --------------------------------------------------------------------------
    def set_colors(self, rgb: np.ndarray) -> None:
        """Send only the colours ``(M, 3)`` of the drawn points (their positions stay)."""
        if self.points is None:
            raise RuntimeError("no points shown yet")
        self.points.colors = np.ascontiguousarray(rgb, dtype=np.uint8)

    # -- glyphs --------------------------------------------------------------------------
    def _add_glyph_batch(self, vertices: np.ndarray, faces: np.ndarray, wxyz: np.ndarray, scale: float, colors: np.ndarray, on_click: Callable[[Any], None] | None) -> None:
        """One batched mesh, the glyph at :meth:`glyph_positions` rotated by ``wxyz``, and its axes."""
        for h in (self.glyphs, self.glyph_axes):
            if h is not None:
                h.remove()
        self.glyph_radius = float(scale * np.max(np.linalg.norm(vertices, axis=1))) if len(vertices) else 0.0
        self._glyph_wxyz = np.asarray(wxyz, np.float64)
        self.glyphs = self.scene.add_batched_meshes_simple(
            f"{self.ROOT}/glyphs/mesh",
            np.asarray(vertices, np.float32) * np.float32(scale),
            np.asarray(faces, np.uint32),
            np.asarray(wxyz, np.float32),
            self.glyph_positions(),
            batched_colors=np.asarray(colors, np.uint8),
            lod="off",
            cast_shadow=False,
            receive_shadow=False,
            visible=self._on("glyphs"),
            opacity=DIMMED_OPACITY if self.orbit else None,
        )
        if on_click is not None:
            self.glyphs.on_click(on_click)
        # Thin lines rather than batched axes meshes: they share the axis lines' shader,
        # so turning them on compiles nothing new (seconds under software WebGL).
        self.glyph_axes = self.scene.add_line_segments(
            f"{self.ROOT}/glyphs/axes", self._axes_segments(), self._axes_colors(),
            thickness=2.0, thickness_units="screen", visible=self._on("glyph_axes"),
        )

    def _axes_segments(self) -> np.ndarray:
        """``(3G, 2, 3)``: each glyph's x, y, z axis from its centre, one glyph radius long."""
        pos = self.glyph_positions().astype(np.float64)
        q = self._glyph_wxyz
        R = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix() if len(q) else np.zeros((0, 3, 3))
        ends = pos[:, None, :] + np.swapaxes(R, 1, 2) * max(self.glyph_radius, 1e-3)  # rows: R's columns
        seg = np.stack([np.repeat(pos[:, None, :], 3, axis=1), ends], axis=2)
        return seg.reshape(-1, 2, 3).astype(np.float32)

    def _axes_colors(self) -> np.ndarray:
        n = len(self.glyph_index)
        col = np.asarray(AXIS_COLORS, np.uint8)[None, :, None, :]
        return np.ascontiguousarray(np.broadcast_to(col, (n, 3, 2, 3)).reshape(-1, 2, 3))

    def set_glyph_poses(self, wxyz: np.ndarray) -> None:
        if self.glyphs is not None:
            self.glyphs.batched_wxyzs = np.asarray(wxyz, np.float32)
            self._glyph_wxyz = np.asarray(wxyz, np.float64)
            self.glyph_axes.points = self._axes_segments()

    def set_glyph_colors(self, colors: np.ndarray) -> None:
        if self.glyphs is not None:
            self.glyphs.batched_colors = np.asarray(colors, np.uint8)

    # -- the orbit of the selected pose --------------------------------------------------
    def show_orbit(self, Rg: np.ndarray, colors: np.ndarray, vertices: np.ndarray, faces: np.ndarray, scale: float) -> None:
        """Translucent ghost glyphs of every ``R @ g`` (``Rg`` ``(m, 3, 3)``), each at its own
        place in this view, tinted ``colors`` ``(m, 3)`` (the in-plane angle's hue)."""
        self.clear_orbit()
        Rg = np.asarray(Rg, np.float64)
        if not len(Rg) or not len(vertices):
            return
        self.orbit.append(
            self.scene.add_batched_meshes_simple(
                f"{self.ROOT}/orbit/ghosts",
                np.asarray(vertices, np.float32) * np.float32(scale),
                np.asarray(faces, np.uint32),
                np.asarray(matrix_to_wxyz(Rg), np.float32),
                self._orbit_positions(Rg),
                batched_colors=np.ascontiguousarray(colors, np.uint8),
                opacity=GHOST_OPACITY,
                lod="off",
                cast_shadow=False,
                receive_shadow=False,
                visible=self._on("orbit"),
            )
        )
        self._dim_glyphs(True)

    def clear_orbit(self) -> None:
        self.orbit = self._clear(self.orbit)
        self._dim_glyphs(False)

    def _dim_glyphs(self, on: bool) -> None:
        """While an orbit is shown the ordinary glyphs fade (:data:`DIMMED_OPACITY`), so its
        ghosts stand out; they come back when it goes."""
        if self.glyphs is not None:
            want = DIMMED_OPACITY if on else None
            if self.glyphs.opacity != want:
                self.glyphs.opacity = want

    # -- notes on the canvas -------------------------------------------------------------
    def show_note(self, key: str, text: str | None, row: int = 0) -> None:
        """A line of text above the view (``row`` 0 at the top); None removes it."""
        old = self.notes.pop(key, None)
        if old is not None:
            old.remove()
        where = self._note_position(row) if text else None
        if where is None:
            return
        self.notes[key] = self.scene.add_label(
            f"{self.ROOT}/notes/{key}", str(text), position=where, font_screen_scale=0.9, anchor="bottom-left", visible=self.active,
        )

    def clear_selection(self) -> None:
        self.selection = self._clear(self.selection)

    def clear_prediction_cloud(self) -> None:
        self.prediction_cloud = self._clear(self.prediction_cloud)
        self.prediction_highlight = self._clear(self.prediction_highlight)

    def show_prediction_highlight(self, style: OverlayStyle) -> None:
        """Redraw only the highlighted instance of the overlay (``style.selected``; none: removed)."""
        self.prediction_highlight = self._clear(self.prediction_highlight)
        if style.selected is None or not self._can_place():
            return
        sg, sp, sok, sax = style.selected
        gt_pos, pred_pos, segments = self.prediction_positions(sg[None], sp[None], np.array([sok]), None if sax is None else sax[None])
        add_selected_nodes(self, gt_pos, pred_pos, np.array([sok]), segments, self._overlay_point_size() * max(style.point_scale, 1.0))

    def prediction_positions(
        self, R_gt: np.ndarray, R_pred: np.ndarray, ok: np.ndarray, axes: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
        """Scene positions of instances: GT ``(K, 3)``, prediction ``(K, 3)`` and the segments
        joining them with their instances (``(S, 2, 3)``, ``(S,)``; only where ``ok``)."""
        raise NotImplementedError

    def show_prediction_cloud(
        self, R_gt: np.ndarray, R_pred: np.ndarray, ok: np.ndarray, line_rgb: np.ndarray, axes: np.ndarray | None = None,
        style: OverlayStyle | None = None,
    ) -> None:
        """Instances as points (canonic GT green, prediction blue) joined by lines coloured
        ``line_rgb`` (``(K, 3)`` uint8, one colour per instance: by error), placed by
        :meth:`prediction_positions`; ``style`` sets the sizes and the highlighted instance.

        Args:
            R_gt, R_pred: ``(K, 3, 3)``; ``ok`` ``(K,)`` marks instances with a prediction.
            axes: ``(K, 3)`` each instance's shown model axis (the sphere view; unused in the box).
        """
        self.clear_prediction_cloud()
        st = style or OverlayStyle()
        if len(R_gt) and self._can_place():
            ok = np.asarray(ok, bool)
            gt_pos, pred_pos, segments = self.prediction_positions(R_gt, np.where(ok[:, None, None], R_pred, np.eye(3)), ok, axes)
            add_prediction_nodes(self, gt_pos, pred_pos, ok, line_rgb, self._overlay_point_size() * st.point_scale, segments, st.line_width)
        self.show_prediction_highlight(st)

    def _can_place(self) -> bool:
        return True

    def _overlay_point_size(self) -> float:
        return 0.025


@dataclass(frozen=True)
class OverlayStyle:
    """How the "all instances" overlay is drawn.

    Attributes:
        point_scale: the points' size relative to the view's default.
        line_width: the lines' width in screen pixels.
        selected: the highlighted instance: ``(R_gt (3, 3), R_pred (3, 3), has_prediction, axis (3,) or None)``.
    """

    point_scale: float = 1.0
    line_width: float = 1.5
    selected: tuple[np.ndarray, np.ndarray, bool, np.ndarray | None] | None = None


class EulerBoxView(ViewNodes):
    """The scene nodes of one client's Euler box (or of the shared scene in headless use).

    Attributes:
        layout: the placed grid shown.
        drawn: ``(M,)`` grid indices of the points sent to the browser (all, or the box's
            faces when the grid is above the point budget).
        glyph_index: ``(G,)`` grid indices of the glyphs.
        points: the point cloud handle (``M`` points).
    """

    kind = "euler"

    def __init__(self, scene: Any) -> None:
        super().__init__(scene)
        self.layout: GridLayout | None = None
        self.boundaries: list[Any] = []
        self.violations: list[Any] = []

    def _handles(self) -> dict[str, list[Any]]:
        out = super()._handles()
        out["points"] = [self.points, *self.violations]
        out["boundaries"] = list(self.boundaries)
        return out

    # -- placing poses -------------------------------------------------------------------
    def place(self, R: np.ndarray) -> np.ndarray:
        """Scene positions ``(..., 3)`` float32 of rotations ``(..., 3, 3)`` (their Euler angles)."""
        assert self.layout is not None
        return self.place_euler(matrix_to_euler(np.asarray(R, np.float64)))

    def place_euler(self, euler: np.ndarray) -> np.ndarray:
        """Scene positions of Euler angles (radians, ``(..., 3)``), wrapped like the grid."""
        assert self.layout is not None
        return (display_angles(euler, self.layout.space) * SCENE_UNITS_PER_DEG).astype(np.float32)

    def inside(self, positions: np.ndarray) -> np.ndarray:
        """Whether scene positions ``(..., 3)`` lie in the grid's box (``(...)`` bool)."""
        assert self.layout is not None
        lo = self.layout.lo * SCENE_UNITS_PER_DEG - 1e-6
        hi = self.layout.hi * SCENE_UNITS_PER_DEG + 1e-6
        p = np.asarray(positions)
        return np.all((p >= lo) & (p <= hi), axis=-1)

    # -- the grid ------------------------------------------------------------------------
    def show_grid(self, layout: GridLayout, drawn: np.ndarray, rgb: np.ndarray) -> None:
        """(Re)create the point cloud of the ``drawn`` poses (``(M,)`` increasing grid
        indices): float32 positions, colours ``rgb`` ``(M, 3)``."""
        self.layout = layout
        self.drawn = np.asarray(drawn, np.int64)
        if self.points is not None:
            self.points.remove()
        self.points = self.scene.add_point_cloud(
            f"{self.ROOT}/grid/points",
            layout.positions[self.drawn],
            np.ascontiguousarray(rgb, dtype=np.uint8),
            point_size=layout.point_size,
            point_shape="circle",
            precision="float32",
            point_shading="flat",
            visible=self._on("points"),
        )
        self.show_axes(layout)
        self.show_violations(np.zeros(0, np.int64), np.zeros(0, np.int64), rgb)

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
        self.glyph_index = np.asarray(index, np.int64)
        self._add_glyph_batch(vertices, faces, wxyz, scale, colors, on_click)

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

    def _orbit_positions(self, Rg: np.ndarray) -> np.ndarray:
        """Ghosts sit at the Euler angles of each ``R @ g`` (lifted like the glyphs)."""
        return self.lift(self.place(Rg))

    # -- picking -------------------------------------------------------------------------
    def pick(self, origin: Sequence[float], direction: Sequence[float], glyphs: bool = True, points: bool = True) -> tuple[str, int] | None:
        """What a click ray hits: ``("glyph", instance)`` or ``("point", grid_index)``, or None.

        Glyphs first (their bounding spheres), then the drawn points within 0.75 of a
        point size of the ray, the front-most one.
        """
        assert self.layout is not None
        if glyphs and len(self.glyph_index):
            g = pick_along_ray(origin, direction, self.glyph_positions(), self.glyph_radius)
            if g is not None:
                return ("glyph", int(g))
        if points and len(self.drawn):
            hit = pick_along_ray(origin, direction, self.layout.positions[self.drawn], self.layout.point_size * 0.75)
            if hit is not None:
                return ("point", int(self.drawn[hit]))
        return None

    # -- boundaries and axes -----------------------------------------------------------------
    def show_boundaries(self, planes: Sequence[tuple[int, float]]) -> None:
        """Translucent quads at the symmetry boundaries, outlined, with a label naming each."""
        assert self.layout is not None
        self.boundaries = self._clear(self.boundaries)
        if not planes:
            return
        V, F = planes_mesh(planes, self.layout)
        vis = self._on("boundaries")
        self.boundaries.append(
            self.scene.add_mesh_simple(
                f"{self.ROOT}/boundaries/planes", V, F, color=BOUNDARY_COLOR, opacity=0.18, side="double",
                cast_shadow=False, receive_shadow=False, visible=vis,
            )
        )
        # Outline each quad so planes seen edge-on still show.
        segs = [(V[4 * q + i], V[4 * q + (i + 1) % 4]) for q in range(len(planes)) for i in range(4)]
        self.boundaries.append(
            self.scene.add_line_segments(
                f"{self.ROOT}/boundaries/edges", np.asarray(segs, np.float32), BOUNDARY_COLOR,
                thickness=2.0, thickness_units="screen", visible=vis,
            )
        )
        for q, (axis, value) in enumerate(planes):
            if not self.layout.lo[axis] + 1e-6 < value < self.layout.hi[axis] - 1e-6:
                continue  # a plane on the grid's edge: the axis ticks already say where
            top = V[4 * q + 1]  # the (high, low) corner: front right, clear of the tick labels
            self.boundaries.append(
                self.scene.add_label(
                    f"{self.ROOT}/boundaries/label_{q}", f"{AXIS_SYMBOLS[axis]} = {value:g}°",
                    position=tuple(float(x) for x in top), font_screen_scale=0.8, anchor="bottom-left", visible=vis,
                )
            )

    def show_axes(self, layout: GridLayout) -> None:
        """Axis lines along the grid's lower edges, tick labels in degrees, back-face grid lines."""
        self.axes = self._clear(self.axes)
        pad = box_pad(layout)
        lo, hi = box(layout, pad)
        origin = np.where(layout.flat, layout.lo, lo)
        for i in np.flatnonzero(~layout.flat):
            self._axis_line(int(i), origin, hi, pad, layout)
        flat = [AXIS_SYMBOLS[i] + f" = {layout.lo[i]:g}°" for i in range(3) if layout.flat[i]]
        if flat:
            self.axes.append(
                self.scene.add_label(
                    f"{self.ROOT}/axes/flat", ", ".join(flat) + f"  ({layout.space})",
                    position=self._scene_point(origin + np.array([0, 0, -6 * pad])),
                    font_screen_scale=0.8, anchor="top-left", visible=self._on("axes"),
                )
            )
        self._grid_lines(layout, lo, hi, pad)

    @staticmethod
    def _scene_point(deg: np.ndarray) -> tuple[float, float, float]:
        return tuple(float(x) * SCENE_UNITS_PER_DEG for x in deg)  # type: ignore[return-value]

    def _axis_line(self, i: int, origin: np.ndarray, hi: np.ndarray, pad: float, layout: GridLayout) -> None:
        """One axis: the line from the box's low corner, its tick labels and its name."""
        vis = self._on("axes")
        b = origin.copy()
        b[i] = hi[i]
        self.axes.append(
            self.scene.add_line_segments(
                f"{self.ROOT}/axes/{AXIS_NAMES[i]}", (np.asarray([[origin, b]]) * SCENE_UNITS_PER_DEG).astype(np.float32),
                AXIS_COLORS[i], thickness=3.0, thickness_units="screen", visible=vis,
            )
        )
        for t in ticks(layout.lo[i], layout.hi[i]):
            p = origin.copy()
            p[i] = t
            self.axes.append(
                self.scene.add_label(
                    f"{self.ROOT}/axes/{AXIS_NAMES[i]}_tick_{t:g}", f"{t:g}°", position=self._scene_point(p),
                    font_screen_scale=0.75,
                    # Different anchors keep the three axes' labels apart at the corner.
                    anchor=("top-center", "top-right", "center-right")[i], visible=vis,
                )
            )
        p = origin.copy()
        p[i] = hi[i] + AXIS_NAME_PADS * pad
        self.axes.append(
            self.scene.add_label(
                f"{self.ROOT}/axes/{AXIS_NAMES[i]}_name", f"{AXIS_SYMBOLS[i]} {AXIS_NAMES[i]} (deg)",
                position=self._scene_point(p), font_screen_scale=1.0, anchor="center-center", visible=vis,
            )
        )

    def _grid_lines(self, layout: GridLayout, lo: np.ndarray, hi: np.ndarray, pad: float) -> None:
        """Light lines on the faces behind the data (away from the default camera, which
        looks from low alpha, low beta, high gamma), at the tick angles."""
        segs = []
        free = [i for i in range(3) if not layout.flat[i]]
        for i in free:
            for j in free:
                if j == i:
                    continue
                k = 3 - i - j
                plane_k = float(layout.lo[k]) + 4 * pad if layout.flat[k] else (lo[k] if k == 2 else hi[k])
                for t in ticks(layout.lo[j], layout.hi[j]):
                    a = np.zeros(3)
                    a[j], a[k], a[i] = t, plane_k, lo[i]
                    b = a.copy()
                    b[i] = hi[i]
                    segs.append((a, b))
        if segs:
            self.axes.append(
                self.scene.add_line_segments(
                    f"{self.ROOT}/axes/gridlines", (np.asarray(segs) * SCENE_UNITS_PER_DEG).astype(np.float32),
                    (190, 190, 200), thickness=1.0, thickness_units="screen", visible=self._on("axes"),
                )
            )

    def _note_position(self, row: int) -> tuple[float, float, float] | None:
        if self.layout is None:
            return None
        pad = box_pad(self.layout)
        lo, hi = box(self.layout, pad)
        return self._scene_point(np.array([lo[0], lo[1], hi[2] + (10 - 3 * row) * pad]))

    # -- check overlay -------------------------------------------------------------------
    def show_violations(self, p2: np.ndarray, p4: np.ndarray, rgb: np.ndarray) -> None:
        """Mark drawn poses where P2 fails (large diamonds) and P4 fails (squares), each in
        its own colour from ``rgb`` (per grid pose), so the SARR colours stay readable.

        Args:
            p2, p4: grid indices of the violating poses (any; only drawn ones are shown).
            rgb: ``(M, 3)`` uint8 colours of the drawn poses.
        """
        self.violations = self._clear(self.violations)
        if self.layout is None:
            return
        size = self.layout.point_size
        for name, idx, shape, factor in (("p4", p4, "square", 1.5), ("p2", p2, "diamond", 2.0)):
            idx = np.intersect1d(np.asarray(idx, np.int64), self.drawn)
            if not len(idx):
                continue
            at = np.searchsorted(self.drawn, idx)  # where they are among the drawn poses
            self.violations.append(
                self.scene.add_point_cloud(
                    f"{self.ROOT}/check/{name}", self.layout.positions[idx], np.ascontiguousarray(np.asarray(rgb)[at], np.uint8),
                    point_size=size * factor, point_shape=shape, precision="float32", point_shading="flat",
                    visible=self._on("points"),
                )
            )

    # -- selection -----------------------------------------------------------------------
    def show_selection(self, R: np.ndarray, R_canonic: np.ndarray, index: int | None = None) -> None:
        """Mark the selected pose (grid pose ``index``, or any ``R`` where it lies in the box)
        and its canonic twin (where it lies in the box)."""
        assert self.layout is not None
        self.clear_selection()
        lay = self.layout
        position: np.ndarray | None = None
        if index is not None:
            position = self.lift(lay.positions[index])
        elif bool(self.inside(self.place(R))):
            position = self.lift(self.place(R))
        canon = self.place(R_canonic)
        canon_pos = self.lift(canon) if bool(self.inside(canon)) else None
        # A translucent ball around the glyph (or point): visible through and around it.
        marker = max(self.glyph_radius * 1.25, lay.point_size * 2.0, 0.04)
        for name, where, color in (("marker", position, SELECT_COLOR), ("canonic_marker", canon_pos, CANONIC_COLOR)):
            if where is None:
                continue
            self.selection.append(
                self.scene.add_icosphere(
                    f"{self.ROOT}/selection/{name}", radius=marker, color=color, opacity=0.45,
                    position=tuple(float(x) for x in where), cast_shadow=False, receive_shadow=False, visible=self.active,
                )
            )
        if canon_pos is not None and position is not None:
            self.selection.append(
                self.scene.add_line_segments(
                    f"{self.ROOT}/selection/fold", np.asarray([[position, canon_pos]], np.float32), CANONIC_COLOR,
                    thickness=2.0, thickness_units="screen", visible=self.active,
                )
            )

    # -- predictions overlay -------------------------------------------------------------
    def prediction_positions(
        self, R_gt: np.ndarray, R_pred: np.ndarray, ok: np.ndarray, axes: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
        """At their Euler angles; the lines go the shortest way on the torus of angles
        (:func:`~sarr_viz.app.layout.wrapped_segments`: across an edge of the box, not
        across the whole box, where an angle wraps)."""
        assert self.layout is not None
        gt_deg = display_angles(matrix_to_euler(np.asarray(R_gt, np.float64)), self.layout.space)
        pred_deg = display_angles(matrix_to_euler(np.asarray(R_pred, np.float64)), self.layout.space)
        keep = np.flatnonzero(ok)
        seg, owner = wrapped_segments(gt_deg[keep], pred_deg[keep], display_low(self.layout.space))
        units = SCENE_UNITS_PER_DEG
        return (gt_deg * units).astype(np.float32), (pred_deg * units).astype(np.float32), ((seg * units).astype(np.float32), keep[owner])

    def _can_place(self) -> bool:
        return self.layout is not None


def add_prediction_nodes(
    view: ViewNodes, gt_pos: np.ndarray, pred_pos: np.ndarray, ok: np.ndarray, line_rgb: np.ndarray, point_size: float,
    segments: tuple[np.ndarray, np.ndarray] | None = None, line_width: float = 1.5,
) -> None:
    """The predictions overlay's nodes: GT points (green), predictions (blue) and lines.

    Args:
        gt_pos, pred_pos: ``(K, 3)`` scene positions; ``ok`` ``(K,)`` marks those with a prediction.
        line_rgb: ``(K, 3)`` uint8 line colour per instance.
        segments: ``(S, 2, 3)`` scene segments and their ``(S,)`` instances (default: one
            straight segment per instance with a prediction).
    """
    vis = view.active
    view.prediction_cloud.append(
        view.scene.add_point_cloud(f"{view.ROOT}/prediction/all_gt", gt_pos, GT_COLOR, point_size=point_size, precision="float32", point_shape="circle", visible=vis)
    )
    if not ok.any():
        return
    view.prediction_cloud.append(
        view.scene.add_point_cloud(
            f"{view.ROOT}/prediction/all_pred", pred_pos[ok], PRED_COLOR, point_size=point_size, precision="float32", point_shape="circle", visible=vis,
        )
    )
    if segments is None:
        seg, owner = np.stack([gt_pos[ok], pred_pos[ok]], axis=1), np.flatnonzero(ok)
    else:
        seg, owner = segments
    col = np.repeat(np.asarray(line_rgb, np.uint8)[owner][:, None, :], 2, axis=1)
    view.prediction_cloud.append(
        view.scene.add_line_segments(f"{view.ROOT}/prediction/all_lines", np.asarray(seg, np.float32), col, thickness=line_width, thickness_units="screen", visible=vis)
    )


SELECTED_COLOR = (255, 40, 200)  # the highlighted instance: magenta, apart from green, blue and the error colours


def add_selected_nodes(view: ViewNodes, gt_pos: np.ndarray, pred_pos: np.ndarray, ok: np.ndarray, segments: tuple[np.ndarray, np.ndarray], point_size: float) -> None:
    """The selected instance over the overlay: its GT and prediction as large magenta-ringed
    points (``selected_gt``, ``selected_pred``) joined by a thick magenta line (``selected_line``),
    in ``view.prediction_highlight``."""
    vis = view.active
    for name, pos, rgb in (("selected_gt", gt_pos, GT_COLOR), ("selected_pred", pred_pos[ok], PRED_COLOR)):
        if len(pos):
            view.prediction_highlight.append(view.scene.add_point_cloud(
                f"{view.ROOT}/prediction/{name}_ring", np.asarray(pos, np.float32), SELECTED_COLOR, point_size=point_size * 3.2,
                precision="float32", point_shape="circle", visible=vis,
            ))
            view.prediction_highlight.append(view.scene.add_point_cloud(
                f"{view.ROOT}/prediction/{name}", np.asarray(pos, np.float32), rgb, point_size=point_size * 2.0,
                precision="float32", point_shape="circle", visible=vis,
            ))
    seg, _ = segments
    if len(seg):
        view.prediction_highlight.append(view.scene.add_line_segments(
            f"{view.ROOT}/prediction/selected_line", np.asarray(seg, np.float32), SELECTED_COLOR, thickness=4.0, thickness_units="screen", visible=vis,
        ))
