"""A session's selection: the pose selected and what the inspect panel shows of it.

:class:`Selection` owns the selected pose (``selected``: its grid index, None for a pose off
the grid; ``selected_R``, ``selected_label``, ``selected_direction``: a sphere direction
picked, which follows the in-plane angle), its :class:`~sarr_viz.app.inspect.PoseInfo`
(``info``) and why the check fails there (``why``), the orbit drawn (``orbit_shown``,
``orbit_stacks``) and the images (``inset_rgb``/``inset_caption``, which the predictions
panel also writes, and ``depth_rgb``/``depth_error``).  It reads the check's result from the
:class:`~sarr_viz.app.checkoverlay.CheckOverlay`.
"""

from __future__ import annotations

import time
from typing import Any, Sequence

import numpy as np

from ..colors import CANONIC_COLOR, angle_to_rgb
from ..errors import InputError, SarrVizError
from ..orbits import direction_inplane
from ..sarr import euler_to_matrix
from .checkoverlay import CheckOverlay
from .choice import orbit_elements
from .inspect import PoseInfo, choice_pose_info, depth_image, explain_violation, pose_inset, side_by_side
from .scene import SELECT_COLOR, ViewNodes
from .sessionstate import SessionState
from .sphereview import SphereView
from .state import Glyph

__all__ = ["Selection", "GHOST_SHARE", "GHOST_SCALE"]

# Ghost glyphs of an orbit share a third of the glyph triangle budget (the I orbit has 60).
GHOST_SHARE = 3
# Ghosts are a little larger than glyphs, so one wraps a glyph at the same pose instead of z-fighting it.
GHOST_SCALE = 1.15


