"""One explorer session: the settings and scene of one browser client.

:class:`Session` owns one client's :class:`~sarr_viz.app.state.ViewSettings` and its views:
the Euler box (:class:`~sarr_viz.app.scene.EulerBoxView`, always built) and the sphere of
viewing directions (:class:`~sarr_viz.app.sphereview.SphereView`, built the first time it is
shown).  Both keep their nodes; switching views toggles visibility and the camera, and every
change (class, component, glyph, selection, predictions) reaches every built view.  Its
``set_*`` methods are the public API (the panel's callbacks call them; tests and ``apps/``
can too); each takes the session's lock, so viser's thread-pool callbacks never interleave
on one client.  The session never imports the panel: it tells listeners what changed
through :class:`~sarr_viz.app.events.Signal` callback lists (``session.changed.connect(cb)``),
as viser's handles do.

The session is the shared :class:`~sarr_viz.app.sessionstate.SessionState` plus five
collaborators, each owning its part of the state and holding a reference to the shared one:
``controls`` (:class:`~sarr_viz.app.controls.ViewControls`: the settings and views),
``check`` (:class:`~sarr_viz.app.checkoverlay.CheckOverlay`: the P2/P4 overlay),
``selection`` (:class:`~sarr_viz.app.selection.Selection`: the selected pose, inspect),
``preds`` (:class:`~sarr_viz.app.predpanel.PredictionsPanel`: predictions, overlay, tracks)
and ``camera`` (:class:`~sarr_viz.app.camera.CameraLights`: camera and lights).  The
session's methods delegate to them, and what they own reads on the session as before
(``session.selected``, ``session.predictions``, ``session.check_counts``, ...).

The symmetry is a :class:`~sarr_viz.app.choice.SymChoice`: a kappa class, or any rotation
group (a group without a kappa has no SARR, canonic pose, boundaries or check; its points
are coloured by the harmonic embedding).

A ``Session`` can also be bound to the server-wide scene (``client=None``): that is what
the API tests and the benchmark use, with no browser attached.  Such a session computes
the P2/P4 check inline; a browser session computes it in the background so the other
controls keep answering.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from ..symmetry import SymmetryClass
from ..track import TrackPath
from .camera import CameraLights, is_software_renderer
from .checkoverlay import CheckOverlay
from .choice import SymChoice
from .controls import SPACES_SHOWN, ViewControls
from .inspect import PoseInfo
from .model import Model
from .predictions import ColorBy, Instance, Overlay, PredictionSet
from .predpanel import PredictionsPanel
from .scene import Part, ViewNodes
from .selection import Selection
from .sessionstate import SessionState, UploadInfo
from .state import Glyph, ViewSettings

__all__ = ["Session", "UploadInfo", "SPACES_SHOWN", "is_software_renderer"]


def _owned(part: str, name: str) -> Any:
    """A read-only session attribute: collaborator ``part``'s ``name`` (as before the split)."""
    return property(lambda self: getattr(getattr(self, part), name), doc=f"``{part}.{name}``")


