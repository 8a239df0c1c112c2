"""The explorer's control panel (viser widgets), one per client.

The panel subscribes to its :class:`~sarr_viz.app.session.Session`'s signals (the session
never imports the panel) and calls the session's API from viser's thread pool (plain
``def`` callbacks, never ``async``: an async callback would block every client).  Each
callback reads the widget's *current* value when it runs, so a burst of slider events ends
on the last value.  :meth:`ExplorerGui.sync` writes the session's state back into the
widgets without re-triggering the callbacks.
"""

from __future__ import annotations

import functools
import threading
from typing import Any, Callable

import numpy as np

from ..colors import COLORMAPS, COMPONENT_LABELS, ERROR_CMAP, ERROR_RANGE_DEG, HUE_CMAP, colorbar_with_ticks
from ..symmetry import ALL_CLASSES
from .choice import GROUP_OPTIONS
from .files import MAX_UPLOAD_BYTES, format_mib
from .inspect import pose_markdown
from .predictions import ColorBy, Instance, PredictionSet
from .scene import Part
from .session import Session, is_software_renderer
from .state import SHOWN_AXES, SPACE_STEPS
from .sweepplot import sweep_caption, sweep_image
from .text import check_summary, choice_note, escape, orbit_note, upload_markdown, wrap_error
from .webgl import probe_html

__all__ = ["ExplorerGui", "CLASS_OPTIONS", "OPEN_FOLDER", "VIEW_LABELS", "HELP", "colorbar_for", "error_colorbar", "OVERLAY_COLOR_LABELS"]

CLASS_OPTIONS = (*ALL_CLASSES, *GROUP_OPTIONS)
VIEW_LABELS = {"euler": "Euler box", "sphere": "Sphere"}
SPACE_LABELS = {"T": "T (T-LESS view sphere)", "T1": "T1", "T2": "T2", "so3": "SO(3) Euler grid"}
HELP = (
    "**SARR explorer.** Every point is a rotation: in the Euler box at its Euler angles "
    "(α, β, γ in degrees), on the sphere at the direction its shown axis points to. It is "
    "coloured by one SARR or harmonic component; glyphs show the object in their pose: poses "
    "that look the same get the same colour. Click a glyph or a point to inspect it and see "
    "its whole orbit R·g as ghost glyphs."
)
MESH_TYPES = "PLY, OBJ, STL, OFF, GLB"
# The View tab's folders start closed (the panel fits the window) except this one.
OPEN_FOLDER = "Symmetry class"


def _step_label(step: float) -> str:
    return f"{step:g}°"


OVERLAY_COLOR_LABELS: dict[ColorBy, str] = {"dG": "d_G (symmetry-aware)", "e": "e (raw, vs canonic GT)"}


@functools.lru_cache(maxsize=4)
def error_colorbar(label: str) -> np.ndarray:
    """The overlay's colour bar: :data:`~sarr_viz.colors.ERROR_CMAP` over :data:`~sarr_viz.colors.ERROR_RANGE_DEG`, labelled."""
    lo, hi = ERROR_RANGE_DEG
    return colorbar_with_ticks(ERROR_CMAP, f"{label} (deg)", ticks=tuple(np.linspace(lo, hi, 4)), vrange=(lo, hi))


@functools.lru_cache(maxsize=64)
def colorbar_for(cmap: str, component: str) -> np.ndarray:
    """The panel's colour bar of a colormap, labelled with the component (cached)."""
    return colorbar_with_ticks(cmap, COMPONENT_LABELS.get(component, component))


