"""One explorer session: the settings and scene of one browser client.

:class:`Session` owns one client's :class:`~sarr_viz.app.state.ViewSettings` and its view
(:class:`~sarr_viz.app.scene.EulerBoxView`).  Its ``set_*`` methods are the public API (the
panel's callbacks call them; tests and ``apps/`` can too); each takes the session's lock,
so viser's thread-pool callbacks never interleave on one client.  The session never
imports the panel: it tells listeners what changed through :class:`~sarr_viz.app.events.Signal`
callback lists (``session.changed.connect(cb)``), as viser's handles do.

A ``Session`` can also be bound to the server-wide scene (``client=None``): that is what
the API tests and the benchmark use, with no browser attached.  Such a session computes
the P2/P4 check inline; a browser session computes it in the background so the other
controls keep answering.
"""

from __future__ import annotations

import threading
import time
import traceback
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from ..analysis import CheckResult, violation_masks
from ..colors import CANONIC_COLOR, COLORMAPS, ERROR_CMAP, ERROR_RANGE_DEG, check_signed_cmap, values_to_rgb
from ..errors import InputError, SarrVizError
from ..geometry.detect import SymmetryDetection, detect_symmetry
from ..sarr import COMPONENTS, canonicalize_euler, euler_to_matrix
from ..symmetry import SymmetryClass, classes_for_kappa, format_kappa, resolve
from . import layout as lo
from .events import Signal
from .files import load_uploaded_mesh
from .inspect import PoseInfo, depth_image, explain_violation, pose_info, pose_inset, side_by_side
from .model import Model
from .predictions import Instance, PredictionSet, load_prediction_set
from .scene import NEUTRAL_GLYPH, P2_COLOR, P4_COLOR, SELECT_COLOR, EulerBoxView, Part, fade
from .state import SPACE_STEPS, Glyph, Timings, ViewSettings, default_sparsity, default_step, glyph_from_mesh
from .text import budget_note, check_canvas_note, typed_kappa_note

__all__ = ["Session", "UploadInfo", "SPACES_SHOWN", "is_software_renderer"]

