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

The symmetry is a :class:`~sarr_viz.app.choice.SymChoice`: a kappa class, or any rotation
group (a group without a kappa has no SARR, canonic pose, boundaries or check; its points
are coloured by the harmonic embedding).

A ``Session`` can also be bound to the server-wide scene (``client=None``): that is what
the API tests and the benchmark use, with no browser attached.  Such a session computes
the P2/P4 check inline; a browser session computes it in the background so the other
controls keep answering.
"""

from __future__ import annotations

import contextlib
import functools
import math
import threading
import time
import traceback
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Sequence

import numpy as np

from ..analysis import CheckResult, violation_masks
from ..colors import CANONIC_COLOR, COLORMAPS, ERROR_CMAP, ERROR_RANGE_DEG, angle_to_rgb, check_signed_cmap, values_to_rgb
from ..errors import InputError, SarrVizError, SymmetryError
from ..geometry.detect import SymmetryDetection, detect_symmetry, tolerance_sweep
from ..mapping import ClassMap, fold_problem
from ..orbits import direction_inplane, shown_axis
from ..sarr import canonicalize_euler, euler_to_matrix
from ..symmetry import SymmetryClass, classes_for_kappa, format_kappa, resolve
from ..track import TrackPath, track_path, track_table
from . import layout as lo
from .choice import SymChoice, canonic_rotations, check_component, group_name, orbit_elements, parse_typed_group, symmetry_choice
from .events import Signal
from .files import load_uploaded_mesh
from .inspect import PoseInfo, choice_pose_info, depth_image, explain_violation, pose_inset, side_by_side
from .model import Model, PoseSet
from .predictions import OVERLAY_CAP, ColorBy, Instance, Overlay, PredictionSet, check_overlay_args, load_prediction_set
from .scene import NEUTRAL_GLYPH, P2_COLOR, P4_COLOR, PARTS, SELECT_COLOR, EulerBoxView, OverlayStyle, Part, ViewNodes, fade
from .sphere import sphere_camera
from .sphereview import SphereView
from .state import SHOWN_AXES, SPACE_STEPS, VIEWS, Glyph, Timings, ViewSettings, default_sparsity, default_step, glyph_from_mesh
from .text import budget_note, check_canvas_note, no_kappa_note, sphere_note, typed_kappa_note

__all__ = ["Session", "UploadInfo", "SPACES_SHOWN", "is_software_renderer"]

SPACES_SHOWN = ("T", "T1", "T2", "so3")
SOFTWARE_RENDERERS = ("swiftshader", "llvmpipe", "softpipe", "software")
# Ghost glyphs of an orbit share a third of the glyph triangle budget (the I orbit has 60).
GHOST_SHARE = 3
# Ghosts are a little larger than glyphs, so one wraps a glyph at the same pose instead of z-fighting it.
GHOST_SCALE = 1.15
# A grid of at least this many poses says "drawing N poses…" while it is drawn (seconds in software WebGL).
BUSY_POSES = 20_000


def is_software_renderer(renderer: str) -> bool:
    """Whether a WebGL renderer string names a CPU rasteriser (as viser's own warning checks)."""
    r = renderer.lower()
    return any(word in r for word in SOFTWARE_RENDERERS)


@dataclass(frozen=True)
class UploadInfo:
    """What an upload brought: the glyph, how far it was moved, the detected symmetry."""

    glyph: Glyph
    offset_mm: np.ndarray
    detection: SymmetryDetection | None
    detection_error: str | None
    sweep: list[dict] | None = None  # the group vs the tolerance (``geometry.detect.tolerance_sweep``), where detected


class Session:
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
        self.busy = False  # a "drawing N poses…" notification is up (see _busy)
        self._init_state()
        self.changed: Signal[str] = Signal("changed")
        self.errored: Signal[str | None] = Signal("errored")
        self.option_added: Signal[tuple[str, str]] = Signal("option_added")
        self.predictions_changed: Signal[PredictionSet] = Signal("predictions_changed")
        self.instance_shown: Signal[Instance] = Signal("instance_shown")
        with self.lock:
            self.settings = self.settings.with_(component=self.choice.default_component(self.settings.component))
            self._configure_lights()
            self.euler.active = self.settings.view == "euler"
            self._rebuild_all()
            if self.settings.view == "sphere":
                self._build_sphere()
            self._point_camera()

    def _init_state(self) -> None:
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
        self.error: str | None = None
        self.uploads: dict[str, UploadInfo] = {}
        self.custom: SymmetryClass | None = None
        self.kappa_message: str | None = None
        self.check_counts: dict[str, int] = {}
        self.check_running: str | None = None
        self._check: CheckResult | None = None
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
        self._tracked: tuple[Any, tuple, Any] | None = None  # (pred table, classes, track_table's (table, links))
        self.track_frame = 0
        self.planes: list[tuple[int, float]] = []
        self.renderer: str | None = None
        self.environment_on = False
        self._hemisphere: Any = None
        self._glyph: Glyph | None = None
        self._glyph_scale = 1.0
        self._sphere_poses: PoseSet | None = None
        self._glyph_clicked_at = -1e9
        self._closed = False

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

    def _views(self) -> list[ViewNodes]:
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

    def _poses(self, view: ViewNodes) -> PoseSet:
        if isinstance(view, SphereView):
            assert self._sphere_poses is not None
            return self._sphere_poses
        return self.model.grid_poses(self.settings.space, self.settings.step)

    def base_colors(self, view: ViewNodes | None = None) -> np.ndarray:
        """``(M, 3)`` uint8: the component at each drawn pose of a view (default the Euler box)
        through the colormap."""
        st = self.settings
        return self.model.colors(self.choice, st.component, st.cmap, self._poses(view or self.euler))

    def point_colors(self, view: ViewNodes | None = None) -> np.ndarray:
        """The colours of a view's point cloud now: the component, faded under a check overlay
        (the Euler box's)."""
        rgb = self.base_colors(view)
        return fade(rgb) if self._check is not None and not isinstance(view, SphereView) else rgb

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

    def glyph_colors(self, view: ViewNodes | None = None) -> np.ndarray:
        v = view or self.euler
        n = len(v.glyph_index)
        col = np.tile(np.asarray(NEUTRAL_GLYPH, np.uint8), (n, 1))
        if self._check is not None and v is self.euler:
            p2, p4 = violation_masks(self._check)
            idx = self.euler.glyph_index
            col[p4[idx]] = P4_COLOR
            col[p2[idx]] = P2_COLOR
        return col

    def shown_axes(self) -> tuple[np.ndarray, np.ndarray]:
        """The sphere view's shown model axis ``a`` and reference axis ``b`` (:func:`sarr_viz.orbits.shown_axis`)."""
        a, b, _ = shown_axis(self.choice.group, self.settings.shown_axis)
        return a, b

    # ------------------------------------------------------------------------------------
    # building the scene
    def _configure_lights(self) -> None:
        """No shadow maps (extra render passes, slow under software WebGL); no environment
        map until the client says its WebGL runs on a GPU (:meth:`set_renderer`): a
        hemisphere light keeps the glyphs' shaded sides readable meanwhile."""
        scene = self.scene_api
        scene.configure_default_lights(enabled=True, cast_shadow=False)
        if self.client is None and self.model.environment_map:
            self.environment_on = True  # the server-wide scene keeps viser's default
            return
        scene.configure_environment_map(None)
        self._hemisphere = scene.add_light_hemisphere(
            "/sarr/lights/hemisphere", sky_color=(255, 255, 255), ground_color=(120, 120, 130), intensity=1.6
        )

    @contextlib.contextmanager
    def _busy(self, n_poses: int, n_drawn: int) -> Iterator[None]:
        """A "drawing N poses…" notification with a spinner on the client while the body runs,
        for grids of :data:`BUSY_POSES` poses or more (removed afterwards, also on an error)."""
        handle = None
        if self.client is not None and n_poses >= BUSY_POSES:
            shown = f"{n_poses:,} poses" if n_drawn >= n_poses else f"{n_drawn:,} of {n_poses:,} poses"
            try:
                handle = self.client.add_notification("sarr-viz", f"drawing {shown}…", loading=True, with_close_button=False)
            except Exception:  # a client gone away: nothing to tell
                handle = None
        self.busy = handle is not None
        try:
            yield
        finally:
            self.busy = False
            if handle is not None:
                with contextlib.suppress(Exception):
                    handle.remove()

    def _rebuild_all(self) -> None:
        """The Euler box from scratch (a new grid), and what depends on the grid elsewhere."""
        lay = self.layout
        drawn = self.model.drawn(self.settings.space, self.settings.step)
        with self._busy(len(lay), len(drawn)):
            self._redraw_grid(lay, drawn)

    def _redraw_grid(self, lay: lo.GridLayout, drawn: np.ndarray) -> None:
        self.planes = self._planes()
        self._check = None
        for part in PARTS:
            self.euler.visible[part] = bool(getattr(self.settings, f"show_{part}"))
        self.euler.show_grid(lay, drawn, self.base_colors())
        self.euler.show_note("budget", budget_note(len(lay), len(drawn), self.model.point_budget), row=1)
        self._rebuild_glyphs()
        self.euler.show_boundaries(self.planes)
        self.euler.show_note("boundaries", no_kappa_note(self.choice), row=2)
        self._refresh_check(wait=not self.background)
        self._refresh_prediction_cloud()

    def _planes(self) -> list[tuple[int, float]]:
        kappa = self.choice.kappa
        return lo.boundary_planes(kappa, self.layout) if kappa is not None else []

    def _build_sphere(self) -> None:
        """The sphere view's nodes, once (afterwards they are kept and updated)."""
        a, b = self.shown_axes()
        sphere = SphereView(self.scene_api, self.model.sphere_layout(), a, b, math.radians(self.settings.psi))
        sphere.active = self.settings.view == "sphere"
        for part in PARTS:
            sphere.visible[part] = bool(getattr(self.settings, f"show_{part}"))
        self.sphere = sphere
        self._sphere_poses = self.model.sphere_poses(sphere)
        sphere.show_points(self.base_colors(sphere))
        self._sphere_glyphs()
        self._sphere_notes()
        self._refresh_selection()
        self._refresh_prediction_cloud()

    def _rebuild_glyphs(self) -> None:
        st = self.settings
        lay = self.layout
        g = self.glyph()
        self._glyph = g
        idx = lo.glyph_subset(lay, st.sparsity, self.planes)
        self.euler.glyph_index = idx
        self._glyph_scale = lo.glyph_scale(g.radius, lay, idx)
        wxyz = lo.matrix_to_wxyz(self.glyph_rotations())
        shown = self.model.display_glyph(g, len(idx))
        click = functools.partial(self._on_glyph_click, self.euler)
        self.euler.show_glyphs(shown.vertices, shown.faces, idx, wxyz, self._glyph_scale, self.glyph_colors(), click)
        if self.sphere is not None:
            self._sphere_glyphs()

    def _sphere_glyphs(self) -> None:
        sphere = self.sphere
        assert sphere is not None
        g = self._glyph or self.glyph()
        shown = self.model.display_glyph(g, len(sphere.glyph_index))
        wxyz = lo.matrix_to_wxyz(self.glyph_rotations(sphere))
        click = functools.partial(self._on_glyph_click, sphere)
        sphere.show_glyphs(shown.vertices, shown.faces, wxyz, sphere.glyph_scale(g.radius), self.glyph_colors(sphere), click)

    def _sphere_notes(self) -> None:
        if self.sphere is not None:
            st = self.settings
            _, _, label = shown_axis(self.choice.group, st.shown_axis)
            self.sphere.show_note("slice", sphere_note(len(self.sphere.layout), st.psi, label, st.component), row=0)

    def _update_sphere_slice(self) -> bool:
        """Bring the sphere's poses in line with the shown axis and in-plane angle; True when they changed."""
        sphere = self.sphere
        if sphere is None:
            return False
        a, b = self.shown_axes()
        psi = math.radians(self.settings.psi)
        if np.allclose(a, sphere.a) and np.allclose(b, sphere.b) and abs(psi - sphere.psi) < 1e-12:
            return False
        sphere.set_pose_slice(a, b, psi)
        self._sphere_poses = self.model.sphere_poses(sphere)
        return True

    def _point_camera(self, view: str = "default") -> None:
        """Frame the view shown in the part of the canvas the control panel leaves free."""
        fov = 0.9  # viser's default vertical field of view is about 50 degrees
        if self.client is not None:
            fov = float(self.client.camera.fov) or fov
        if isinstance(self.view, SphereView):
            pose = sphere_camera(self.view.layout, fov, view)
        else:
            pose = lo.camera_pose(self.layout, fov, view)
        if self.client is not None:
            cam = self.client.camera
            with self.client.atomic():
                cam.up_direction = pose.up
                cam.position = pose.position
                cam.look_at = pose.look_at
        elif self.initial_camera is not None:
            self.initial_camera.position = pose.position
            self.initial_camera.look_at = pose.look_at
            self.initial_camera.up = pose.up

    def _send_colors(self, what: str) -> None:
        t0 = time.perf_counter()
        for v in self._views():
            v.set_colors(self.point_colors(v))
        if self._check is not None:
            self._show_violations()
        self._sphere_notes()
        self.timings.record(what, time.perf_counter() - t0)

    # ------------------------------------------------------------------------------------
    # the P2/P4 check overlay (the Euler box's grid; a kappa is needed)
    def _refresh_check(self, wait: bool) -> None:
        """Bring the overlay in line with the settings: off, cached, computed now (``wait``)
        or started in the background (the overlay follows when it is done)."""
        st = self.settings
        cls = self.choice.cls
        if not st.check or cls is None:
            self._clear_check()
            return
        if wait or self.model.has_check(cls, st.space, st.step):
            self._apply_check(self.model.check(cls, st.space, st.step))
            return
        self._clear_check()
        self.check_running = self.layout.grid.name
        key = (cls.kappa, st.space, st.step)
        threading.Thread(target=self._check_worker, args=(key, cls), name="sarr-viz-check", daemon=True).start()

    def _check_worker(self, key: tuple, sym: SymmetryClass) -> None:
        try:
            self.model.check(sym, key[1], key[2])
        except Exception as exc:  # shown in the panel; the session goes on
            traceback.print_exc()
            with self.lock:
                self.check_running = None
            self.show_error(f"check failed: {type(exc).__name__}: {exc}")
            return
        with self.lock:
            st = self.settings
            cls = self.choice.cls
            if self._closed or not st.check or cls is None or (cls.kappa, st.space, st.step) != key:
                return  # the tab closed, or the view moved on (its own check is on its way)
            try:
                self._apply_check(self.model.check(sym, key[1], key[2]))
                self._refresh_selection(scene=False)
            except Exception:  # e.g. the scene was reset under us; the next change redraws
                traceback.print_exc()
                return
            self._emit("check_ready")

    def _apply_check(self, result: CheckResult) -> None:
        self._check = result
        self.check_running = None
        p2, p4 = violation_masks(result)
        self.check_counts = {"p2": int(p2.sum()), "p4": int(p4.sum()), "n": int(len(p2)), "gimbal": int(np.sum(result.gimbal))}
        self.euler.set_colors(self.point_colors())
        self._show_violations()
        self.euler.set_glyph_colors(self.glyph_colors())
        note = check_canvas_note(self.check_counts, self.layout.grid.name)
        self.euler.show_note("check", note)
        if note and self.client is not None:  # also as a toast over the canvas (labels are drawn in WebGL)
            try:
                self.client.add_notification("check", note, color="green", auto_close_seconds=10.0)
            except Exception:
                pass

    def _show_violations(self) -> None:
        assert self._check is not None
        p2, p4 = violation_masks(self._check)
        self.euler.show_violations(np.flatnonzero(p2), np.flatnonzero(p4 & ~p2), self.base_colors())

    def violations(self, which: str) -> np.ndarray:
        """Grid indices where the current check finds ``"p2"`` or ``"p4"`` violated (empty
        while the check is off or still running)."""
        if which not in ("p2", "p4"):
            raise ValueError(f"which must be 'p2' or 'p4', got {which!r}")
        if self._check is None:
            return np.zeros(0, np.int64)
        p2, p4 = violation_masks(self._check)
        return np.flatnonzero(p2 if which == "p2" else p4)

    def _clear_check(self) -> None:
        was = self._check is not None
        self._check = None
        self.check_counts = {}
        self.check_running = None
        self.euler.show_note("check", None)
        if was:
            self.euler.set_colors(self.point_colors())
            self.euler.show_violations(np.zeros(0, np.int64), np.zeros(0, np.int64), self.base_colors())
            self.euler.set_glyph_colors(self.glyph_colors())

    # ------------------------------------------------------------------------------------
    # public API (each call takes the lock)
    def set_class(self, name: str) -> None:
        """Switch the symmetry: a shipped class, ``custom:K``, or a group ``group:SPEC``.
        Colours, glyphs, boundary planes and the orbit change; the grid's positions stay on
        the client.  A component the new symmetry does not offer falls back to ``s_gamma``
        (kappa) or the first harmonic one."""
        with self.lock:
            t0 = time.perf_counter()
            choice = symmetry_choice(name, self.custom)  # raises on a bad name
            self.kappa_message = None  # what a typed kappa turned into, until the class changes
            if choice.name == self.settings.sym:
                return
            component = choice.default_component(self.settings.component)
            self.settings = self.settings.with_(sym=choice.name, component=component, check=self.settings.check and choice.cls is not None)
            had_check = self._check is not None
            self._clear_check()  # the old class's overlay (sends the new colours)
            self._update_sphere_slice()
            for v in self._views():
                if v is not self.euler or not had_check:
                    v.set_colors(self.point_colors(v))
            self.timings.record("class_colors", time.perf_counter() - t0)
            self.planes = self._planes()
            self._rebuild_glyphs()
            self.euler.show_boundaries(self.planes)
            self.euler.show_note("boundaries", no_kappa_note(choice), row=2)
            self._sphere_notes()
            self._refresh_check(wait=not self.background)
            self._refresh_selection()
            self.timings.record("class", time.perf_counter() - t0)
            self._emit("view")

    def set_kappa(self, text: str, source: str = "typed") -> SymmetryClass:
        """A class from a typed kappa (``1,1,6``): the shipped class with that kappa where one
        exists (``inf,inf,inf`` is SPHERE), else a custom class; raises on bad input.  A kappa
        whose fold is not valid on SO(3) (``1,3,1``: ``map`` refuses it) is explored with a
        warning in the note; ``source`` names where the kappa came from (``"detected"``)."""
        with self.lock:
            kappa = resolve(text if "," in text else f"custom:{text}").kappa
            shipped = classes_for_kappa(kappa)
            if shipped:
                cls = resolve(shipped[0])
            else:
                cls = SymmetryClass(name=f"custom:{format_kappa(kappa)}", kappa=kappa, space=self.settings.space, description="typed in")
                self.custom = cls
                self.option_added.emit(("class", cls.name))
            self.set_class(cls.name)
            fold = fold_problem(cls, frame_change=False)
            self.kappa_message = typed_kappa_note(kappa, shipped, source, fold.split("; use --")[0] + " (sarr-viz map refuses it)" if fold else None)
            self._emit("view")
            return cls

    def set_group(self, text: str) -> SymChoice:
        """A rotation group from a typed spec (``T``, ``D6``, ``T@0.1,0.2,0.3``,
        ``C4@axis=1,0,0``; SPEC §9); raises on a bad spec, naming it."""
        with self.lock:
            name = group_name(parse_typed_group(text))
            choice = symmetry_choice(name)
            self.option_added.emit(("class", name))
            self.set_class(name)
            return choice

    def set_component(self, component: str) -> None:
        """Colour by another component (SARR or harmonic): sends only the colours."""
        with self.lock:
            check_component(self.choice, component)
            if component == self.settings.component:
                return
            self.settings = self.settings.with_(component=component)
            self._send_colors("component")
            self._emit("colors")

    def set_cmap(self, cmap: str) -> None:
        """Another colormap for the signed components (cyclic ones are refused)."""
        with self.lock:
            if cmap not in COLORMAPS:
                raise InputError(f"unknown colormap {cmap!r}; choose from {', '.join(COLORMAPS)}")
            check_signed_cmap(cmap)
            if cmap == self.settings.cmap:
                return
            self.settings = self.settings.with_(cmap=cmap)
            self._send_colors("cmap")
            self._emit("colors")

    def set_space(self, space: str, step: float | None = None) -> None:
        """Another rotation grid: rebuilds the Euler box's points, glyphs, planes and instance cloud."""
        with self.lock:
            st = self.checked_step(space, step)
            if (space, st) == (self.settings.space, self.settings.step):
                return
            t0 = time.perf_counter()
            self.settings = self.settings.with_(space=space, step=st, sparsity=default_sparsity(space, st))
            self._clear_selection()
            self._rebuild_all()
            self._point_camera()
            self.timings.record("space", time.perf_counter() - t0)
            self._emit("view")

    def checked_step(self, space: str, step: float | None) -> float:
        """The step a space change would use (``None``: the current one on the same space,
        else the space's default); InputError for an unknown space or step."""
        if space not in SPACES_SHOWN:
            raise InputError(f"unknown space {space!r}; choose from {', '.join(SPACES_SHOWN)}")
        steps = SPACE_STEPS[space]
        # A new space starts at its own default step (10 deg on SO(3): 46,656 poses; the
        # 5 deg grid's 373,248 are there to choose, not to stumble into).
        if step is not None:
            st = float(step)
        elif space == self.settings.space:
            st = self.settings.step
        else:
            st = default_step(space)
        if st not in steps:
            raise InputError(f"grid step {step} is not offered for {space}; choose from {', '.join(f'{s:g}' for s in steps)}")
        return st

    def set_view(self, kind: str) -> None:
        """Show the Euler box (``"euler"``) or the sphere of viewing directions (``"sphere"``).

        The other view's nodes stay (hidden) and are kept up to date, so switching back and
        forth rebuilds nothing; the sphere is built the first time it is shown."""
        with self.lock:
            if kind not in VIEWS:
                raise InputError(f"unknown view {kind!r}; choose from {', '.join(VIEWS)}")
            if kind == self.settings.view:
                return
            t0 = time.perf_counter()
            self.settings = self.settings.with_(view=kind)
            if kind == "sphere" and self.sphere is None:
                self._build_sphere()
            for v in self._views():
                v.set_active(v.kind == kind)
            self._point_camera()
            self.timings.record("view", time.perf_counter() - t0)
            self._emit("view")

    def set_psi(self, degrees: float) -> None:
        """The sphere view's in-plane angle (degrees): new poses for every direction, so new
        colours and glyph poses (positions stay)."""
        with self.lock:
            psi = float(degrees)
            if not math.isfinite(psi):
                raise InputError(f"in-plane angle must be a finite number of degrees, got {degrees!r}")
            psi = psi % 360.0
            if psi == self.settings.psi:
                return
            t0 = time.perf_counter()
            self.settings = self.settings.with_(psi=psi)
            self._refresh_sphere_slice()
            if self.selected_direction is not None and self.sphere is not None:
                self.select_direction(self.selected_direction)  # the selection takes the new ψ
            self.timings.record("psi", time.perf_counter() - t0)
            self._emit("colors")

    def set_shown_axis(self, axis: str) -> None:
        """The sphere view's shown model axis: ``main`` (the group's), ``x``, ``y`` or ``z``."""
        with self.lock:
            if axis not in SHOWN_AXES:
                raise InputError(f"unknown axis {axis!r}; choose from {', '.join(SHOWN_AXES)}")
            if axis == self.settings.shown_axis:
                return
            self.settings = self.settings.with_(shown_axis=axis)
            self._refresh_sphere_slice()
            self._refresh_orbit()
            self._refresh_prediction_cloud()
            self._draw_track()
            self._emit("view")

    def _refresh_sphere_slice(self) -> None:
        if self.sphere is None or not self._update_sphere_slice():
            return
        self.sphere.set_colors(self.point_colors(self.sphere))
        self.sphere.set_glyph_poses(lo.matrix_to_wxyz(self.glyph_rotations(self.sphere)))
        self._sphere_notes()

    def set_object(self, obj: str) -> None:
        """Another glyph mesh (an asset, a ``--mesh`` file, an upload, or ``auto``)."""
        with self.lock:
            if obj == self.settings.obj:
                return
            old = self.settings
            self.settings = self.settings.with_(obj=obj)
            try:
                self._rebuild_glyphs()
            except Exception:
                self.settings = old
                raise
            self._refresh_selection()
            self._emit("view")

    def upload_mesh(self, name: str, content: bytes) -> str:
        """Validate, load, centre and select an uploaded mesh and detect its symmetry group
        (:func:`sarr_viz.geometry.detect.detect_symmetry`) and its group vs the tolerance
        (``tolerance_sweep``, the panel's plot); returns its object key."""
        with self.lock:
            up = load_uploaded_mesh(name, content)
            key = f"upload:{up.name}"
            glyph = glyph_from_mesh(key, up.display, f"upload {up.name}")
            detection, problem, sweep = None, None, None
            try:
                detection = detect_symmetry(up.mesh)
                detection.units = up.units.to_json() if up.units is not None else None
                sweep = tolerance_sweep(up.mesh)
            except SarrVizError as exc:
                problem = str(exc)
            self.uploads[key] = UploadInfo(glyph, up.offset_mm, detection, problem, sweep)
            self.option_added.emit(("object", key))
            self.settings = self.settings.with_(obj="")  # force the rebuild even on re-upload
            self.set_object(key)
            return key

    def upload_info(self) -> UploadInfo | None:
        """The current object's upload record (None for a shipped or ``--mesh`` glyph)."""
        return self.uploads.get(self.settings.obj)

    def _detection(self) -> SymmetryDetection:
        up = self.upload_info()
        if up is None or up.detection is None:
            raise InputError("no detected symmetry: upload a mesh first (Object → Upload mesh)")
        return up.detection

    def use_detected_kappa(self) -> SymmetryClass:
        """Explore the current upload with the kappa detected on it (where the kappa is the
        whole group; else InputError saying what it covers: use :meth:`use_detected_group`)."""
        with self.lock:
            det = self._detection()
            if not det.kappa_exact:
                raise InputError(f"the detected kappa {det.kappa_str} is not the object's symmetry: {det.covers}; use the detected group")
            return self.set_kappa(format_kappa(det.kappa), source="detected")

    def use_detected_group(self) -> SymChoice:
        """Explore the current upload with the full rotation group detected on it."""
        with self.lock:
            det = self._detection()
            name = group_name(det.group)
            choice = symmetry_choice(name)
            self.option_added.emit(("class", name))
            self.set_class(name)
            return choice

    def set_sparsity(self, sparsity: Sequence[int]) -> None:
        with self.lock:
            sp = tuple(max(1, int(s)) for s in sparsity)
            if len(sp) != 3:
                raise InputError(f"sparsity needs 3 values (alpha, beta, gamma), got {len(sp)}")
            if sp == self.settings.sparsity:
                return
            self.settings = self.settings.with_(sparsity=sp)
            self._rebuild_glyphs()
            self._emit("view")

    def set_glyph_pose(self, mode: str) -> None:
        with self.lock:
            if mode not in ("raw", "canonic"):
                raise InputError(f"glyph pose must be raw or canonic, got {mode!r}")
            if mode == self.settings.glyph_pose:
                return
            self.settings = self.settings.with_(glyph_pose=mode)
            for v in self._views():
                v.set_glyph_poses(lo.matrix_to_wxyz(self.glyph_rotations(v)))
            self._emit("view")

    def set_check(self, on: bool, wait: bool | None = None) -> dict[str, int]:
        """Mark the P2/P4 violations of ``sarr-viz check``; returns the counts (empty while
        the check still runs in the background; ``wait`` forces computing it now)."""
        with self.lock:
            on = bool(on)
            choice = self.choice
            if on and choice.cls is None:
                raise InputError(f"the P2/P4 check measures SARR, and {choice.name} ({choice.group.type_name}) has no kappa")
            if on != self.settings.check or (on and self._check is None and not self.check_running):
                self.settings = self.settings.with_(check=on)
                self._refresh_check(wait=not self.background if wait is None else wait)
                self._refresh_selection(scene=False)
                self._emit("check")
            return dict(self.check_counts) if on else {}

    def set_visible(self, part: Part, on: bool) -> None:
        with self.lock:
            key = f"show_{part}"
            if not hasattr(self.settings, key):
                raise InputError(f"unknown scene part {part!r}")
            self.settings = self.settings.with_(**{key: bool(on)})
            for v in self._views():
                v.set_visible(part, bool(on))
            self._emit("view")

    def reset_camera(self) -> None:
        """Back to the default camera of the current view."""
        with self.lock:
            self._point_camera("default")

    def front_view(self) -> None:
        """The flat alpha-gamma view of the paper's Fig. 2 (looking along +beta); on the sphere, looking along +y."""
        with self.lock:
            self._point_camera("front")

    def set_renderer(self, renderer: str) -> None:
        """What the client reported as its WebGL renderer: on a GPU (and with the server's
        environment map allowed) turn image-based lighting on; on a software rasteriser
        keep it off (it stalls such a page for seconds)."""
        with self.lock:
            self.renderer = str(renderer)
            if not is_software_renderer(self.renderer) and self.model.environment_map and not self.environment_on:
                self.scene_api.configure_environment_map()
                if self._hemisphere is not None:
                    self._hemisphere.remove()
                    self._hemisphere = None
                self.environment_on = True
            self._emit("renderer")

    # -- inspect ---------------------------------------------------------------------------
    def select(self, index: int | None) -> PoseInfo | None:
        """Select grid pose ``index`` (None clears): inspect panel, markers, orbit, inset."""
        with self.lock:
            if index is None:
                self._clear_selection()
                self._emit("selection")
                return None
            n = len(self.layout)
            if not 0 <= int(index) < n:
                raise InputError(f"pose index {index} is outside the grid (0..{n - 1})")
            if self.selected == int(index) and self.info is not None:
                return self.info
            self.selected = int(index)
            self.selected_R = euler_to_matrix(self.layout.grid.euler[self.selected])
            self.selected_label = ""
            self.selected_direction = None
            self._refresh_selection()
            return self.info

    def select_pose(self, R: np.ndarray, label: str = "") -> PoseInfo | None:
        """Select any pose ``R`` (``(3, 3)``, e.g. one picked on the sphere); ``label`` names it."""
        with self.lock:
            R = np.asarray(R, np.float64)
            if R.shape != (3, 3) or not np.isfinite(R).all():
                raise InputError(f"expected a finite (3, 3) rotation, got shape {R.shape}")
            self.selected = None
            self.selected_R = R
            self.selected_label = label or "selected pose"
            self.selected_direction = None
            self._refresh_selection()
            return self.info

    def select_direction(self, index: int) -> PoseInfo | None:
        """Select the sphere view's pose at direction ``index``: ``Q(d, psi)``."""
        with self.lock:
            if self.sphere is None:
                raise InputError("the sphere view is not built yet: switch to it first")
            n = len(self.sphere.layout)
            if not 0 <= int(index) < n:
                raise InputError(f"direction {index} does not exist (0..{n - 1})")
            label = f"sphere direction #{int(index)}, ψ = {self.settings.psi:g}°"
            info = self.select_pose(self.sphere.poses[int(index)], label)
            self.selected_direction = int(index)
            return info

    def select_glyph(self, instance: int, view: ViewNodes | None = None) -> PoseInfo | None:
        """Select the pose of glyph ``instance`` (the batched mesh's instance index) of a view
        (default the one shown)."""
        with self.lock:
            v = view or self.view
            idx = v.glyph_index
            if not 0 <= int(instance) < len(idx):
                raise InputError(f"glyph {instance} does not exist ({len(idx)} glyphs)")
            if isinstance(v, SphereView):
                return self.select_direction(int(idx[int(instance)]))
            return self.select(int(idx[int(instance)]))

    def select_ray(self, origin: Sequence[float], direction: Sequence[float]) -> int | None:
        """Select what a click ray hits in the view shown: a glyph, else the nearest drawn
        point along it; returns the grid index (the direction index on the sphere)."""
        with self.lock:
            st = self.settings
            v = self.view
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

    def _on_glyph_click(self, view: ViewNodes, event: Any) -> None:
        if event.instance_index is None:
            return
        # The same click also reaches the scene-wide handler (select_ray): the instance
        # index the browser reports wins, whichever callback the thread pool runs first.
        self._glyph_clicked_at = time.monotonic()
        self.guarded(lambda: self.select_glyph(int(event.instance_index), view))

    def on_scene_click(self, origin: Sequence[float], direction: Sequence[float]) -> None:
        """A click anywhere in this client's scene (viser's scene-wide click event)."""
        if time.monotonic() - self._glyph_clicked_at < 0.5:
            return
        time.sleep(0.05)  # give a glyph click of the same gesture the chance to land first
        if time.monotonic() - self._glyph_clicked_at < 0.5:
            return
        self.guarded(lambda: self.select_ray(origin, direction))

    def _clear_selection(self) -> None:
        self.selected = None
        self.selected_direction = None
        self.selected_R = None
        self.selected_label = ""
        self.info = None
        self.why = None
        self.orbit_shown = 0
        for v in self._views():
            v.clear_selection()
            v.clear_orbit()

    def _refresh_selection(self, scene: bool = True) -> None:
        if self.selected_R is None:
            return
        euler = self.layout.grid.euler[self.selected] if self.selected is not None else None
        info = choice_pose_info(self.choice, self.selected_R, euler, -1 if self.selected is None else self.selected, self.selected_label)
        self.info = info
        self.why = None
        if self._check is not None and self.selected is not None:
            self.why = explain_violation(self._check, self.selected, self.settings.step)
        if scene:
            g = self._glyph or self.glyph()
            for v in self._views():
                v.show_selection(info.R, info.R_canonic, self.selected if v is self.euler else None)
            self._refresh_orbit()
            self._render_pose_images(g, info)
        self._emit("selection")

    def orbit_rotations(self) -> np.ndarray:
        """``(m, 3, 3)`` the selected pose's orbit ``R @ g`` as drawn (every element of a finite
        group; :data:`~sarr_viz.app.choice.ORBIT_TURNS` per coset of a continuous one); empty
        without a selection."""
        if self.selected_R is None:
            return np.zeros((0, 3, 3))
        return self.selected_R @ orbit_elements(self.choice.group)

    def _refresh_orbit(self) -> None:
        """Ghost glyphs of the selected pose's orbit in every view, tinted by in-plane angle."""
        Rg = self.orbit_rotations()
        self.orbit_shown = len(Rg)
        self.orbit_stacks = []
        if not len(Rg):
            return
        a, b = self.shown_axes()
        d, psi = direction_inplane(Rg, a, b)
        if self.choice.group.is_finite:  # copies sharing a direction on the sphere: one stack each
            _, counts = np.unique(np.round(d, 6) + 0.0, axis=0, return_counts=True)
            self.orbit_stacks = sorted(counts.tolist(), reverse=True)
        hue = angle_to_rgb(psi)
        g = self._glyph or self.glyph()
        ghost = self.model.display_glyph(g, GHOST_SHARE * len(Rg))
        for v in self._views():
            scale = v.glyph_scale(g.radius) if isinstance(v, SphereView) else self._glyph_scale
            v.show_orbit(Rg, hue, ghost.vertices, ghost.faces, GHOST_SCALE * scale)

    def _render_pose_images(self, g: Glyph, info: PoseInfo) -> None:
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

    # -- predictions -------------------------------------------------------------------------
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
        with self.lock:
            files = self.model.files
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
        with self.lock:
            self.predictions = ps
            self.track = None
            if self.sphere is not None:
                self.sphere.clear_track()
            self.prediction_selected = None
            self.prediction_filter = "all"
            self.prediction_message = None
            self.predictions_changed.emit(ps)
            if ps.count("all"):
                self.select_instance(0)
            self._refresh_prediction_cloud()
            return ps

    def set_prediction_filter(self, which: str) -> int:
        """Show only one class (``"class:tless:II"``) or object (``"object:5"``), or ``"all"``;
        returns how many instances pass.  The list, the rank and the cloud follow."""
        with self.lock:
            ps = self._require_predictions()
            n = ps.count(which)  # raises on an unknown filter
            self.prediction_filter = which
            self.prediction_message = None
            self.predictions_changed.emit(ps)
            if n:
                self.select_instance(0)
            self._refresh_prediction_cloud()
            return n

    def _require_predictions(self) -> PredictionSet:
        if self.predictions is None:
            raise InputError("load a ground truth and a prediction CSV first")
        return self.predictions

    def select_instance(self, rank: int) -> Instance:
        """Show instance ``rank`` of the (filtered) list, 0 = largest error; a rank outside
        the list is clamped to it, with a message."""
        with self.lock:
            ps = self._require_predictions()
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
            mesh = ps.mesh_for(inst.obj_id, self.model)
            try:
                self.inset_rgb = pose_inset(mesh.mesh, [(n_, R, c) for n_, R, c in inst.poses()])
                self.inset_caption = f"{inst.label}: ground truth | canonic GT | prediction"
            except SarrVizError as exc:
                self.inset_rgb = None
                self.inset_caption = f"(no inset: {exc})"
            self.instance_shown.emit(inst)
            if self.show_all and self.overlay is not None:
                style = OverlayStyle(self.overlay_point_scale, self.overlay_line_width, self._selected_for_overlay(ps))
                for v in self._views():
                    v.show_prediction_highlight(style)  # only the highlight follows the selection
            self._emit("instance")
            return inst

    def show_all_instances(self, on: bool) -> None:
        """Draw every (filtered) instance's canonic GT and prediction in every view (at their
        Euler angles; on the sphere at their shown axis's direction), joined by a line
        coloured by the error ``e``."""
        with self.lock:
            self.show_all = bool(on)
            self._refresh_prediction_cloud()
            self._emit("instance")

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
        with self.lock:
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
            self._refresh_prediction_cloud()
            self._emit("instance")
            return self.overlay

    def _refresh_prediction_cloud(self) -> None:
        ps = self.predictions
        if not self.show_all or ps is None:
            self.overlay = None
            for v in self._views():
                v.clear_prediction_cloud()
            return
        ov = ps.overlay(self.prediction_filter, self.overlay_color, self.overlay_range, self.overlay_cap)
        self.overlay = ov
        rgb = values_to_rgb(ov.value, ERROR_CMAP, *ERROR_RANGE_DEG)
        axes = self._instance_axes(ps, ov.obj_id) if self.sphere is not None else None
        style = OverlayStyle(self.overlay_point_scale, self.overlay_line_width, self._selected_for_overlay(ps))
        for v in self._views():
            v.show_prediction_cloud(ov.R_gt, ov.R_pred, ov.ok, rgb, axes, style)

    def _selected_for_overlay(self, ps: PredictionSet) -> tuple[np.ndarray, np.ndarray, bool, np.ndarray | None] | None:
        """The selected instance as :class:`~sarr_viz.app.scene.OverlayStyle` wants it (highlighted over the overlay)."""
        if self.prediction_selected is None or not ps.count(self.prediction_filter):
            return None
        inst = ps.instance(self.prediction_selected, self.prediction_filter)
        axis = self._instance_axes(ps, np.array([inst.obj_id]))[0] if self.sphere is not None else None
        R_pred = inst.R_pred if inst.has_prediction else np.eye(3)
        return inst.R_gt_canonic, R_pred, inst.has_prediction, axis

    # -- a track over the frames of a scene (issue 21.2) ----------------------------------
    def show_track(self, scene_id: int, obj_id: int, frame: int | None = None) -> TrackPath:
        """Show one object's predictions over the frames of a scene in the sphere view, raw
        (grey) and tracked (orange, :func:`sarr_viz.track.track_path`), up to frame ``frame``
        (an index into the scene's frames; default the last).  Switches to the sphere view."""
        with self.lock:
            ps = self._require_predictions()
            table = ps.result.pred
            cmap = ClassMap({int(o): ps.class_for(int(o)) for o in np.unique(table.obj_id).tolist()}, None, "the loaded classes")
            self.track = track_path(table, cmap, int(scene_id), int(obj_id), precomputed=self._tracked_table(table, cmap))
            self.set_view("sphere")
            return self.set_track_frame(len(self.track_frames()) - 1 if frame is None else frame)

    def _tracked_table(self, table: Any, cmap: ClassMap) -> Any:
        """:func:`sarr_viz.track.track_table` of the loaded predictions, computed once per file
        and classes (seconds on a large file; every object's track then shows at once)."""
        key = tuple(sorted((o, cmap(o)) for o in np.unique(table.obj_id).tolist()))
        if self._tracked is None or self._tracked[0] is not table or self._tracked[1] != key:
            out, links, _ = track_table(table, cmap)
            self._tracked = (table, key, (out, links))
        return self._tracked[2]

    def track_frames(self) -> np.ndarray:
        """The im_ids of the shown track's frames, ascending (empty without a track)."""
        return np.unique(self.track.im_id) if self.track is not None else np.zeros(0, np.int64)

    def set_track_frame(self, frame: int) -> TrackPath:
        """Draw the shown track up to frame index ``frame`` (clamped to the frames), that
        frame's poses highlighted."""
        with self.lock:
            if self.track is None:
                raise InputError("show a track first (scene and object)")
            frames = self.track_frames()
            self.track_frame = min(max(int(frame), 0), len(frames) - 1)
            self._draw_track()
            self._emit("instance")
            return self.track

    def clear_track(self) -> None:
        with self.lock:
            self.track = None
            if self.sphere is not None:
                self.sphere.clear_track()
            self._emit("instance")

    def _draw_track(self) -> None:
        if self.track is None or self.sphere is None:
            return
        path = self.track
        now = self.track_frames()[self.track_frame]
        a, b, _ = shown_axis(path.group, self.settings.shown_axis)
        self.sphere.show_track(path.raw, path.tracked, path.prev, path.im_id <= now, path.im_id == now, a, b)

    def _instance_axes(self, ps: PredictionSet, obj: np.ndarray) -> np.ndarray:
        """``(K, 3)`` the shown model axis of each instance of objects ``obj``: its class's
        main axis (or the axis chosen for the sphere view)."""
        axes: dict[int, np.ndarray] = {}
        for o in np.unique(obj).tolist():
            axes[o] = shown_axis(ps.class_for(o).group(), self.settings.shown_axis)[0]
        return np.asarray([axes[int(o)] for o in obj], np.float64).reshape(-1, 3)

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

    def _emit(self, what: str) -> None:
        self.changed.emit(what)

    def close(self) -> None:
        """Forget the client's state (called on disconnect)."""
        with self.lock:
            self._closed = True
            self.predictions = None
            self.uploads.clear()