class ExplorerGui:
    """The widgets of one session, built in the given ``GuiApi``.

    Args:
        session: the session the widgets drive and show.
        gui: the client's (or the server's) viser ``GuiApi``.
        webgl_token: where given, a hidden element asks the browser for its WebGL
            renderer (see :mod:`sarr_viz.app.webgl`).
    """

    def __init__(self, session: Session, gui: Any, webgl_token: str | None = None) -> None:
        self.session = session
        self.gui = gui
        self._tls = threading.local()
        gui.configure_theme(control_width="large", show_logo=False, show_share_button=False, dark_mode=False)
        self.help = gui.add_markdown(HELP)
        if webgl_token is not None:
            gui.add_html(probe_html(webgl_token))
        self.error = gui.add_html("", visible=False)
        self.status = gui.add_markdown("", visible=False)  # the canvas notes, also here: never clipped nor under a toast
        self.inset = gui.add_image(np.full((8, 16, 3), 255, np.uint8), label=None, format="png", visible=False)
        self.inset_caption = gui.add_markdown("", visible=False)
        tabs = gui.add_tab_group()
        with tabs.add_tab("View"):
            self._build_view_tab()
        with tabs.add_tab("Inspect"):
            self.inspect_note = gui.add_markdown("Click a glyph or a grid point.")
            self.depth = gui.add_image(np.full((8, 16, 3), 255, np.uint8), label="depth: selected | canonic", format="png", visible=False)
            self.clear_sel = gui.add_button("Clear selection")
        with tabs.add_tab("Predictions"):
            self._build_predictions_tab()
        self._wire()
        session.changed.connect(lambda _what: self.sync())
        session.errored.connect(self.show_error)
        session.option_added.connect(self._add_option)
        session.predictions_changed.connect(self.show_predictions)
        session.instance_shown.connect(self.show_instance)
        self.sync()

    # -- building ------------------------------------------------------------------------
    def _build_view_tab(self) -> None:
        gui, s = self.gui, self.session
        st = s.settings
        with gui.add_folder("Scene view", expand_by_default=False):
            self.view_kind = gui.add_dropdown("Scene view", list(VIEW_LABELS.values()), initial_value=VIEW_LABELS[st.view], hint="Euler angles, or the sphere of viewing directions")
            self.psi = gui.add_slider("In-plane angle ψ (deg)", 0, 355, 5, float(st.psi), hint="the sphere's poses: rotation about the shown axis's direction")
            self.shown_axis = gui.add_dropdown("Shown axis", list(SHOWN_AXES), initial_value=st.shown_axis, hint="the model axis whose direction the sphere shows (main: the group's)")
        with gui.add_folder(OPEN_FOLDER):  # the only folder open at first: what to explore
            classes = CLASS_OPTIONS if st.sym in CLASS_OPTIONS else (*CLASS_OPTIONS, st.sym)
            self.cls = gui.add_dropdown("Class", classes, initial_value=st.sym, hint="T-LESS, ITODD and primitive classes; group:… any rotation group")
            self.kappa = gui.add_text("Custom κ", "1,1,6", hint="kappa_x,kappa_y,kappa_z: integers >= 1 or inf")
            self.kappa_apply = gui.add_button("Use custom κ")
            self.group_text = gui.add_text("Group spec", "T@0.1,0.2,0.3", hint="C<n>, D<n>, T, O, I, Cinf, Dinf, SO3, optionally @rx,ry,rz (frame, radians) or @axis=x,y,z")
            self.group_apply = gui.add_button("Use group")
            self.cls_note = gui.add_markdown("")
        with gui.add_folder("Object", expand_by_default=False):
            objects = s.model.object_names()
            objects = objects if st.obj in objects else [*objects, st.obj]
            self.obj = gui.add_dropdown("Glyph", objects, initial_value=st.obj, hint="auto: the class's own glyph")
            self.upload = gui.add_upload_button("Upload mesh", hint=f"{MESH_TYPES} (max {format_mib(MAX_UPLOAD_BYTES)})", icon=None)
            self.use_detected_group = gui.add_button("Use detected group", visible=False, hint="explore the upload with the whole rotation group detected on it")
            self.use_detected = gui.add_button("Use detected κ", visible=False, hint="explore the upload with the kappa detected on it (it is the whole group)")
            self.obj_note = gui.add_markdown("")
            self.sweep_plot = gui.add_image(np.full((8, 16, 3), 255, np.uint8), label=None, format="png", visible=False)
            self.sweep_note = gui.add_markdown("", visible=False)
        with gui.add_folder("Grid and colours", expand_by_default=False):
            self.space = gui.add_dropdown("Space", list(SPACE_STEPS), initial_value=st.space)
            self.step = gui.add_dropdown("Step", [_step_label(x) for x in SPACE_STEPS[st.space]], initial_value=_step_label(st.step))
            self.component = gui.add_dropdown("Component", list(s.choice.components), initial_value=st.component, hint="SARR (s_…, c_…) or harmonic embedding (h:…) components")
            self.cmap = gui.add_dropdown("Colormap", list(COLORMAPS), initial_value=st.cmap, hint="no cyclic maps: −1 and +1 must differ")
        with gui.add_folder("Glyphs and display", expand_by_default=False):
            self.sparsity = [gui.add_slider(f"Glyph every n-th {name}", 1, 12, 1, int(v)) for name, v in zip(("α", "β", "γ"), st.sparsity)]
            self.glyph_pose = gui.add_dropdown("Glyph pose", ["raw", "canonic"], initial_value=st.glyph_pose)
            self.toggles: dict[Part, Any] = {
                "points": gui.add_checkbox("Points", st.show_points),
                "glyphs": gui.add_checkbox("Glyphs", st.show_glyphs),
                "glyph_axes": gui.add_checkbox("Glyph axes", st.show_glyph_axes),
                "axes": gui.add_checkbox("Axes and grid", st.show_axes),
                "boundaries": gui.add_checkbox("Symmetry boundaries", st.show_boundaries),
                "orbit": gui.add_checkbox("Orbit ghosts (all R·g)", st.show_orbit, hint="the selected pose's orbit as translucent glyphs"),
            }
            self.reset_cam = gui.add_button("Reset camera")
            self.front_cam = gui.add_button("Front view (α–γ)", hint="flat alpha-gamma view, as the paper's Fig. 2 (sphere: along +y)")
        with gui.add_folder("Check (P2 / P4)", expand_by_default=False):
            self.check = gui.add_checkbox("Highlight violations", st.check, hint="what `sarr-viz check` finds on this grid")
            self.check_note = gui.add_markdown("")
        # The colour bar and its legend outside the folders: the colours are read with every folder closed.
        self.colorbar = gui.add_image(colorbar_for(st.cmap, st.component), label=None, format="png")
        self.legend = gui.add_markdown("")
        self.renderer_note = gui.add_markdown("")

    def _build_predictions_tab(self) -> None:
        gui, model = self.gui, self.session.model
        root = model.files.data_root
        self.paths_note = gui.add_markdown(
            "Relative paths start at the data root "
            + (f"`{escape(str(root))}`" if root else "(none given: start the server with `--data-root DIR`, or type absolute paths)")
            + "."
        )
        self.gt = gui.add_text("Ground truth CSV", "")
        self.pred = gui.add_text("Prediction CSV", "")
        self.dataset = gui.add_dropdown("Classes", ["tless", "itodd", "class map file"], initial_value="tless")
        self.classes = gui.add_text("Class map JSON", "", visible=False)
        self.models = gui.add_text("Models folder", "", hint="BOP models/ with obj_XXXXXX.ply (optional)")
        self.targets = gui.add_text("Targets JSON", "", hint="BOP test_targets_*.json: score only the instances it lists (optional)")
        self.pred_mesh = gui.add_dropdown(
            "Mesh without models", ["class glyph", *model.object_names()[1:]], initial_value="class glyph",
            hint="what to draw for objects not in the models folder",
        )
        self.load = gui.add_button("Load")
        self.filter = gui.add_dropdown("Show", ["all"], initial_value="all", disabled=True, hint="one class or one object")
        self.rank = gui.add_number("Rank (1 = worst)", 1, min=1, step=1, disabled=True)
        self.instances = gui.add_dropdown("Instance", ["(none)"], initial_value="(none)", disabled=True)
        self.lenient = gui.add_checkbox("Lenient read", False, hint="read headerless files, score malformed rows 180°, ignore malformed t/score/time; lists what it let through")
        self.all_points = gui.add_checkbox("All instances in the view", False, hint="Euler box: at their Euler angles (so3 shows the whole box); sphere: their shown axis's direction")
        self.pred_note = gui.add_markdown("")
        self._build_overlay_controls()

    def _build_overlay_controls(self) -> None:
        """The "all instances" overlay: colour, colour bar, cap, error range, sizes and what is shown."""
        gui, s = self.gui, self.session
        self.overlay_color = gui.add_dropdown("Colour lines by", list(OVERLAY_COLOR_LABELS.values()), initial_value=OVERLAY_COLOR_LABELS["dG"],
                                              hint="d_G: the symmetry-aware distance (what looks wrong); e: the raw error against the canonic GT")
        self.overlay_cap = gui.add_number("Draw at most", s.overlay_cap, min=1, step=100, hint="instances drawn; a fixed sample above it")
        self.overlay_range = gui.add_multi_slider("Error range (°)", min=0.0, max=180.0, step=1.0, initial_value=s.overlay_range,
                                                  hint="only instances whose coloured error lies in this range")
        self.overlay_points = gui.add_slider("Point size", min=0.2, max=4.0, step=0.1, initial_value=s.overlay_point_scale)
        self.overlay_lines = gui.add_slider("Line width", min=0.5, max=6.0, step=0.5, initial_value=s.overlay_line_width)
        lo, hi = ERROR_RANGE_DEG
        self.overlay_bar = gui.add_image(error_colorbar("d_G"), label=None, format="png")
        self._bar_sent = "d_G"  # the colour bar's error (viser encodes a PNG on every assignment)
        self.pred_legend = gui.add_markdown(
            f"All instances: canonic GT green, prediction blue, the line between them coloured by the error "
            f"({ERROR_CMAP}: dark {lo:g}° → yellow ≥ {hi:g}°; the shortest way in the Euler box, a great-circle arc on the sphere); "
            "the selected instance ringed in magenta."
        )
        self.overlay_status = gui.add_markdown("")
        self._build_track_controls()

    def _build_track_controls(self) -> None:
        """A track over the frames of a scene (sarr-viz track), in the sphere view."""
        gui = self.gui
        self.track_scene = gui.add_number("Track: scene", 1, min=0, step=1, hint="a scene_id of the prediction file")
        self.track_obj = gui.add_number("Track: object", 1, min=0, step=1, hint="an obj_id in that scene")
        self.track_show = gui.add_button("Show track (sphere view)")
        self.track_frame = gui.add_slider("Track frame", min=0, max=1, step=1, initial_value=0, disabled=True,
                                          hint="the path up to this frame; its poses drawn large")
        self.track_clear = gui.add_button("Hide track", color="gray", disabled=True)
        self.track_note = gui.add_markdown("")

    # ------------------------------------------------------------------------------------
    def _quiet(self) -> bool:
        return bool(getattr(self._tls, "syncing", False))

    def _on(self, handle: Any, fn: Callable[[], Any]) -> None:
        """Register ``fn`` (no arguments) on a widget, skipping events caused by :meth:`sync`."""

        def cb(_event: Any) -> None:
            if self._quiet():
                return
            self.session.guarded(fn)

        if hasattr(handle, "on_upload"):
            handle.on_upload(cb)
        elif hasattr(handle, "on_click") and not hasattr(handle, "on_update"):
            handle.on_click(cb)
        else:
            handle.on_update(cb)

    def _wire(self) -> None:
        s = self.session
        self._on(self.cls, lambda: s.set_class(self.cls.value))
        self._on(self.kappa_apply, lambda: s.set_kappa(self.kappa.value))
        self._on(self.group_apply, lambda: s.set_group(self.group_text.value))
        self._on(self.use_detected_group, s.use_detected_group)
        self._on(self.view_kind, lambda: s.set_view(next(k for k, v in VIEW_LABELS.items() if v == self.view_kind.value)))
        self._on(self.psi, lambda: s.set_psi(float(self.psi.value)))
        self._on(self.shown_axis, lambda: s.set_shown_axis(self.shown_axis.value))
        self._on(self.obj, lambda: s.set_object(self.obj.value))
        self._on(self.upload, lambda: s.upload_mesh(self.upload.value.name, self.upload.value.content))
        self._on(self.use_detected, s.use_detected_kappa)
        self._on(self.space, lambda: self._request_space(self.space.value, None))
        self._on(self.step, lambda: self._request_space(s.settings.space, float(self.step.value.rstrip("°"))))
        self._on(self.component, lambda: s.set_component(self.component.value))
        self._on(self.cmap, lambda: s.set_cmap(self.cmap.value))
        for sl in self.sparsity:
            self._on(sl, lambda: s.set_sparsity([h.value for h in self.sparsity]))
        self._on(self.glyph_pose, lambda: s.set_glyph_pose(self.glyph_pose.value))
        for part, box in self.toggles.items():
            self._on(box, functools.partial(self._toggle, part, box))
        self._on(self.reset_cam, s.reset_camera)
        self._on(self.front_cam, s.front_view)
        self._on(self.check, lambda: s.set_check(self.check.value))
        self._on(self.clear_sel, lambda: s.select(None))
        self._on(self.dataset, self._dataset_changed)
        self.load.on_click(lambda _e: self._load_predictions())
        self._on(self.filter, lambda: s.set_prediction_filter(self.filter.value))
        self._on(self.instances, self._instance_changed)
        self._on(self.rank, lambda: s.select_instance(int(self.rank.value) - 1))
        self._on(self.all_points, lambda: s.show_all_instances(self.all_points.value))
        self._on(self.overlay_color, lambda: s.set_overlay(color_by=next(k for k, v in OVERLAY_COLOR_LABELS.items() if v == self.overlay_color.value)))
        self._on(self.overlay_cap, lambda: s.set_overlay(cap=int(self.overlay_cap.value)))
        self._on(self.overlay_range, lambda: s.set_overlay(error_range=tuple(self.overlay_range.value)))
        self._on(self.overlay_points, lambda: s.set_overlay(point_scale=float(self.overlay_points.value)))
        self._on(self.overlay_lines, lambda: s.set_overlay(line_width=float(self.overlay_lines.value)))
        self._on(self.track_show, lambda: s.show_track(int(self.track_scene.value), int(self.track_obj.value)))
        self._on(self.track_frame, lambda: s.set_track_frame(int(self.track_frame.value)))
        self._on(self.track_clear, s.clear_track)

    def _toggle(self, part: Part, box: Any) -> None:
        self.session.set_visible(part, bool(box.value))

    def _request_space(self, space: str, step: float | None) -> None:
        """Switch grids; above the point budget, ask first (the browser gets only part)."""
        s = self.session
        st = s.checked_step(space, step)
        n, drawn = s.grid_size(space, st)
        if n <= s.model.point_budget:
            s.set_space(space, st)
            return
        modal = self.gui.add_modal("Large grid")
        with modal:
            self.gui.add_markdown(
                f"**{space} at {st:g}° has {n:,} poses**, more than the {s.model.point_budget:,} points this server "
                f"sends a browser (software WebGL stalls on more). The explorer computes all of them (colours, check, "
                f"inspect) but draws only the **{drawn:,} on the faces of the Euler box**."
            )
            go = self.gui.add_button("Draw the faces")
            cancel = self.gui.add_button("Cancel", color="gray")
        self.budget_modal = modal

        def confirm(_e: Any) -> None:
            modal.close()
            s.guarded(lambda: s.set_space(space, st))

        def back(_e: Any) -> None:
            modal.close()
            self.sync()

        go.on_click(confirm)
        cancel.on_click(back)

    def _dataset_changed(self) -> None:
        self.classes.visible = self.dataset.value == "class map file"

    def _load_predictions(self) -> None:
        s = self.session
        self.pred_note.content = "loading…"
        use_map = self.dataset.value == "class map file"
        ps = s.guarded(
            lambda: s.load_predictions(
                self.gt.value,
                self.pred.value,
                dataset=None if use_map else self.dataset.value,
                classes=self.classes.value if use_map else None,
                models=self.models.value or None,
                obj=None if self.pred_mesh.value == "class glyph" else self.pred_mesh.value,
                targets=self.targets.value or None,
                lenient=bool(self.lenient.value),
            )
        )
        if ps is None:
            self.pred_note.content = "Load failed: see the error at the top of the panel." + (
                f"\n\nStill shown: {s.predictions.summary_markdown(s.prediction_filter)}" if s.predictions is not None else ""
            )

    def _instance_changed(self) -> None:
        label = self.instances.value
        if label.startswith("#"):
            self.session.select_instance(int(label[1:].split(":", 1)[0]) - 1)

    # ------------------------------------------------------------------------------------
    def _add_option(self, item: tuple[str, str]) -> None:
        kind, name = item
        handle = self.cls if kind == "class" else self.obj
        if name not in handle.options:
            self._set_quiet(lambda: setattr(handle, "options", (*handle.options, name)))

    def _set_quiet(self, fn: Callable[[], Any]) -> None:
        self._tls.syncing = True
        try:
            fn()
        finally:
            self._tls.syncing = False

    def show_error(self, message: str | None) -> None:
        if message is None:
            self.error.visible = False
            self.error.content = ""
        else:
            self.error.content = wrap_error(message)
            self.error.visible = True

    def sync(self) -> None:
        """Write the session's settings and results into the widgets (quietly)."""
        with self.session.lock:
            self._set_quiet(self._sync)

    def _sync(self) -> None:
        self._sync_view()
        self._sync_class()
        self._sync_object()
        self._sync_grid()
        self._sync_glyphs()
        self._sync_check()
        self._sync_inspect()
        self._sync_inset()
        self._sync_predictions()
        self._sync_status()
        r = self.session.renderer
        if r is not None:
            mode = "software (environment lighting off)" if is_software_renderer(r) else "GPU"
            self.renderer_note.content = f"<small>WebGL: {escape(r)} — {mode}</small>"

    def _sync_status(self) -> None:
        """The shown view's canvas notes as a status line at the top of the panel (row order)."""
        view = self.session.view
        texts = [str(h.text) for _, h in sorted(view.notes.items(), key=lambda kv: getattr(kv[1], "row", 0)) if getattr(h, "text", "")]
        content = "<small>" + " · ".join(escape(t) for t in texts) + "</small>" if texts else ""
        if self.status.content != content:
            self.status.content = content
        self.status.visible = bool(texts)

    def _sync_view(self) -> None:
        st = self.session.settings
        self.view_kind.value = VIEW_LABELS[st.view]
        self.psi.value = float(st.psi)
        self.shown_axis.value = st.shown_axis
        on_sphere = st.view == "sphere"
        self.psi.disabled = not on_sphere
        self.shown_axis.disabled = not on_sphere

    def _sync_class(self) -> None:
        s = self.session
        st, choice = s.settings, s.choice
        if st.sym not in self.cls.options:
            self.cls.options = (*self.cls.options, st.sym)
        self.cls.value = st.sym
        typed = f"{s.kappa_message}\n\n" if s.kappa_message else ""
        space = f"\n\nclass's own space: `{choice.cls.space}`" if choice.cls is not None and not st.sym.startswith("group:") else ""
        self.cls_note.content = typed + choice_note(choice) + space

    def _sync_object(self) -> None:
        s = self.session
        st = s.settings
        if st.obj and st.obj not in self.obj.options:
            self.obj.options = (*self.obj.options, st.obj)
        if st.obj:
            self.obj.value = st.obj
        up = s.upload_info()
        detected = up is not None and up.detection is not None
        self.use_detected_group.visible = detected
        self.use_detected.visible = detected and bool(up.detection.kappa_exact)  # type: ignore[union-attr]
        g = s._glyph
        if up is not None:
            self.obj_note.content = upload_markdown(up.glyph.name[7:], len(up.glyph.faces), up.offset_mm, up.detection, up.detection_error) + (
                f"\n\nThe upload stays the glyph for every class (now **{escape(st.sym)}**); choose `auto` under Glyph for each class's own glyph."
            )
        elif g is not None:
            self.obj_note.content = f"`{g.name}` — {len(g.faces)} faces, radius {g.radius:.1f} mm ({escape(g.source)})"
        self._sync_sweep(up)

    def _sync_sweep(self, up: Any) -> None:
        """The upload's group vs tolerance plot (``app.sweepplot``), drawn once per upload."""
        steps = up.sweep if up is not None else None
        self.sweep_plot.visible = self.sweep_note.visible = bool(steps)
        if steps and getattr(self, "_sweep_shown", None) is not steps:
            self.sweep_plot.image = sweep_image(steps)
            self.sweep_note.content = "Group vs tolerance (`detect --sweep`): " + escape(sweep_caption(steps))
            self._sweep_shown = steps

    def _sync_grid(self) -> None:
        s = self.session
        st = s.settings
        self.space.value = st.space
        steps = [_step_label(x) for x in SPACE_STEPS[st.space]]
        if tuple(steps) != tuple(self.step.options):
            self.step.options = steps
        self.step.value = _step_label(st.step)
        comps = tuple(s.choice.components)
        if comps != tuple(self.component.options):
            self.component.options = comps
        self.component.value = st.component
        self.cmap.value = st.cmap
        if getattr(self, "_cbar_key", None) != (st.cmap, st.component):
            self.colorbar.image = colorbar_for(st.cmap, st.component)
            self._cbar_key = (st.cmap, st.component)
        lay = s.layout
        drawn = len(s.euler.drawn)
        shown = "" if drawn >= len(lay) else f" ({drawn:,} drawn: the faces of the box)"
        text = f"Euler box: {len(lay):,} poses on `{lay.grid.name}`{shown}, {len(s.euler.glyph_index)} glyphs"
        if s.sphere is not None:
            text += f"; sphere: {len(s.sphere.layout):,} directions, {len(s.sphere.glyph_index)} glyphs"
        self.legend.content = text + f". Orbit ghosts are tinted by their in-plane angle ({HUE_CMAP}, cyclic)."

    def _sync_glyphs(self) -> None:
        s = self.session
        st = s.settings
        for h, v, flat in zip(self.sparsity, st.sparsity, s.layout.flat):
            h.value = int(v)
            h.disabled = bool(flat)
        self.glyph_pose.value = st.glyph_pose
        for part, box in self.toggles.items():
            box.value = bool(getattr(st, f"show_{part}"))

    def _sync_check(self) -> None:
        s = self.session
        choice = s.choice
        self.check.value = s.settings.check
        self.check.disabled = choice.cls is None
        if choice.cls is None:
            self.check_note.content = f"The check measures SARR on the grid; {choice.group.type_name} has no kappa."
        else:
            self.check_note.content = check_summary(s.check_counts if s.settings.check else {}, s.check_running)

    def _sync_inspect(self) -> None:
        s = self.session
        if s.info is None:
            self.inspect_note.content = "Click a glyph or a grid point."
            self.depth.visible = False
            return
        stacks = s.orbit_stacks if s.settings.view == "sphere" else []
        text = pose_markdown(s.info, s.choice) + "\n\n" + orbit_note(s.choice, s.orbit_shown, stacks)
        if s.why:
            text += "\n\n" + s.why
        elif s.settings.check and s.check_counts:
            text += "\n\nP2 and P4 hold at this pose."
        if s.depth_rgb is not None:
            if s.depth_rgb is not getattr(self, "_depth_sent", None):  # viser encodes a PNG on every assignment
                self.depth.image = self._depth_sent = s.depth_rgb
            # A group without a kappa has no canonic pose: the right image is the orbit member nearest the identity.
            label = "depth: selected | canonic" if s.info.sarr is not None else "depth: selected | nearest the identity"
            if self.depth.label != label:
                self.depth.label = label
            self.depth.visible = True
        else:
            self.depth.visible = False
            if s.depth_error:
                text += f"\n\n(no depth image: {escape(s.depth_error)})"
        self.inspect_note.content = text

    def _sync_inset(self) -> None:
        s = self.session
        has = s.inset_rgb is not None and (s.info is not None or s.prediction_selected is not None)
        if has:
            if s.inset_rgb is not getattr(self, "_inset_sent", None):  # a new image only when the session made one
                self.inset.image = self._inset_sent = s.inset_rgb
            self.inset_caption.content = f"<small>{escape(s.inset_caption)}</small>"
        self.inset.visible = has
        self.inset_caption.visible = has

    def _sync_overlay(self) -> None:
        s = self.session
        ov = s.overlay
        shown = ov.color_by if ov is not None else s.overlay_color
        if self.overlay_color.value != OVERLAY_COLOR_LABELS[shown]:
            self.overlay_color.value = OVERLAY_COLOR_LABELS[shown]
        bar = "d_G" if shown == "dG" else "e"
        if bar != self._bar_sent:  # also when the user picked the colouring (the dropdown already shows it)
            self.overlay_bar.image = error_colorbar(bar)
            self._bar_sent = bar
        self.overlay_cap.value = s.overlay_cap
        self.overlay_range.value = s.overlay_range
        if ov is None:
            self.overlay_status.content = ""
            return
        what = "d_G" if ov.color_by == "dG" else "e"
        lo, hi = ov.error_range
        self.overlay_status.content = f"**All instances: {ov.message}**, {what} in {lo:g}–{hi:g}° ({s.prediction_filter})."

    def _sync_track(self) -> None:
        s = self.session
        path = s.track
        self.track_clear.disabled = path is None
        self.track_frame.disabled = path is None
        if path is None:
            self.track_note.content = ""
            return
        frames = s.track_frames()
        self.track_frame.max = max(1, len(frames) - 1)
        self.track_frame.value = s.track_frame
        now = int(frames[s.track_frame])
        upto = path.im_id <= now
        raw, after = int((path.flips & upto).sum()), int((path.tracked_flips & upto).sum())
        self.track_note.content = (
            f"**Track: scene {path.scene_id}, obj {path.obj_id}** ({path.class_name}): {len(path.im_id)} poses in {path.n_tracks} "
            f"track{'' if path.n_tracks == 1 else 's'} over {len(frames)} frames; frame {s.track_frame + 1}/{len(frames)} (im_id {now}). "
            f"Flips so far: raw {raw}, tracked {after}. Grey: raw, orange: tracked (spokes: in-plane angle)."
        )

    def _sync_predictions(self) -> None:
        s = self.session
        self.all_points.value = s.show_all
        self._sync_overlay()
        self._sync_track()
        ps = s.predictions
        if ps is None:
            return
        self.filter.value = s.prediction_filter
        if s.prediction_selected is not None:
            self.rank.value = s.prediction_selected + 1
        parts = [ps.summary_markdown(s.prediction_filter)]
        if s.prediction_message:
            parts.append(f"⚠ {s.prediction_message}")
        if s.prediction_selected is not None and ps.count(s.prediction_filter):
            parts.append(ps.instance(s.prediction_selected, s.prediction_filter).markdown())
        self.pred_note.content = "\n\n".join(parts)

    # -- predictions -----------------------------------------------------------------------
    def show_predictions(self, ps: PredictionSet) -> None:
        which = self.session.prediction_filter
        labels = ps.labels(0, which)

        def apply() -> None:
            self.gt.value = str(ps.gt_path)
            self.pred.value = str(ps.pred_path)
            options = ps.filters()
            if tuple(options) != tuple(self.filter.options):
                self.filter.options = options
            self.filter.value = which
            self.filter.disabled = False
            self.instances.options = labels if labels else ["(none)"]
            self.instances.value = labels[0] if labels else "(none)"
            self.instances.disabled = not labels
            self.rank.value = 1
            self.rank.disabled = not labels

        self._set_quiet(apply)
        self.pred_note.content = ps.summary_markdown(which)

    def show_instance(self, inst: Instance) -> None:
        s = self.session
        ps = s.predictions

        def apply() -> None:
            if ps is not None and inst.label not in self.instances.options:
                self.instances.options = ps.labels(inst.rank, s.prediction_filter)
            self.instances.value = inst.label
            self.rank.value = inst.rank + 1

        self._set_quiet(apply)
