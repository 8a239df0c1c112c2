"""What a session's collaborators share: one client's settings, scene, views and listeners.

:class:`SessionState` is the state every part of a :class:`~sarr_viz.app.session.Session`
reads: the shared :class:`~sarr_viz.app.model.Model`, the client's viser scene, the lock,
the :class:`~sarr_viz.app.state.ViewSettings`, the two views (the Euler box, always built;
the sphere, built the first time it is shown), the glyph shown, the uploads, the signals and
the error shown.  The collaborators (:mod:`.camera` camera and lights, :mod:`.checkoverlay`
the P2/P4 overlay, :mod:`.selection` the selected pose, :mod:`.predpanel` the predictions
panel, :mod:`.controls` the settings and views) each hold a reference to it and own their own
state; :class:`~sarr_viz.app.session.Session` is this state plus its collaborators.
"""

from __future__ import annotations

import threading
import traceback
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from ..errors import InputError, SarrVizError, SymmetryError
from ..geometry.detect import SymmetryDetection
from ..orbits import shown_axis
from ..sarr import canonicalize_euler, euler_to_matrix
from ..symmetry import SymmetryClass
from . import layout as lo
from .choice import SymChoice, canonic_rotations, symmetry_choice
from .events import Signal
from .model import Model, PoseSet
from .predictions import Instance, PredictionSet
from .scene import EulerBoxView, ViewNodes
from .sphereview import SphereView
from .state import Glyph, Timings, ViewSettings

__all__ = ["SessionState", "UploadInfo"]


@dataclass(frozen=True)
class UploadInfo:
    """What an upload brought: the glyph, how far it was moved, the detected symmetry."""

    glyph: Glyph
    offset_mm: np.ndarray
    detection: SymmetryDetection | None
    detection_error: str | None
    sweep: list[dict] | None = None  # the group vs the tolerance (``geometry.detect.tolerance_sweep``), where detected


