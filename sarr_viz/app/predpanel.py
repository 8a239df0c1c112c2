"""A session's predictions panel: a loaded prediction file, its instances, overlay and tracks.

:class:`PredictionsPanel` owns the loaded :class:`~sarr_viz.app.predictions.PredictionSet`
(``predictions``), the filter and the instance selected in it (``prediction_filter``,
``prediction_selected``, ``prediction_message``), the "all instances" overlay (``show_all``,
``overlay`` and its settings ``overlay_color``, ``overlay_range``, ``overlay_cap``,
``overlay_point_scale``, ``overlay_line_width``) and the track shown (``track``,
``track_frame``, the file's linked table ``tracked`` and the track's frames).  Selecting an
instance writes the inspect panel's inset (:class:`~sarr_viz.app.selection.Selection`).
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from ..colors import ERROR_CMAP, ERROR_RANGE_DEG, values_to_rgb
from ..errors import InputError, SarrVizError
from ..mapping import ClassMap
from ..orbits import shown_axis
from ..track import TrackPath, track_path, track_table
from .inspect import pose_inset
from .predictions import OVERLAY_CAP, ColorBy, Instance, Overlay, PredictionSet, check_overlay_args, load_prediction_set
from .scene import OverlayStyle
from .selection import Selection
from .sessionstate import SessionState

__all__ = ["PredictionsPanel"]


class PredictionsPanel:
    """The predictions panel of one session.

    Args:
        s: the shared state.
        selection: the session's selection (an instance shown takes its inset).
        show_view: switches the view (a track is shown on the sphere).
    """

    def __init__(self, s: SessionState, selection: Selection, show_view: Callable[[str], None]) -> None:
        self.s = s
        self.selection = selection
        self.show_view = show_view
        self.predictions: PredictionSet | None = None
        self.prediction_selected: int | None = None
        self.prediction_filter = "all"
        self.prediction_message: str | None = None
        self.show_all = False
        self.overlay_color: ColorBy = "dG"
        self.overlay_range = (0.0, 180.0)
        self.overlay_cap = OVERLAY_CAP
        self.overlay_point_scale = 1.0
        self.overlay_line_width = 1.5
        self.overlay: Overlay | None = None
        self.track: TrackPath | None = None
        self.tracked: tuple[Any, tuple, Any] | None = None  # (pred table, classes, track_table's (table, links))
        self.track_frame = 0
        self._frames: tuple[TrackPath, np.ndarray] | None = None  # (track, its im_ids): see track_frames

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
        """Load a ground-truth and a prediction CSV (paths inside the allowed folders; a
        relative path starts at the data root), optionally a BOP targets file.  ``lenient``
        reads what it can (:func:`sarr_viz.io.bop.read_results` ``lenient=True``) and lists
        what it let through in the panel."""
        with self.s.lock:
            files = self.s.model.files
            ps = load_prediction_set(
                files.resolve(gt, "ground-truth CSV"),
                files.resolve(pred, "prediction CSV"),
                dataset=dataset or None,
                classes=files.resolve(classes, "class map") if classes else None,
                models=files.resolve_dir(models, "models folder") if models else None,
                glyph=obj or None,
                targets=files.resolve(targets, "targets file") if targets else None,
                lenient=lenient,
            )
            return self.show_prediction_set(ps)

    def show_prediction_set(self, ps: PredictionSet) -> PredictionSet:
        """Show an already scored :class:`~sarr_viz.app.predictions.PredictionSet`."""
        with self.s.lock:
            self.predictions = ps
            self.track = None
            if self.s.sphere is not None:
                self.s.sphere.clear_track()
            self.prediction_selected = None
            self.prediction_filter = "all"
            self.prediction_message = None
            self.s.predictions_changed.emit(ps)
            if ps.count("all"):
                self.select_instance(0)
            self.refresh_cloud()
            return ps

    def set_prediction_filter(self, which: str) -> int:
        """Show only one class (``"class:tless:II"``) or object (``"object:5"``), or ``"all"``;
        returns how many instances pass.  The list, the rank and the cloud follow."""
        with self.s.lock:
            ps = self.require()
            n = ps.count(which)  # raises on an unknown filter
            self.prediction_filter = which
            self.prediction_message = None
            self.s.predictions_changed.emit(ps)
            if n:
                self.select_instance(0)
            self.refresh_cloud()
            return n

    def require(self) -> PredictionSet:
        if self.predictions is None:
            raise InputError("load a ground truth and a prediction CSV first")
        return self.predictions

    def select_instance(self, rank: int) -> Instance:
        """Show instance ``rank`` of the (filtered) list, 0 = largest error; a rank outside
        the list is clamped to it, with a message."""
        with self.s.lock:
            ps = self.require()
            n = ps.count(self.prediction_filter)
            if n == 0:
                raise InputError(f"no instance passes the filter {self.prediction_filter!r}")
            r = int(rank)
            self.prediction_message = None
            if not 0 <= r < n:
                clamped = min(max(r, 0), n - 1)
                self.prediction_message = f"rank {r + 1} is outside 1..{n:,}: showing rank {clamped + 1}"
                r = clamped
            self.prediction_selected = r
            inst = ps.instance(r, self.prediction_filter)
            mesh = ps.mesh_for(inst.obj_id, self.s.model)
            try:
                self.selection.inset_rgb = pose_inset(mesh.mesh, [(n_, R, c) for n_, R, c in inst.poses()])
                self.selection.inset_caption = f"{inst.label}: ground truth | canonic GT | prediction"
            except SarrVizError as exc:
                self.selection.inset_rgb = None
                self.selection.inset_caption = f"(no inset: {exc})"
            self.s.instance_shown.emit(inst)
            if self.show_all and self.overlay is not None:
                style = OverlayStyle(self.overlay_point_scale, self.overlay_line_width, self.selected_for_overlay(ps))
                for v in self.s.views():
                    v.show_prediction_highlight(style)  # only the highlight follows the selection
            self.s.emit("instance")
            return inst

    def show_all_instances(self, on: bool) -> None:
        """Draw every (filtered) instance's canonic GT and prediction in every view (at their
        Euler angles; on the sphere at their shown axis's direction), joined by a line
        coloured by the error ``e``."""
        with self.s.lock:
            self.show_all = bool(on)
            self.refresh_cloud()
            self.s.emit("instance")

    def set_overlay(
        self,
        color_by: ColorBy | None = None,
        error_range: tuple[float, float] | None = None,
        cap: int | None = None,
        point_scale: float | None = None,
        line_width: float | None = None,
    ) -> Overlay | None:
        """The "all instances" overlay's settings (None keeps one): colour by ``"dG"`` (the
        default where the classes are known) or ``"e"``, the error range shown (degrees, of
        the coloured error), the cap (instances drawn at most: a fixed sample above it), the
        points' size (relative) and the lines' width (pixels).  Returns what is drawn."""
        with self.s.lock:
            if color_by is not None and color_by not in ("dG", "e"):
                raise InputError(f"colour the overlay by dG or e, not {color_by!r}")
            for name, v, low, high in (("point size", point_scale, 0.1, 10.0), ("line width", line_width, 0.5, 10.0)):
                if v is not None and not low <= float(v) <= high:
                    raise InputError(f"overlay {name} must lie in {low:g}..{high:g}, got {v}")
            if self.predictions is not None and (error_range is not None or cap is not None):
                check_overlay_args(error_range or self.overlay_range, cap or self.overlay_cap)
            self.overlay_color = color_by or self.overlay_color
            self.overlay_range = tuple(float(v) for v in error_range) if error_range is not None else self.overlay_range  # type: ignore[assignment]
            self.overlay_cap = int(cap) if cap is not None else self.overlay_cap
            self.overlay_point_scale = float(point_scale) if point_scale is not None else self.overlay_point_scale
            self.overlay_line_width = float(line_width) if line_width is not None else self.overlay_line_width
            self.refresh_cloud()
            self.s.emit("instance")
            return self.overlay

    def refresh_cloud(self) -> None:
        ps = self.predictions
        if not self.show_all or ps is None:
            self.overlay = None
            for v in self.s.views():
                v.clear_prediction_cloud()
            return
        ov = ps.overlay(self.prediction_filter, self.overlay_color, self.overlay_range, self.overlay_cap)
        self.overlay = ov
        rgb = values_to_rgb(ov.value, ERROR_CMAP, *ERROR_RANGE_DEG)
        axes = self.instance_axes(ps, ov.obj_id) if self.s.sphere is not None else None
        style = OverlayStyle(self.overlay_point_scale, self.overlay_line_width, self.selected_for_overlay(ps))
        for v in self.s.views():
            v.show_prediction_cloud(ov.R_gt, ov.R_pred, ov.ok, rgb, axes, style)

    def selected_for_overlay(self, ps: PredictionSet) -> tuple[np.ndarray, np.ndarray, bool, np.ndarray | None] | None:
        """The selected instance as :class:`~sarr_viz.app.scene.OverlayStyle` wants it (highlighted over the overlay)."""
        if self.prediction_selected is None or not ps.count(self.prediction_filter):
            return None
        inst = ps.instance(self.prediction_selected, self.prediction_filter)
        axis = self.instance_axes(ps, np.array([inst.obj_id]))[0] if self.s.sphere is not None else None
        R_pred = inst.R_pred if inst.has_prediction else np.eye(3)
        return inst.R_gt_canonic, R_pred, inst.has_prediction, axis

    # -- a track over the frames of a scene (issue 21.2) ----------------------------------
    def show_track(self, scene_id: int, obj_id: int, frame: int | None = None) -> TrackPath:
        """Show one object's predictions over the frames of a scene in the sphere view, raw
        (grey) and tracked (orange, :func:`sarr_viz.track.track_path`), up to frame ``frame``
        (an index into the scene's frames; default the last).  Switches to the sphere view."""
        with self.s.lock:
            ps = self.require()
            table = ps.result.pred
            cmap = ClassMap({int(o): ps.class_for(int(o)) for o in np.unique(table.obj_id).tolist()}, None, "the loaded classes")
            self.track = track_path(table, cmap, int(scene_id), int(obj_id), precomputed=self.tracked_table(table, cmap))
            self.show_view("sphere")
            return self.set_track_frame(len(self.track_frames()) - 1 if frame is None else frame)

    def tracked_table(self, table: Any, cmap: ClassMap) -> Any:
        """:func:`sarr_viz.track.track_table` of the loaded predictions, computed once per file
        and classes (seconds on a large file; every object's track then shows at once)."""
        key = tuple(sorted((o, cmap(o)) for o in np.unique(table.obj_id).tolist()))
        if self.tracked is None or self.tracked[0] is not table or self.tracked[1] != key:
            out, links, _ = track_table(table, cmap)
            self.tracked = (table, key, (out, links))
        return self.tracked[2]

    def track_frames(self) -> np.ndarray:
        """The im_ids of the shown track's frames, ascending (empty without a track); computed
        once per track (the panel asks on every sync)."""
        if self.track is None:
            return np.zeros(0, np.int64)
        if self._frames is None or self._frames[0] is not self.track:
            self._frames = (self.track, np.unique(self.track.im_id))
        return self._frames[1]

    def set_track_frame(self, frame: int) -> TrackPath:
        """Draw the shown track up to frame index ``frame`` (clamped to the frames), that
        frame's poses highlighted."""
        with self.s.lock:
            if self.track is None:
                raise InputError("show a track first (scene and object)")
            frames = self.track_frames()
            self.track_frame = min(max(int(frame), 0), len(frames) - 1)
            self.draw_track()
            self.s.emit("instance")
            return self.track

    def clear_track(self) -> None:
        with self.s.lock:
            self.track = None
            if self.s.sphere is not None:
                self.s.sphere.clear_track()
            self.s.emit("instance")

    def draw_track(self) -> None:
        if self.track is None or self.s.sphere is None:
            return
        path = self.track
        now = self.track_frames()[self.track_frame]
        a, b, _ = shown_axis(path.group, self.s.settings.shown_axis)
        self.s.sphere.show_track(path.raw, path.tracked, path.prev, path.im_id <= now, path.im_id == now, a, b)

    def instance_axes(self, ps: PredictionSet, obj: np.ndarray) -> np.ndarray:
        """``(K, 3)`` the shown model axis of each instance of objects ``obj``: its class's
        main axis (or the axis chosen for the sphere view)."""
        axes: dict[int, np.ndarray] = {}
        for o in np.unique(obj).tolist():
            axes[o] = shown_axis(ps.class_for(o).group(), self.s.settings.shown_axis)[0]
        return np.asarray([axes[int(o)] for o in obj], np.float64).reshape(-1, 3)