class Selection:
    """The selected pose of one session (``s``: the shared state; ``check``: its check overlay)."""

    def __init__(self, s: SessionState, check: CheckOverlay) -> None:
        self.s = s
        self.check = check
        self.selected: int | None = None
        self.selected_R: np.ndarray | None = None
        self.selected_label = ""
        self.selected_direction: int | None = None  # a sphere direction picked: follows the in-plane angle
        self.info: PoseInfo | None = None
        self.why: str | None = None
        self.orbit_shown = 0
        self.orbit_stacks: list[int] = []
        self.depth_rgb: np.ndarray | None = None
        self.depth_error: str | None = None
        self.inset_rgb: np.ndarray | None = None
        self.inset_caption = ""
        self.glyph_clicked_at = -1e9

    def select(self, index: int | None) -> PoseInfo | None:
        """Select grid pose ``index`` (None clears): inspect panel, markers, orbit, inset."""
        with self.s.lock:
            if index is None:
                self.clear()
                self.s.emit("selection")
                return None
            n = len(self.s.layout)
            if not 0 <= int(index) < n:
                raise InputError(f"pose index {index} is outside the grid (0..{n - 1})")
            if self.selected == int(index) and self.info is not None:
                return self.info
            self.selected = int(index)
            self.selected_R = euler_to_matrix(self.s.layout.grid.euler[self.selected])
            self.selected_label = ""
            self.selected_direction = None
            self.refresh()
            return self.info

    def select_pose(self, R: np.ndarray, label: str = "") -> PoseInfo | None:
        """Select any pose ``R`` (``(3, 3)``, e.g. one picked on the sphere); ``label`` names it."""
        with self.s.lock:
            R = np.asarray(R, np.float64)
            if R.shape != (3, 3) or not np.isfinite(R).all():
                raise InputError(f"expected a finite (3, 3) rotation, got shape {R.shape}")
            self.selected = None
            self.selected_R = R
            self.selected_label = label or "selected pose"
            self.selected_direction = None
            self.refresh()
            return self.info

    def select_direction(self, index: int) -> PoseInfo | None:
        """Select the sphere view's pose at direction ``index``: ``Q(d, psi)``."""
        with self.s.lock:
            if self.s.sphere is None:
                raise InputError("the sphere view is not built yet: switch to it first")
            n = len(self.s.sphere.layout)
            if not 0 <= int(index) < n:
                raise InputError(f"direction {index} does not exist (0..{n - 1})")
            label = f"sphere direction #{int(index)}, ψ = {self.s.settings.psi:g}°"
            info = self.select_pose(self.s.sphere.poses[int(index)], label)
            self.selected_direction = int(index)
            return info

    def select_glyph(self, instance: int, view: ViewNodes | None = None) -> PoseInfo | None:
        """Select the pose of glyph ``instance`` (the batched mesh's instance index) of a view
        (default the one shown)."""
        with self.s.lock:
            v = view or self.s.view
            idx = v.glyph_index
            if not 0 <= int(instance) < len(idx):
                raise InputError(f"glyph {instance} does not exist ({len(idx)} glyphs)")
            if isinstance(v, SphereView):
                return self.select_direction(int(idx[int(instance)]))
            return self.select(int(idx[int(instance)]))

    def select_ray(self, origin: Sequence[float], direction: Sequence[float]) -> int | None:
        """Select what a click ray hits in the view shown: a glyph, else the nearest drawn
        point along it; returns the grid index (the direction index on the sphere)."""
        with self.s.lock:
            st = self.s.settings
            v = self.s.view
            hit = v.pick(origin, direction, glyphs=st.show_glyphs, points=st.show_points)
            if hit is None:
                return None
            kind, i = hit
            if kind == "glyph":
                self.select_glyph(i, v)
                return int(v.glyph_index[i]) if isinstance(v, SphereView) else self.selected
            if isinstance(v, SphereView):
                self.select_direction(i)
                return i
            self.select(i)
            return self.selected

    def on_glyph_click(self, view: ViewNodes, event: Any) -> None:
        if event.instance_index is None:
            return
        # The same click also reaches the scene-wide handler (select_ray): the instance
        # index the browser reports wins, whichever callback the thread pool runs first.
        self.glyph_clicked_at = time.monotonic()
        self.s.guarded(lambda: self.select_glyph(int(event.instance_index), view))

    def on_scene_click(self, origin: Sequence[float], direction: Sequence[float]) -> None:
        """A click anywhere in this client's scene (viser's scene-wide click event)."""
        if time.monotonic() - self.glyph_clicked_at < 0.5:
            return
        time.sleep(0.05)  # give a glyph click of the same gesture the chance to land first
        if time.monotonic() - self.glyph_clicked_at < 0.5:
            return
        self.s.guarded(lambda: self.select_ray(origin, direction))

    def clear(self) -> None:
        self.selected = None
        self.selected_direction = None
        self.selected_R = None
        self.selected_label = ""
        self.info = None
        self.why = None
        self.orbit_shown = 0
        for v in self.s.views():
            v.clear_selection()
            v.clear_orbit()

    def refresh(self, scene: bool = True) -> None:
        if self.selected_R is None:
            return
        euler = self.s.layout.grid.euler[self.selected] if self.selected is not None else None
        info = choice_pose_info(self.s.choice, self.selected_R, euler, -1 if self.selected is None else self.selected, self.selected_label)
        self.info = info
        self.why = None
        if self.check.result is not None and self.selected is not None:
            self.why = explain_violation(self.check.result, self.selected, self.s.settings.step)
        if scene:
            g = self.s.shown_glyph or self.s.glyph()
            for v in self.s.views():
                v.show_selection(info.R, info.R_canonic, self.selected if v is self.s.euler else None)
            self.refresh_orbit()
            self.render_pose_images(g, info)
        self.s.emit("selection")

    def orbit_rotations(self) -> np.ndarray:
        """``(m, 3, 3)`` the selected pose's orbit ``R @ g`` as drawn (every element of a finite
        group; :data:`~sarr_viz.app.choice.ORBIT_TURNS` per coset of a continuous one); empty
        without a selection."""
        if self.selected_R is None:
            return np.zeros((0, 3, 3))
        return self.selected_R @ orbit_elements(self.s.choice.group)

    def refresh_orbit(self) -> None:
        """Ghost glyphs of the selected pose's orbit in every view, tinted by in-plane angle."""
        Rg = self.orbit_rotations()
        self.orbit_shown = len(Rg)
        self.orbit_stacks = []
        if not len(Rg):
            return
        a, b = self.s.shown_axes()
        d, psi = direction_inplane(Rg, a, b)
        if self.s.choice.group.is_finite:  # copies sharing a direction on the sphere: one stack each
            _, counts = np.unique(np.round(d, 6) + 0.0, axis=0, return_counts=True)
            self.orbit_stacks = sorted(counts.tolist(), reverse=True)
        hue = angle_to_rgb(psi)
        g = self.s.shown_glyph or self.s.glyph()
        ghost = self.s.model.display_glyph(g, GHOST_SHARE * len(Rg))
        for v in self.s.views():
            scale = v.glyph_scale(g.radius) if isinstance(v, SphereView) else self.s.glyph_scale
            v.show_orbit(Rg, hue, ghost.vertices, ghost.faces, GHOST_SCALE * scale)

    def render_pose_images(self, g: Glyph, info: PoseInfo) -> None:
        """The inset (selected | canonic, shaded, with axes) and the depth images."""
        canon = "canonic" if info.sarr is not None else "nearest the identity"
        try:
            self.inset_rgb = pose_inset(g.mesh, [("selected", info.R, SELECT_COLOR), (canon, info.R_canonic, CANONIC_COLOR)])
            self.inset_caption = f"{info.title}: selected | {canon} (camera view, axes x red, y green, z blue)"
            _, raw = depth_image(g.mesh, info.R)
            _, can = depth_image(g.mesh, info.R_canonic)
            self.depth_rgb = side_by_side(raw, can)
            self.depth_error = None
        except SarrVizError as exc:
            self.inset_rgb = None
            self.depth_rgb = None
            self.depth_error = str(exc)

