"""The explorer's sphere view: poses at the direction their shown axis points to.

A :class:`SphereView` draws the Fibonacci directions of a
:class:`~sarr_viz.app.sphere.SphereLayout` as points on a sphere (scene = the camera frame,
z up = the viewing direction), each the pose ``Q(d, psi)`` for the in-plane angle of the
slider, coloured like the Euler box (one component through the colormap on [-1, 1]).  Glyphs
at a coarse subset of directions show those poses (their shown axis points outwards).  A
selected pose's orbit is drawn as markers on the sphere (hue = in-plane angle, with a spoke
towards the reference axis, as ``sarr-viz plot so3`` draws it) and as ghost glyphs; the
predictions overlay draws each instance's ground truth and prediction direction joined by a
great-circle arc coloured by the error.

It keeps its nodes under ``/sarr/sphere`` next to the Euler box's, so switching views is a
matter of visibility (:meth:`~sarr_viz.app.scene.ViewNodes.set_active`).
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import numpy as np

from ..colors import CANONIC_COLOR
from ..orbits import direction_inplane, spoke_ends
from .layout import pick_along_ray
from .scene import SELECT_COLOR, ViewNodes
from .sphere import SphereLayout, arc_segments, circle_segments, direction_positions, ray_direction, sphere_poses

__all__ = ["SphereView", "BALL_COLOR"]

BALL_COLOR = (236, 236, 242)
LINE_COLOR = (175, 175, 190)
_GLYPH_FILL = 0.6  # a glyph's diameter in units of the gap between neighbouring glyphs (the points stay visible)
_SURFACE = 1.004  # points, markers and arcs just outside the ball
TRACK_RAW_COLOR = (120, 120, 120)  # a track's raw predictions (grey) ...
TRACK_COLOR = (255, 140, 0)  # ... and the same tracked (orange)
_SPOKE_DEG = 7.0


class SphereView(ViewNodes):
    """The scene nodes of one client's sphere view.

    Attributes:
        layout: the directions drawn.
        a, b: ``(3,)`` the shown model axis and its reference axis (:func:`sarr_viz.orbits.shown_axis`).
        psi: the in-plane angle of the drawn poses (radians).
        poses: ``(N, 3, 3)`` the pose of each direction, ``Q(d, psi)``.
        drawn: ``(N,)`` direction indices of the points (all of them).
        glyph_index: ``(G,)`` the directions that carry a glyph.
    """

    ROOT = "/sarr/sphere"
    kind = "sphere"

    def __init__(self, scene: Any, layout: SphereLayout, a: np.ndarray, b: np.ndarray, psi: float = 0.0) -> None:
        super().__init__(scene)
        self.layout = layout
        self.drawn = np.arange(len(layout), dtype=np.int64)
        self.glyph_index = np.asarray(layout.glyph_index, np.int64)
        self.ball: Any = None
        self.track_nodes: list[Any] = []
        self.set_pose_slice(a, b, psi)

    def set_pose_slice(self, a: np.ndarray, b: np.ndarray, psi: float) -> np.ndarray:
        """Use another shown axis or in-plane angle: recomputes :attr:`poses` (the caller sends
        the new colours and glyph poses); returns them."""
        self.a = np.asarray(a, np.float64)
        self.b = np.asarray(b, np.float64)
        self.psi = float(psi)
        self.poses = sphere_poses(self.layout.directions, self.psi, self.a, self.b)
        return self.poses

    def glyph_poses(self) -> np.ndarray:
        """``(G, 3, 3)`` the raw poses of the glyph directions."""
        return self.poses[self.glyph_index]

    def _handles(self) -> dict[str, list[Any]]:
        out = super()._handles()
        out["points"] = [self.points, self.ball]
        out["predictions"] = [*out["predictions"], *self.track_nodes]
        return out

    # -- placing -------------------------------------------------------------------------
    def place(self, R: np.ndarray) -> np.ndarray:
        """Scene positions ``(..., 3)`` of rotations: the direction ``R a``, on the sphere."""
        return direction_positions(np.asarray(R, np.float64) @ self.a, self.layout, _SURFACE)

    def _lift(self) -> float:
        return 1.0 + self.glyph_radius / self.layout.radius

    def glyph_positions(self) -> np.ndarray:
        """Glyph centres just outside the sphere, above their directions."""
        return direction_positions(self.layout.directions[self.glyph_index], self.layout, self._lift())

    def _orbit_positions(self, Rg: np.ndarray) -> np.ndarray:
        return direction_positions(np.asarray(Rg) @ self.a, self.layout, self._lift())

    def glyph_scale(self, radius_mm: float) -> float:
        """Scene units per mm that make a mesh of bounding radius ``radius_mm`` fit between glyphs."""
        if not radius_mm > 0:
            raise ValueError(f"mesh radius must be positive, got {radius_mm}")
        return float(_GLYPH_FILL * self.layout.glyph_gap / (2.0 * radius_mm))

    def _note_position(self, row: int) -> tuple[float, float, float] | None:
        r = self.layout.radius
        c = np.asarray(self.layout.center)
        return (float(c[0] - r), float(c[1]), float(c[2] + r * (1.45 - 0.12 * row)))

    # -- building ------------------------------------------------------------------------
    def show_points(self, rgb: np.ndarray) -> None:
        """(Re)create the ball, the points (colours ``rgb`` ``(N, 3)``) and the reference lines."""
        for h in (self.points, self.ball):
            if h is not None:
                h.remove()
        lay = self.layout
        self.ball = self.scene.add_icosphere(
            f"{self.ROOT}/ball", radius=lay.radius * 0.985, color=BALL_COLOR, subdivisions=4,
            position=tuple(float(x) for x in lay.center), cast_shadow=False, receive_shadow=False, visible=self._on("points"),
        )
        self.points = self.scene.add_point_cloud(
            f"{self.ROOT}/points", direction_positions(lay.directions, lay, _SURFACE), np.ascontiguousarray(rgb, np.uint8),
            point_size=lay.point_size, point_shape="circle", precision="float32", point_shading="flat", visible=self._on("points"),
        )
        self._show_frame()

    def _show_frame(self) -> None:
        """The equator and two meridians, and labels for the camera axes."""
        self.axes = self._clear(self.axes)
        lay = self.layout
        vis = self._on("axes")
        rings = np.concatenate([circle_segments(n) for n in np.eye(3)])
        self.axes.append(
            self.scene.add_line_segments(
                f"{self.ROOT}/frame/rings", direction_positions(rings, lay, 1.006), LINE_COLOR, thickness=1.0,
                thickness_units="screen", visible=vis,
            )
        )
        labels = (
            ((0, 0, 1), "+z: viewing direction (latitude +90°)"),
            ((0, 0, -1), "−z: towards the camera"),
            ((1, 0, 0), "+x (camera)"),
            ((0, 1, 0), "+y (camera)"),
        )
        for k, (d, text) in enumerate(labels):
            self.axes.append(
                self.scene.add_label(
                    f"{self.ROOT}/frame/label_{k}", text, position=tuple(float(x) for x in direction_positions(np.array(d, float), lay, 1.12)),
                    font_screen_scale=0.75, anchor="center-left", visible=vis,
                )
            )

    def show_glyphs(self, vertices: np.ndarray, faces: np.ndarray, wxyz: np.ndarray, scale: float, colors: np.ndarray, on_click: Callable[[Any], None] | None) -> None:
        """The glyph at every glyph direction, rotated by ``wxyz`` ``(G, 4)``."""
        self._add_glyph_batch(vertices, faces, wxyz, scale, colors, on_click)

    # -- picking -------------------------------------------------------------------------
    def pick(self, origin: Sequence[float], direction: Sequence[float], glyphs: bool = True, points: bool = True) -> tuple[str, int] | None:
        """``("glyph", instance)`` or ``("point", direction_index)`` hit by a click ray, or None.

        Glyphs first (their bounding spheres), then the point nearest where the ray meets
        the sphere (within one point spacing)."""
        if glyphs and len(self.glyph_index):
            g = pick_along_ray(origin, direction, self.glyph_positions(), self.glyph_radius)
            if g is not None:
                return ("glyph", int(g))
        if points:
            lay = self.layout
            hit = ray_direction(origin, direction, lay, _SURFACE)
            if hit is not None:
                i = int(np.argmax(lay.directions @ hit))
                if float(lay.directions[i] @ hit) >= np.cos(np.radians(lay.spacing_deg)):
                    return ("point", i)
        return None

    # -- selection and orbit -------------------------------------------------------------
    def show_selection(self, R: np.ndarray, R_canonic: np.ndarray, index: int | None = None) -> None:
        """A ball at the selected pose's direction, one at its canonic pose's, and the arc between."""
        self.clear_selection()
        marker = max(self.glyph_radius * 1.25, self.layout.point_size * 2.5, 0.04)
        d = np.asarray(R, np.float64) @ self.a
        dc = np.asarray(R_canonic, np.float64) @ self.a
        for name, where, color in (("marker", d, SELECT_COLOR), ("canonic_marker", dc, CANONIC_COLOR)):
            self.selection.append(
                self.scene.add_icosphere(
                    f"{self.ROOT}/selection/{name}", radius=marker, color=color, opacity=0.45,
                    position=tuple(float(x) for x in direction_positions(where, self.layout, self._lift())),
                    cast_shadow=False, receive_shadow=False, visible=self.active,
                )
            )
        seg, _ = arc_segments(d[None], dc[None])
        if float(np.dot(d, dc)) < 1 - 1e-9:
            self.selection.append(
                self.scene.add_line_segments(
                    f"{self.ROOT}/selection/fold", direction_positions(seg, self.layout, _SURFACE), CANONIC_COLOR,
                    thickness=2.0, thickness_units="screen", visible=self.active,
                )
            )

    def show_orbit(self, Rg: np.ndarray, colors: np.ndarray, vertices: np.ndarray, faces: np.ndarray, scale: float) -> None:
        """Ghost glyphs of every ``R @ g``, plus a marker at each direction with a spoke
        towards its reference axis (both in the in-plane angle's hue ``colors``)."""
        super().show_orbit(Rg, colors, vertices, faces, scale)
        Rg = np.asarray(Rg, np.float64)
        if not len(Rg):
            return
        d, _ = direction_inplane(Rg, self.a, self.b)
        ends = spoke_ends(Rg, self.b, self.a, _SPOKE_DEG)
        lay = self.layout
        col = np.ascontiguousarray(colors, np.uint8)
        self.orbit.append(
            self.scene.add_point_cloud(
                f"{self.ROOT}/orbit/markers", direction_positions(d, lay, 1.01), col, point_size=lay.point_size * 2.2,
                point_shape="circle", precision="float32", point_shading="flat", visible=self._on("orbit"),
            )
        )
        spokes = np.stack([direction_positions(d, lay, 1.01), direction_positions(ends, lay, 1.01)], axis=1)
        self.orbit.append(
            self.scene.add_line_segments(
                f"{self.ROOT}/orbit/spokes", spokes, np.repeat(col[:, None, :], 2, axis=1), thickness=2.5,
                thickness_units="screen", visible=self._on("orbit"),
            )
        )

    # -- predictions ---------------------------------------------------------------------
    def prediction_positions(
        self, R_gt: np.ndarray, R_pred: np.ndarray, ok: np.ndarray, axes: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
        """Each instance's shown-axis direction (canonic GT and prediction), joined by a
        great-circle arc; ``axes`` ``(K, 3)`` each instance's shown model axis (its class's
        main axis), default this view's axis for all."""
        a = np.broadcast_to(self.a, (len(R_gt), 3)) if axes is None else np.asarray(axes, np.float64)
        d_gt = np.einsum("kij,kj->ki", np.asarray(R_gt, np.float64), a)
        d_pred = np.einsum("kij,kj->ki", np.asarray(R_pred, np.float64), a)
        lay = self.layout
        seg, owner = arc_segments(d_gt[ok], d_pred[ok])
        return (
            direction_positions(d_gt, lay, _SURFACE), direction_positions(d_pred, lay, _SURFACE),
            (direction_positions(seg, lay, _SURFACE), np.flatnonzero(ok)[owner]),
        )

    def _overlay_point_size(self) -> float:
        return self.layout.point_size * 1.6

    # -- a track over the frames of a scene (issue 21.2) ----------------------------------
    def show_track(self, raw: np.ndarray, tracked: np.ndarray, prev: np.ndarray, shown: np.ndarray, current: np.ndarray, a: np.ndarray, b: np.ndarray) -> None:
        """One object's predictions over the frames, raw and tracked: each path of the shown
        axis's direction (great-circle arcs between consecutive poses of a track, ``raw_path``
        grey, ``tracked_path`` orange), a spoke per pose towards ``b`` (the in-plane angle:
        ``raw_spokes``, ``tracked_spokes``), and the poses of the current frame as large points
        (``current``).

        Args:
            raw, tracked: ``(K, 3, 3)`` rotations; ``prev`` ``(K,)`` the previous pose of each
                one's track (-1 at a start).
            shown: ``(K,)`` bool the poses drawn (the frames up to the slider's).
            current: ``(K,)`` bool the poses of the slider's frame.
            a, b: the shown model axis and its reference axis.
        """
        self.clear_track()
        lay = self.layout
        for name, R, rgb, lift in (("raw", raw, TRACK_RAW_COLOR, 1.012), ("tracked", tracked, TRACK_COLOR, 1.02)):
            d, _ = direction_inplane(np.asarray(R, np.float64), a, b)
            link = np.flatnonzero(shown & (prev >= 0))
            link = link[shown[prev[link]]]
            seg, _ = arc_segments(d[prev[link]], d[link])
            if len(seg):
                self.track_nodes.append(self.scene.add_line_segments(
                    f"{self.ROOT}/track/{name}_path", direction_positions(seg, lay, lift), rgb, thickness=2.5 if name == "tracked" else 1.5,
                    thickness_units="screen", visible=self.active,
                ))
            idx = np.flatnonzero(shown)
            ends = spoke_ends(np.asarray(R, np.float64)[idx], b, a, _SPOKE_DEG)
            spokes = np.stack([direction_positions(d[idx], lay, lift), direction_positions(ends, lay, lift)], axis=1)
            self.track_nodes.append(self.scene.add_line_segments(
                f"{self.ROOT}/track/{name}_spokes", spokes, rgb, thickness=2.0, thickness_units="screen", visible=self.active,
            ))
            cur = np.flatnonzero(current)
            if len(cur):
                self.track_nodes.append(self.scene.add_point_cloud(
                    f"{self.ROOT}/track/{name}_current", direction_positions(d[cur], lay, lift), rgb, point_size=lay.point_size * 3.0,
                    point_shape="circle", precision="float32", visible=self.active,
                ))

    def clear_track(self) -> None:
        self.track_nodes = self._clear(self.track_nodes)
