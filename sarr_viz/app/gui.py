"""The explorer's control panel (viser widgets), one per client.

Widgets call the :class:`~sarr_viz.app.session.Session` API from viser's thread pool
(plain ``def`` callbacks, never ``async``: an async callback would block every client).
Each callback reads the widget's *current* value when it runs, so a burst of slider
events ends on the last value.  :meth:`ExplorerGui.sync` writes the session's state back
into the widgets (e.g. after an API call) without re-triggering the callbacks.
"""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from ..colors import COLORMAPS, colorbar_image
from ..sarr import COMPONENTS
from ..symmetry import ALL_CLASSES
from .state import SPACE_STEPS

if TYPE_CHECKING:  # pragma: no cover
    from .session import Session

__all__ = ["ExplorerGui", "CLASS_OPTIONS", "HELP"]

CLASS_OPTIONS = tuple(ALL_CLASSES)
COMPONENT_LABELS = {c: c.replace("alpha", "α").replace("beta", "β").replace("gamma", "γ") for c in COMPONENTS}
SPACE_LABELS = {"T": "T (T-LESS view sphere)", "T1": "T1", "T2": "T2", "so3": "SO(3) Euler grid"}
HELP = (
    "**SARR explorer.** Every point is a rotation on the grid, placed at its Euler "
    "angles (α, β, γ in degrees) and coloured by one SARR component. Glyphs show the "
    "object in the pose of their grid point: poses that look the same get the same "
    "colour. Click a glyph or a point to inspect it."
)


def _step_label(step: float) -> str:
    return f"{step:g}°"