class SessionState:
    """The state a session's collaborators share (see :class:`~sarr_viz.app.session.Session`
    for the arguments and signals).

    Owns: ``model``, ``client``, ``scene_api``, ``initial_camera``, ``lock``, ``settings``,
    the views ``euler`` and ``sphere`` (None until shown) with ``sphere_poses``, the glyph
    shown (``shown_glyph``, ``glyph_scale``), ``planes`` (the Euler box's boundary planes),
    ``uploads``, ``custom`` (a typed custom class), ``kappa_message``, ``timings``, ``busy``,
    ``error``, ``closed`` and the signals.
    """

    def __init__(
        self,
        model: Model,
        scene: Any,
        client: Any = None,
        settings: ViewSettings | None = None,
        initial_camera: Any = None,
    ) -> None:
        self.model = model
        self.client = client
        self.scene_api = scene
        self.initial_camera = initial_camera
        self.lock = threading.RLock()
        self.settings = settings or ViewSettings()
        self.euler = EulerBoxView(scene)
        self.sphere: SphereView | None = None
        self.timings = Timings()
        self.busy = False  # a "drawing N poses…" notification is up (see ViewControls._busy)
        self.error: str | None = None
        self.uploads: dict[str, UploadInfo] = {}
        self.custom: SymmetryClass | None = None
        self.kappa_message: str | None = None
        self.planes: list[tuple[int, float]] = []
        self.shown_glyph: Glyph | None = None
        self.glyph_scale = 1.0
        self.sphere_poses: PoseSet | None = None
        self.closed = False
        self.changed: Signal[str] = Signal("changed")
        self.errored: Signal[str | None] = Signal("errored")
        self.option_added: Signal[tuple[str, str]] = Signal("option_added")
        self.predictions_changed: Signal[PredictionSet] = Signal("predictions_changed")
        self.instance_shown: Signal[Instance] = Signal("instance_shown")

    # ------------------------------------------------------------------------------------
    # derived values
    @property
    def choice(self) -> SymChoice:
        """The symmetry explored (:class:`~sarr_viz.app.choice.SymChoice`)."""
        return symmetry_choice(self.settings.sym, self.custom)

    @property
    def sym(self) -> SymmetryClass:
        """The kappa class explored (SymmetryError for a group without one: see :attr:`choice`)."""
        choice = self.choice
        if choice.cls is None:
            raise SymmetryError(f"{choice.name} ({choice.group.type_name}) has no kappa: SARR cannot express it")
        return choice.cls

    @property
    def view(self) -> ViewNodes:
        """The view shown now (the Euler box or the sphere)."""
        return self.sphere if self.settings.view == "sphere" and self.sphere is not None else self.euler

    def views(self) -> list[ViewNodes]:
        """Every built view (each is kept up to date, shown or not)."""
        return [self.euler] if self.sphere is None else [self.euler, self.sphere]

    @property
    def layout(self) -> lo.GridLayout:
        return self.model.layout(self.settings.space, self.settings.step)

    @property
    def background(self) -> bool:
        """Whether slow work (the check) runs in the background: for browser clients."""
        return self.client is not None

    def grid_size(self, space: str, step: float) -> tuple[int, int]:
        """``(poses, points sent)`` of a grid for this server's point budget."""
        return len(self.model.layout(space, float(step))), len(self.model.drawn(space, float(step)))

    def poses(self, view: ViewNodes) -> PoseSet:
        if isinstance(view, SphereView):
            assert self.sphere_poses is not None
            return self.sphere_poses
        return self.model.grid_poses(self.settings.space, self.settings.step)

    def base_colors(self, view: ViewNodes | None = None) -> np.ndarray:
        """``(M, 3)`` uint8: the component at each drawn pose of a view (default the Euler box)
        through the colormap."""
        st = self.settings
        return self.model.colors(self.choice, st.component, st.cmap, self.poses(view or self.euler))

    def glyph(self) -> Glyph:
        st = self.settings
        if st.obj.startswith("upload:"):
            if st.obj not in self.uploads:
                raise InputError(f"no uploaded mesh {st.obj[7:]!r}")
            return self.uploads[st.obj].glyph
        return self.model.glyph(st.obj, self.choice)

    def glyph_rotations(self, view: ViewNodes | None = None) -> np.ndarray:
        """``(G, 3, 3)`` glyph rotations of a view (default the Euler box): the pose, or its canonic pose."""
        canonic = self.settings.glyph_pose == "canonic"
        if isinstance(view, SphereView):
            R = view.glyph_poses()
            return canonic_rotations(R, self.choice) if canonic else R
        e = self.layout.grid.euler[self.euler.glyph_index]
        if canonic and self.choice.cls is not None:
            return euler_to_matrix(canonicalize_euler(e, self.choice.cls))
        R = euler_to_matrix(e)
        return canonic_rotations(R, self.choice) if canonic else R

    def shown_axes(self) -> tuple[np.ndarray, np.ndarray]:
        """The sphere view's shown model axis ``a`` and reference axis ``b`` (:func:`sarr_viz.orbits.shown_axis`)."""
        a, b, _ = shown_axis(self.choice.group, self.settings.shown_axis)
        return a, b

    # ------------------------------------------------------------------------------------
    # errors and listeners
    def guarded(self, fn: Callable[[], Any]) -> Any:
        """Run ``fn``; show a user error in the panel instead of raising (callbacks use this)."""
        try:
            out = fn()
        except (SarrVizError, ValueError, OSError) as exc:
            self.show_error(str(exc))
            return None
        except Exception as exc:  # never let one bad callback take the client down
            self.show_error(f"internal error: {type(exc).__name__}: {exc}")
            traceback.print_exc()
            return None
        self.clear_error()
        return out

    def show_error(self, message: str) -> None:
        with self.lock:
            self.error = message
            self.errored.emit(message)
            if self.client is not None:
                try:
                    self.client.add_notification("sarr-viz", message, color="red", auto_close_seconds=8.0)
                except Exception:
                    pass

    def clear_error(self) -> None:
        with self.lock:
            if self.error is not None:
                self.error = None
                self.errored.emit(None)

    def emit(self, what: str) -> None:
        self.changed.emit(what)