SPACES_SHOWN = ("T", "T1", "T2", "so3")
SOFTWARE_RENDERERS = ("swiftshader", "llvmpipe", "softpipe", "software")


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
        self.view = EulerBoxView(scene)
        self.timings = Timings()
        self._init_state()
        self.changed: Signal[str] = Signal("changed")
        self.errored: Signal[str | None] = Signal("errored")
        self.option_added: Signal[tuple[str, str]] = Signal("option_added")
        self.predictions_changed: Signal[PredictionSet] = Signal("predictions_changed")
        self.instance_shown: Signal[Instance] = Signal("instance_shown")
        with self.lock:
            self._configure_lights()
            self._rebuild_all()
            self._point_camera()

    def _init_state(self) -> None:
        self.selected: int | None = None
        self.info: PoseInfo | None = None
        self.why: str | None = None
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
        self.planes: list[tuple[int, float]] = []
        self.renderer: str | None = None
        self.environment_on = False
        self._hemisphere: Any = None
        self._glyph: Glyph | None = None
        self._glyph_clicked_at = -1e9
        self._closed = False

    # ------------------------------------------------------------------------------------
    # derived values
    @property
    def sym(self) -> SymmetryClass:
        s = self.settings.sym
        if self.custom is not None and s == self.custom.name:
            return self.custom
        return resolve(s)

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

    def base_colors(self) -> np.ndarray:
        """``(M, 3)`` uint8: the SARR component of each drawn pose (``view.drawn``) through the colormap."""
        st = self.settings
        return self.model.colors(self.sym.kappa, st.space, st.step, st.component, st.cmap)

    def point_colors(self) -> np.ndarray:
        """The colours of the point cloud now: the component, faded under a check overlay."""
        rgb = self.base_colors()
        return fade(rgb) if self._check is not None else rgb

    def glyph(self) -> Glyph:
        st = self.settings
        if st.obj.startswith("upload:"):
            if st.obj not in self.uploads:
                raise InputError(f"no uploaded mesh {st.obj[7:]!r}")
            return self.uploads[st.obj].glyph
        return self.model.glyph(st.obj, self.sym)

    def glyph_rotations(self) -> np.ndarray:
        """``(M, 3, 3)`` glyph rotations: the grid pose, or its canonic pose."""
        e = self.layout.grid.euler[self.view.glyph_index]
        if self.settings.glyph_pose == "canonic":
            e = canonicalize_euler(e, self.sym)
        return euler_to_matrix(e)

    def glyph_colors(self) -> np.ndarray:
        n = len(self.view.glyph_index)
        col = np.tile(np.asarray(NEUTRAL_GLYPH, np.uint8), (n, 1))
        if self._check is not None:
            p2, p4 = violation_masks(self._check)
            idx = self.view.glyph_index
            col[p4[idx]] = P4_COLOR
            col[p2[idx]] = P2_COLOR
        return col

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

    def _rebuild_all(self) -> None:
        lay = self.layout
        drawn = self.model.drawn(self.settings.space, self.settings.step)
        self.planes = lo.boundary_planes(self.sym.kappa, lay)
        self._check = None
        self.view.show_grid(lay, drawn, self.base_colors())
        self.view.show_note("budget", budget_note(len(lay), len(drawn), self.model.point_budget), row=1)
        self._rebuild_glyphs()
        self.view.show_boundaries(self.planes)
        self._refresh_check(wait=not self.background)
        self._refresh_prediction_cloud()
        self._apply_visibility()

    def _rebuild_glyphs(self) -> None:
        st = self.settings
        lay = self.layout
        g = self.glyph()
        self._glyph = g
        idx = lo.glyph_subset(lay, st.sparsity, self.planes)
        self.view.glyph_index = idx
        scale = lo.glyph_scale(g.radius, lay, idx)
        wxyz = lo.matrix_to_wxyz(self.glyph_rotations())
        shown = self.model.display_glyph(g, len(idx))
        self.view.show_glyphs(shown.vertices, shown.faces, idx, wxyz, scale, self.glyph_colors(), self._on_glyph_click)

    def _apply_visibility(self) -> None:
        st = self.settings
        parts: tuple[Part, ...] = ("points", "glyphs", "axes", "boundaries", "glyph_axes")
        for part in parts:
            self.view.set_visible(part, bool(getattr(st, f"show_{part}")))

    def _point_camera(self, view: str = "default") -> None:
        """Frame the grid in the part of the view the control panel leaves free."""
        fov = 0.9  # viser's default vertical field of view is about 50 degrees
        if self.client is not None:
            fov = float(self.client.camera.fov) or fov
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
        self.view.set_colors(self.point_colors())
        if self._check is not None:
            self._show_violations()
        self.timings.record(what, time.perf_counter() - t0)

    # ------------------------------------------------------------------------------------
    # the P2/P4 check overlay
    def _refresh_check(self, wait: bool) -> None:
        """Bring the overlay in line with the settings: off, cached, computed now (``wait``)
        or started in the background (the overlay follows when it is done)."""
        st = self.settings
        if not st.check:
            self._clear_check()
            return
        sym = self.sym
        if wait or self.model.has_check(sym, st.space, st.step):
            self._apply_check(self.model.check(sym, st.space, st.step))
            return
        self._clear_check()
        self.check_running = self.layout.grid.name
        key = (sym.kappa, st.space, st.step)
        threading.Thread(target=self._check_worker, args=(key, sym), name="sarr-viz-check", daemon=True).start()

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
            if self._closed or not st.check or (self.sym.kappa, st.space, st.step) != key:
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
        self.view.set_colors(self.point_colors())
        self._show_violations()
        self.view.set_glyph_colors(self.glyph_colors())
        note = check_canvas_note(self.check_counts, self.layout.grid.name)
        self.view.show_note("check", note)
        if note and self.client is not None:  # also as a toast over the canvas (labels are drawn in WebGL)
            try:
                self.client.add_notification("check", note, color="green", auto_close_seconds=10.0)
            except Exception:
                pass

    def _show_violations(self) -> None:
        assert self._check is not None
        p2, p4 = violation_masks(self._check)
        self.view.show_violations(np.flatnonzero(p2), np.flatnonzero(p4 & ~p2), self.base_colors())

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
        self.view.show_note("check", None)
        if was:
            self.view.set_colors(self.point_colors())
            self.view.show_violations(np.zeros(0, np.int64), np.zeros(0, np.int64), self.base_colors())
            self.view.set_glyph_colors(self.glyph_colors())

    # ------------------------------------------------------------------------------------
    # public API (each call takes the lock)
    def set_class(self, name: str) -> None:
        """Switch the symmetry class (a shipped name, or ``custom:K``): only colours, glyphs
        and boundary planes change; the grid's positions stay on the client."""
        with self.lock:
            t0 = time.perf_counter()
            cls = self.custom if self.custom is not None and name == self.custom.name else resolve(name)
            self.kappa_message = None  # what a typed kappa turned into, until the class changes
            if cls.name == self.settings.sym:
                return
            self.settings = self.settings.with_(sym=cls.name)
            had_check = self._check is not None
            self._clear_check()  # the old class's overlay (sends the new colours)
            if not had_check:
                self.view.set_colors(self.point_colors())
            self.timings.record("class_colors", time.perf_counter() - t0)
            self.planes = lo.boundary_planes(cls.kappa, self.layout)
            self._rebuild_glyphs()
            self.view.show_boundaries(self.planes)
            self._refresh_check(wait=not self.background)
            self._refresh_selection()
            self.timings.record("class", time.perf_counter() - t0)
            self._emit("view")

    def set_kappa(self, text: str) -> SymmetryClass:
        """A class from a typed kappa (``1,1,6``): the shipped class with that kappa where one
        exists (``inf,inf,inf`` is SPHERE), else a custom class; raises on bad input."""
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
            self.kappa_message = typed_kappa_note(kappa, shipped)
            self._emit("view")
            return cls

    def set_component(self, component: str) -> None:
        """Colour by another SARR component: sends only the colours."""
        with self.lock:
            if component not in COMPONENTS:
                raise InputError(f"unknown component {component!r}; choose from {', '.join(COMPONENTS)}")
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
        """Another rotation grid: rebuilds points, glyphs, planes and the instance cloud."""
        with self.lock:
            st = self.checked_step(space, step)
            if (space, st) == (self.settings.space, self.settings.step):
                return
            t0 = time.perf_counter()
            self.settings = self.settings.with_(space=space, step=st, sparsity=default_sparsity(space, st))
            self.selected = None
            self.info = None
            self.view.clear_selection()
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
        """Validate, load, centre and select an uploaded mesh and detect its symmetry
        (:func:`sarr_viz.geometry.detect.detect_symmetry`); returns its object key."""
        with self.lock:
            up = load_uploaded_mesh(name, content)
            key = f"upload:{up.name}"
            glyph = glyph_from_mesh(key, up.display, f"upload {up.name}")
            detection, problem = None, None
            try:
                detection = detect_symmetry(up.mesh)
            except SarrVizError as exc:
                problem = str(exc)
            self.uploads[key] = UploadInfo(glyph, up.offset_mm, detection, problem)
            self.option_added.emit(("object", key))
            self.settings = self.settings.with_(obj="")  # force the rebuild even on re-upload
            self.set_object(key)
            return key

    def upload_info(self) -> UploadInfo | None:
        """The current object's upload record (None for a shipped or ``--mesh`` glyph)."""
        return self.uploads.get(self.settings.obj)

    def use_detected_kappa(self) -> SymmetryClass:
        """Explore the current upload with the kappa detected on it."""
        with self.lock:
            up = self.upload_info()
            if up is None or up.detection is None:
                raise InputError("no detected symmetry: upload a mesh first (Object → Upload mesh)")
            return self.set_kappa(format_kappa(up.detection.kappa))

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
            self.view.set_glyph_poses(lo.matrix_to_wxyz(self.glyph_rotations()))
            self._emit("view")

    def set_check(self, on: bool, wait: bool | None = None) -> dict[str, int]:
        """Mark the P2/P4 violations of ``sarr-viz check``; returns the counts (empty while
        the check still runs in the background; ``wait`` forces computing it now)."""
        with self.lock:
            on = bool(on)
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
            self.view.set_visible(part, bool(on))
            self._emit("view")

    def reset_camera(self) -> None:
        """Back to the default camera of the current grid."""
        with self.lock:
            self._point_camera("default")

    def front_view(self) -> None:
        """The flat alpha-gamma view of the paper's Fig. 2 (looking along +beta)."""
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
        """Select grid pose ``index`` (None clears): inspect panel, markers, inset."""
        with self.lock:
            if index is None:
                self.selected = None
                self.info = None
                self.why = None
                self.view.clear_selection()
                self._emit("selection")
                return None
            n = len(self.layout)
            if not 0 <= int(index) < n:
                raise InputError(f"pose index {index} is outside the grid (0..{n - 1})")
            if self.selected == int(index) and self.info is not None:
                return self.info
            self.selected = int(index)
            self._refresh_selection()
            return self.info

    def select_glyph(self, instance: int) -> PoseInfo | None:
        """Select the grid pose of glyph ``instance`` (the batched mesh's instance index)."""
        with self.lock:
            idx = self.view.glyph_index
            if not 0 <= int(instance) < len(idx):
                raise InputError(f"glyph {instance} does not exist ({len(idx)} glyphs)")
            return self.select(int(idx[int(instance)]))

    def select_ray(self, origin: Sequence[float], direction: Sequence[float]) -> int | None:
        """Select what a click ray hits: a glyph, else the nearest drawn grid point along it."""
        with self.lock:
            st = self.settings
            hit = self.view.pick(origin, direction, glyphs=st.show_glyphs, points=st.show_points)
            if hit is None:
                return None
            kind, i = hit
            if kind == "glyph":
                self.select_glyph(i)
            else:
                self.select(i)
            return self.selected

    def _on_glyph_click(self, event: Any) -> None:
        if event.instance_index is None:
            return
        # The same click also reaches the scene-wide handler (select_ray): the instance
        # index the browser reports wins, whichever callback the thread pool runs first.
        self._glyph_clicked_at = time.monotonic()
        self.guarded(lambda: self.select_glyph(int(event.instance_index)))

    def on_scene_click(self, origin: Sequence[float], direction: Sequence[float]) -> None:
        """A click anywhere in this client's scene (viser's scene-wide click event)."""
        if time.monotonic() - self._glyph_clicked_at < 0.5:
            return
        time.sleep(0.05)  # give a glyph click of the same gesture the chance to land first
        if time.monotonic() - self._glyph_clicked_at < 0.5:
            return
        self.guarded(lambda: self.select_ray(origin, direction))

    def _refresh_selection(self, scene: bool = True) -> None:
        if self.selected is None:
            return
        info = pose_info(self.layout.grid.euler[self.selected], self.sym, self.selected)
        self.info = info
        self.why = explain_violation(self._check, self.selected, self.settings.step) if self._check is not None else None
        if scene:
            g = self._glyph or self.glyph()
            self.view.show_selection(self.selected, np.radians(info.canonic_deg))
            self._render_pose_images(g, info)
        self._emit("selection")

    def _render_pose_images(self, g: Glyph, info: PoseInfo) -> None:
        """The inset (selected | canonic, shaded, with axes) and the depth images."""
        try:
            self.inset_rgb = pose_inset(g.mesh, [("selected", info.R, SELECT_COLOR), ("canonic", info.R_canonic, CANONIC_COLOR)])
            self.inset_caption = f"pose #{info.index}: selected | canonic (camera view, axes x red, y green, z blue)"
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
    ) -> PredictionSet:
        """Load a ground-truth and a prediction CSV (paths inside the allowed folders; a
        relative path starts at the data root), optionally a BOP targets file."""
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
            )
            return self.show_prediction_set(ps)

    def show_prediction_set(self, ps: PredictionSet) -> PredictionSet:
        """Show an already scored :class:`~sarr_viz.app.predictions.PredictionSet`."""
        with self.lock:
            self.predictions = ps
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
            self._emit("instance")
            return inst

    def show_all_instances(self, on: bool) -> None:
        """Draw every (filtered) instance's canonic GT and prediction in this view's space,
        joined by a line coloured by the error ``e``."""
        with self.lock:
            self.show_all = bool(on)
            self._refresh_prediction_cloud()
            self._emit("instance")

    def _refresh_prediction_cloud(self) -> None:
        ps = self.predictions
        if not self.show_all or ps is None:
            self.view.clear_prediction_cloud()
            return
        R_gt, R_pred, ok, err = ps.cloud(self.prediction_filter)
        rgb = values_to_rgb(err, ERROR_CMAP, *ERROR_RANGE_DEG)
        self.view.show_prediction_cloud(R_gt, R_pred, ok, rgb)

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