class ExplorerGui:
    """The widgets of one session, built in the given ``GuiApi``."""

    def __init__(self, session: "Session", gui: Any) -> None:
        self.session = session
        self.gui = gui
        self._tls = threading.local()
        st = session.settings
        model = session.model
        gui.configure_theme(control_width="large", show_logo=False, show_share_button=False, dark_mode=False)

        self.help = gui.add_markdown(HELP)
        self.error = gui.add_markdown("", visible=False)
        tabs = gui.add_tab_group()
        with tabs.add_tab("View"):
            with gui.add_folder("Symmetry class"):
                classes = CLASS_OPTIONS if st.sym in CLASS_OPTIONS else (*CLASS_OPTIONS, st.sym)
                self.cls = gui.add_dropdown("Class", classes, initial_value=st.sym, hint="T-LESS, ITODD and primitive classes")
                self.kappa = gui.add_text("Custom κ", "1,1,6", hint="kappa_x,kappa_y,kappa_z: integers >= 1 or inf")
                self.kappa_apply = gui.add_button("Use custom κ")
                self.cls_note = gui.add_markdown("")
            with gui.add_folder("Object"):
                objects = model.object_names()
                objects = objects if st.obj in objects else [*objects, st.obj]
                self.obj = gui.add_dropdown("Glyph", objects, initial_value=st.obj, hint="auto: the class's own glyph")
                self.upload = gui.add_upload_button("Upload mesh", hint="PLY, OBJ, STL, OFF, GLB (max 32 MB)", icon=None)
                self.obj_note = gui.add_markdown("")
            with gui.add_folder("Grid and colours"):
                self.space = gui.add_dropdown("Space", list(SPACE_STEPS), initial_value=st.space)
                self.step = gui.add_dropdown("Step", [_step_label(s) for s in SPACE_STEPS[st.space]], initial_value=_step_label(st.step))
                self.component = gui.add_dropdown("Component", list(COMPONENTS), initial_value=st.component)
                self.cmap = gui.add_dropdown("Colormap", list(COLORMAPS), initial_value=st.cmap)
                self.colorbar = gui.add_image(colorbar_image(st.cmap, 256, 14), label=None, format="png")
                self.legend = gui.add_markdown("")
            with gui.add_folder("Glyphs and display"):
                self.sparsity = [
                    gui.add_slider(f"Glyph every n-th {name}", 1, 12, 1, int(v))
                    for name, v in zip(("α", "β", "γ"), st.sparsity)
                ]
                self.glyph_pose = gui.add_dropdown("Glyph pose", ["raw", "canonic"], initial_value=st.glyph_pose)
                self.toggles = {
                    "points": gui.add_checkbox("Points", st.show_points),
                    "glyphs": gui.add_checkbox("Glyphs", st.show_glyphs),
                    "glyph_axes": gui.add_checkbox("Glyph axes", st.show_glyph_axes),
                    "axes": gui.add_checkbox("Axes and grid", st.show_axes),
                    "boundaries": gui.add_checkbox("Symmetry boundaries", st.show_boundaries),
                }
            with gui.add_folder("Check (P2 / P4)"):
                self.check = gui.add_checkbox("Highlight violations", st.check, hint="what `sarr-viz check` finds on this grid")
                self.check_note = gui.add_markdown("")
        with tabs.add_tab("Inspect"):
            self.inspect_note = gui.add_markdown("Click a glyph or a grid point.")
            self.depth = gui.add_image(np.full((8, 16, 3), 255, np.uint8), label="depth: selected | canonic", format="png", visible=False)
            self.clear_sel = gui.add_button("Clear selection")
        with tabs.add_tab("Predictions"):
            root = model.files.data_root
            gui.add_markdown(
                "Paths are relative to the data root"
                + (f" `{root}`" if root else " (none: start with `--data-root DIR`)")
                + "."
            )
            self.gt = gui.add_text("Ground truth CSV", "")
            self.pred = gui.add_text("Prediction CSV", "")
            self.dataset = gui.add_dropdown("Classes", ["tless", "itodd", "class map file"], initial_value="tless")
            self.classes = gui.add_text("Class map JSON", "", visible=False)
            self.models = gui.add_text("Models folder", "", hint="BOP models/ with obj_XXXXXX.ply (optional)")
            self.pred_mesh = gui.add_dropdown(
                "Mesh without models", ["class glyph", *model.object_names()[1:]], initial_value="class glyph",
                hint="what to draw for objects not in the models folder",
            )
            self.load = gui.add_button("Load")
            self.rank = gui.add_number("Rank (1 = worst)", 1, min=1, max=1, step=1, disabled=True)
            self.instances = gui.add_dropdown("Instance", ["(none)"], initial_value="(none)", disabled=True)
            self.all_points = gui.add_checkbox("All instances in Euler space", False, hint="they spread over SO(3): the so3 space shows the whole box")
            self.pred_note = gui.add_markdown("")

        self._wire()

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
        self.kappa_apply.on_click(lambda _e: s.guarded(lambda: s.set_kappa(self.kappa.value)))
        self._on(self.obj, lambda: s.set_object(self.obj.value))
        self._on(self.upload, lambda: s.upload_mesh(self.upload.value.name, self.upload.value.content))
        self._on(self.space, lambda: s.set_space(self.space.value))
        self._on(self.step, lambda: s.set_space(s.settings.space, float(self.step.value.rstrip("°"))))
        self._on(self.component, lambda: s.set_component(self.component.value))
        self._on(self.cmap, lambda: s.set_cmap(self.cmap.value))
        for sl in self.sparsity:
            self._on(sl, lambda: s.set_sparsity([h.value for h in self.sparsity]))
        self._on(self.glyph_pose, lambda: s.set_glyph_pose(self.glyph_pose.value))
        for part, box in self.toggles.items():
            self._on(box, lambda part=part, box=box: s.set_visible(part, box.value))
        self._on(self.check, self._check_changed)
        self.clear_sel.on_click(lambda _e: s.guarded(lambda: s.select(None)))
        self._on(self.dataset, self._dataset_changed)
        self.load.on_click(lambda _e: s.guarded(self._load_predictions))
        self._on(self.instances, self._instance_changed)
        self._on(self.rank, lambda: s.select_instance(int(self.rank.value) - 1))
        self._on(self.all_points, lambda: s.show_all_instances(self.all_points.value))

    def _check_changed(self) -> None:
        if self.check.value:
            # The check of a 5 deg SO(3) grid takes seconds: say so before it starts.
            self.check_note.content = f"running the P1-P4 check on {self.session.layout.grid.name}…"
        self.session.set_check(self.check.value)

    def _dataset_changed(self) -> None:
        self.classes.visible = self.dataset.value == "class map file"

    def _load_predictions(self) -> None:
        s = self.session
        self.pred_note.content = "loading…"
        use_map = self.dataset.value == "class map file"
        ps = s.load_predictions(
            self.gt.value,
            self.pred.value,
            dataset=None if use_map else self.dataset.value,
            classes=self.classes.value if use_map else None,
            models=self.models.value or None,
            obj=None if self.pred_mesh.value == "class glyph" else self.pred_mesh.value,
        )
        if self.all_points.value:
            s.show_all_instances(True)
        return ps

    def _instance_changed(self) -> None:
        label = self.instances.value
        if label.startswith("#"):
            self.session.select_instance(int(label[1:].split(":", 1)[0]) - 1)

    # ------------------------------------------------------------------------------------
    def add_class_option(self, name: str) -> None:
        if name not in self.cls.options:
            self._set_quiet(lambda: setattr(self.cls, "options", (*self.cls.options, name)))

    def add_object_option(self, key: str) -> None:
        if key not in self.obj.options:
            self._set_quiet(lambda: setattr(self.obj, "options", (*self.obj.options, key)))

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
            self.error.content = f"<span style='color:#c0002a'>**Error:** {_escape(message)}</span>"
            self.error.visible = True

    def sync(self) -> None:
        """Write the session's settings and results into the widgets (quietly)."""
        self._set_quiet(self._sync)

    def _sync(self) -> None:
        from .session import kappa_note

        s = self.session
        st = s.settings
        sym = s.sym
        if st.sym not in self.cls.options:
            self.cls.options = (*self.cls.options, st.sym)
        self.cls.value = st.sym
        self.cls_note.content = kappa_note(sym) + f"\n\nclass's own space: `{sym.space}`"
        if st.obj and st.obj not in self.obj.options:
            self.obj.options = (*self.obj.options, st.obj)
        if st.obj:
            self.obj.value = st.obj
        g = s._glyph
        if g is not None:
            self.obj_note.content = f"`{g.name}` — {len(g.faces)} faces, radius {g.radius:.1f} mm ({_escape(g.source)})"
        self.space.value = st.space
        steps = [_step_label(x) for x in SPACE_STEPS[st.space]]
        if tuple(steps) != tuple(self.step.options):
            self.step.options = steps
        self.step.value = _step_label(st.step)
        self.component.value = st.component
        if self.cmap.value != st.cmap or getattr(self, "_cbar_cmap", None) != st.cmap:
            self.colorbar.image = colorbar_image(st.cmap, 256, 14)
            self._cbar_cmap = st.cmap
        self.cmap.value = st.cmap
        comp = COMPONENT_LABELS[st.component]
        lay = s.layout
        self.legend.content = (
            f"<div style='display:flex;justify-content:space-between;font-size:0.8em'>"
            f"<span>−1</span><span>{comp}</span><span>+1</span></div>\n\n"
            f"{len(lay):,} poses on `{lay.grid.name}`, {len(s.view.glyph_index)} glyphs"
        )
        for h, v, flat in zip(self.sparsity, st.sparsity, lay.flat):
            h.value = int(v)
            h.disabled = bool(flat)
        self.glyph_pose.value = st.glyph_pose
        for part, box in self.toggles.items():
            box.value = bool(getattr(st, f"show_{part}"))
        self.check.value = st.check
        if st.check and s.check_counts:
            c = s.check_counts
            self.check_note.content = (
                f"P2 (uniqueness) violated at **{c['p2']:,}** of {c['n']:,} poses (red); "
                f"P4 (continuity) at **{c['p4']:,}** (orange); {c['gimbal']:,} poses at gimbal lock."
            )
        else:
            self.check_note.content = "Off. Turn on to colour the poses where P2 or P4 fails."
        self._sync_inspect()

    def _sync_inspect(self) -> None:
        from .inspect import pose_markdown

        s = self.session
        if s.info is None:
            self.inspect_note.content = "Click a glyph or a grid point."
            self.depth.visible = False
            return
        self.inspect_note.content = pose_markdown(s.info, s.sym)
        if s.depth_rgb is not None:
            self.depth.image = s.depth_rgb
            self.depth.visible = True
        else:
            err = getattr(s, "depth_error", None)
            self.depth.visible = False
            if err:
                self.inspect_note.content += f"\n\n(no depth image: {_escape(err)})"

    # -- predictions -----------------------------------------------------------------------
    def show_predictions(self, ps: Any) -> None:
        labels = ps.labels(0)

        def apply() -> None:
            self.gt.value = str(ps.gt_path)
            self.pred.value = str(ps.pred_path)
            self.instances.options = labels if labels else ["(none)"]
            self.instances.value = labels[0] if labels else "(none)"
            self.instances.disabled = not labels
            self.rank.max = max(1, len(ps))
            self.rank.value = 1
            self.rank.disabled = not labels

        self._set_quiet(apply)
        self.pred_note.content = ps.summary_markdown()

    def show_instance(self, inst: Any) -> None:
        ps = self.session.predictions

        def apply() -> None:
            lab = inst.label
            if lab not in self.instances.options and ps is not None:
                self.instances.options = ps.labels(inst.rank)
            self.instances.value = lab
            self.rank.value = inst.rank + 1

        self._set_quiet(apply)
        self.pred_note.content = (ps.summary_markdown() + "\n\n" if ps is not None else "") + inst.markdown()


def _escape(text: str) -> str:
    return str(text).replace("<", "&lt;").replace(">", "&gt;")