class Session(SessionState):
    """One client's view of the explorer.

    Args:
        model: the shared :class:`~sarr_viz.app.model.Model`.
        scene: viser ``SceneApi`` of the client (or of the server).
        client: the viser ``ClientHandle`` (None when bound to the server-wide scene).
        settings: the initial view (default: T-LESS class II on ``T``).
        initial_camera: the server's initial camera (headless sessions point it).

    Signals (callback lists; each callback gets one value):
        changed: what changed (``"view"``, ``"colors"``, ``"selection"``, ``"check"``,
            ``"check_ready"`` when a background check has been drawn, ...).
        errored: the error message shown, or None when it clears.
        option_added: ``(kind, name)`` for a new class (``"class"``) or object (``"object"``).
        predictions_changed: the loaded :class:`PredictionSet` (after a load or a filter).
        instance_shown: the :class:`Instance` now shown.
    """

    # What the collaborators own, read on the session as before the split.
    _check = _owned("check", "result")
    check_counts = _owned("check", "counts")
    check_running = _owned("check", "running")
    selected = _owned("selection", "selected")
    selected_R = _owned("selection", "selected_R")
    selected_label = _owned("selection", "selected_label")
    selected_direction = _owned("selection", "selected_direction")
    info = _owned("selection", "info")
    why = _owned("selection", "why")
    orbit_shown = _owned("selection", "orbit_shown")
    orbit_stacks = _owned("selection", "orbit_stacks")
    depth_rgb = _owned("selection", "depth_rgb")
    depth_error = _owned("selection", "depth_error")
    inset_rgb = _owned("selection", "inset_rgb")
    inset_caption = _owned("selection", "inset_caption")
    predictions = _owned("preds", "predictions")
    prediction_selected = _owned("preds", "prediction_selected")
    prediction_filter = _owned("preds", "prediction_filter")
    prediction_message = _owned("preds", "prediction_message")
    show_all = _owned("preds", "show_all")
    overlay_color = _owned("preds", "overlay_color")
    overlay_range = _owned("preds", "overlay_range")
    overlay_cap = _owned("preds", "overlay_cap")
    overlay_point_scale = _owned("preds", "overlay_point_scale")
    overlay_line_width = _owned("preds", "overlay_line_width")
    overlay = _owned("preds", "overlay")
    track = _owned("preds", "track")
    track_frame = _owned("preds", "track_frame")
    renderer = _owned("camera", "renderer")
    environment_on = _owned("camera", "environment_on")

    def __init__(
        self,
        model: Model,
        scene: Any,
        client: Any = None,
        settings: ViewSettings | None = None,
        initial_camera: Any = None,
    ) -> None:
        super().__init__(model, scene, client, settings, initial_camera)
        self.camera = CameraLights(self)
        self.check = CheckOverlay(self, after_apply=lambda: self.selection.refresh(scene=False))
        self.selection = Selection(self, self.check)
        self.preds = PredictionsPanel(self, self.selection, show_view=lambda kind: self.controls.set_view(kind))
        self.controls = ViewControls(self, self.camera, self.check, self.selection, self.preds)
        with self.lock:
            self.settings = self.settings.with_(component=self.choice.default_component(self.settings.component))
            self.camera.configure_lights()
            self.euler.active = self.settings.view == "euler"
            self.controls.rebuild_all()
            if self.settings.view == "sphere":
                self.controls.build_sphere()
            self.camera.point_camera()

    @property
    def _glyph(self) -> Glyph | None:
        """The glyph shown (:attr:`SessionState.shown_glyph`)."""
        return self.shown_glyph

    # ------------------------------------------------------------------------------------
    # the public API: each method delegates to the collaborator that owns it (the docstrings
    # are the collaborators', copied below the class)

    # colours of a view (CheckOverlay: the check fades and marks them)
    def point_colors(self, view: ViewNodes | None = None) -> np.ndarray:
        return self.check.point_colors(view)

    def glyph_colors(self, view: ViewNodes | None = None) -> np.ndarray:
        return self.check.glyph_colors(view)

    def violations(self, which: str) -> np.ndarray:
        return self.check.violations(which)

    # settings and views (ViewControls)
    def set_class(self, name: str) -> None:
        self.controls.set_class(name)

    def set_kappa(self, text: str, source: str = "typed") -> SymmetryClass:
        return self.controls.set_kappa(text, source)

    def set_group(self, text: str) -> SymChoice:
        return self.controls.set_group(text)

    def set_component(self, component: str) -> None:
        self.controls.set_component(component)

    def set_cmap(self, cmap: str) -> None:
        self.controls.set_cmap(cmap)

    def set_space(self, space: str, step: float | None = None) -> None:
        self.controls.set_space(space, step)

    def checked_step(self, space: str, step: float | None) -> float:
        return self.controls.checked_step(space, step)

    def set_view(self, kind: str) -> None:
        self.controls.set_view(kind)

    def set_psi(self, degrees: float) -> None:
        self.controls.set_psi(degrees)

    def set_shown_axis(self, axis: str) -> None:
        self.controls.set_shown_axis(axis)

    def set_object(self, obj: str) -> None:
        self.controls.set_object(obj)

    def upload_mesh(self, name: str, content: bytes) -> str:
        return self.controls.upload_mesh(name, content)

    def upload_info(self) -> UploadInfo | None:
        return self.controls.upload_info()

    def use_detected_kappa(self) -> SymmetryClass:
        return self.controls.use_detected_kappa()

    def use_detected_group(self) -> SymChoice:
        return self.controls.use_detected_group()

    def set_sparsity(self, sparsity: Sequence[int]) -> None:
        self.controls.set_sparsity(sparsity)

    def set_glyph_pose(self, mode: str) -> None:
        self.controls.set_glyph_pose(mode)

    def set_check(self, on: bool, wait: bool | None = None) -> dict[str, int]:
        return self.controls.set_check(on, wait)

    def set_visible(self, part: Part, on: bool) -> None:
        self.controls.set_visible(part, on)

    # camera and lights (CameraLights)
    def reset_camera(self) -> None:
        self.camera.reset_camera()

    def front_view(self) -> None:
        self.camera.front_view()

    def set_renderer(self, renderer: str) -> None:
        self.camera.set_renderer(renderer)

    # inspect (Selection)
    def select(self, index: int | None) -> PoseInfo | None:
        return self.selection.select(index)

    def select_pose(self, R: np.ndarray, label: str = "") -> PoseInfo | None:
        return self.selection.select_pose(R, label)

    def select_direction(self, index: int) -> PoseInfo | None:
        return self.selection.select_direction(index)

    def select_glyph(self, instance: int, view: ViewNodes | None = None) -> PoseInfo | None:
        return self.selection.select_glyph(instance, view)

    def select_ray(self, origin: Sequence[float], direction: Sequence[float]) -> int | None:
        return self.selection.select_ray(origin, direction)

    def on_scene_click(self, origin: Sequence[float], direction: Sequence[float]) -> None:
        self.selection.on_scene_click(origin, direction)

    def orbit_rotations(self) -> np.ndarray:
        return self.selection.orbit_rotations()

    # predictions, overlay and tracks (PredictionsPanel)
    def load_predictions(
        self,
        gt: str,
        pred: str,
        dataset: str | None = None,
        classes: str | None = None,
        models: str | None = None,
        obj: str | None = None,
        targets: str | None = None,
        lenient: bool = False,
    ) -> PredictionSet:
        return self.preds.load_predictions(gt, pred, dataset, classes, models, obj, targets, lenient)

    def show_prediction_set(self, ps: PredictionSet) -> PredictionSet:
        return self.preds.show_prediction_set(ps)

    def set_prediction_filter(self, which: str) -> int:
        return self.preds.set_prediction_filter(which)

    def select_instance(self, rank: int) -> Instance:
        return self.preds.select_instance(rank)

    def show_all_instances(self, on: bool) -> None:
        self.preds.show_all_instances(on)

    def set_overlay(
        self,
        color_by: ColorBy | None = None,
        error_range: tuple[float, float] | None = None,
        cap: int | None = None,
        point_scale: float | None = None,
        line_width: float | None = None,
    ) -> Overlay | None:
        return self.preds.set_overlay(color_by, error_range, cap, point_scale, line_width)

    def show_track(self, scene_id: int, obj_id: int, frame: int | None = None) -> TrackPath:
        return self.preds.show_track(scene_id, obj_id, frame)

    def track_frames(self) -> np.ndarray:
        return self.preds.track_frames()

    def set_track_frame(self, frame: int) -> TrackPath:
        return self.preds.set_track_frame(frame)

    def clear_track(self) -> None:
        self.preds.clear_track()

    def close(self) -> None:
        """Forget the client's state (called on disconnect)."""
        with self.lock:
            self.closed = True
            self.preds.predictions = None
            self.uploads.clear()


# Each delegating method carries the docstring of the method it calls.
for _cls, _names in (
    (CheckOverlay, ("point_colors", "glyph_colors", "violations")),
    (ViewControls, ("set_class", "set_kappa", "set_group", "set_component", "set_cmap", "set_space", "checked_step", "set_view",
                    "set_psi", "set_shown_axis", "set_object", "upload_mesh", "upload_info", "use_detected_kappa",
                    "use_detected_group", "set_sparsity", "set_glyph_pose", "set_check", "set_visible")),
    (CameraLights, ("reset_camera", "front_view", "set_renderer")),
    (Selection, ("select", "select_pose", "select_direction", "select_glyph", "select_ray", "on_scene_click", "orbit_rotations")),
    (PredictionsPanel, ("load_predictions", "show_prediction_set", "set_prediction_filter", "select_instance",
                        "show_all_instances", "set_overlay", "show_track", "track_frames", "set_track_frame", "clear_track")),
):
    for _name in _names:
        getattr(Session, _name).__doc__ = getattr(_cls, _name).__doc__
del _cls, _names, _name
