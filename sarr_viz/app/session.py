"""One explorer session: the settings, scene nodes and GUI of one browser client.

:class:`Model` holds what every client shares (the allow-listed files, ``--mesh`` glyphs,
cached grids, SARR values, colours, ``check`` results).  :class:`Session` owns one
client's :class:`~sarr_viz.app.state.ViewSettings`, its :class:`~sarr_viz.app.scene.GridView`
and its :class:`~sarr_viz.app.gui.ExplorerGui`.  Its ``set_*`` methods are the public API
(the GUI callbacks call them; tests and ``apps/`` can too); each takes the session's lock,
so viser's thread-pool callbacks never interleave on one client.

A ``Session`` can also be bound to the server-wide scene and GUI (``client=None``): that is
what the API tests and the benchmark use, with no browser attached.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

import numpy as np

from ..colors import COLORMAPS, values_to_rgb
from ..errors import InputError, SarrVizError
from ..sarr import COMPONENTS, canonicalize_euler, component_index, euler_to_matrix, forward_from_euler
from ..symmetry import SymmetryClass, format_kappa, known_failure, resolve
from . import scene as sc
from .files import FileAccess, load_uploaded_mesh
from .state import SPACE_STEPS, Glyph, SharedCache, Timings, ViewSettings, default_sparsity, default_step, glyph_from_mesh, readonly

__all__ = ["Model", "Session", "SPACES_SHOWN"]

SPACES_SHOWN = ("T", "T1", "T2", "so3")


class Model:
    """What all sessions of one server share (thread-safe).

    Args:
        files: the allow-list of readable paths.
        meshes: ``--mesh`` files offered as glyphs (they must be in ``files``).
        environment_map: keep viser's image-based lighting (off under software WebGL,
            where it stalls the page for seconds).
    """

    def __init__(self, files: FileAccess | None = None, meshes: Sequence[str | Path] = (), environment_map: bool = True) -> None:
        self.files = files or FileAccess()
        self.environment_map = environment_map
        # One cache per kind, sized by what an entry costs on the 5 deg SO(3) grid
        # (373,248 poses): SARR values 9 MB, colours 1.1 MB.
        self.layouts = SharedCache(maxsize=8)
        self.sarr_cache = SharedCache(maxsize=6)
        self.rgb_cache = SharedCache(maxsize=48)
        self.checks = SharedCache(maxsize=16)
        self.glyphs = SharedCache(maxsize=64)
        self.mesh_paths: dict[str, Path] = {}
        for m in meshes:
            p = Path(m).resolve()
            if not self.files.allowed(p):
                self.files.files.append(p)
            self.mesh_paths[f"mesh:{p.name}"] = p
        # Load --mesh files now: a bad file is a start-up error, not a surprise later.
        for key in self.mesh_paths:
            self.glyph(key, "tless:II")

    def warm(self, settings: ViewSettings) -> None:
        """Compute what the first page needs (grid, colours, glyph; imports torch), so
        the first client does not wait for it."""
        sym = resolve(settings.sym)
        self.colors(sym.kappa, settings.space, settings.step, settings.component, settings.cmap)
        if not settings.obj.startswith("upload:"):
            self.glyph(settings.obj, sym)

    # -- grids and colours ---------------------------------------------------------------
    def layout(self, space: str, step: float) -> sc.GridLayout:
        return self.layouts.get((space, float(step)), lambda: sc.layout_grid(space, step))

    def sarr_values(self, kappa: tuple[float, float, float], space: str, step: float) -> np.ndarray:
        """``(N, 2, 3)`` float32 SARR of every grid pose.

        Colours need 8 bits, so this runs in single precision, on torch's vectorised CPU
        kernels where torch is installed (about 4x faster than numpy's float64 on the 5 deg
        SO(3) grid; see ``benchmarks/bench_app.py``), else on numpy.
        """

        def compute() -> np.ndarray:
            euler = self._euler32(space, step)
            with _torch_single_thread(euler):
                S = forward_from_euler(euler, kappa)
            S = S.numpy() if hasattr(S, "numpy") else S
            return readonly(np.ascontiguousarray(S, np.float32))

        return self.sarr_cache.get((kappa, space, float(step)), compute)

    def _euler32(self, space: str, step: float) -> Any:
        def compute() -> Any:
            e = self.layout(space, step).grid.euler.astype(np.float32)
            try:
                import torch
            except ImportError:  # numpy works too, in float64
                return e
            return torch.from_numpy(e)

        return self.layouts.get(("euler32", space, float(step)), compute)

    def colors(self, kappa: tuple[float, float, float], space: str, step: float, component: str, cmap: str) -> np.ndarray:
        """``(N, 3)`` uint8 point colours of one component through ``cmap`` (range [-1, 1])."""
        row, col = component_index(component)

        def compute() -> np.ndarray:
            S = self.sarr_values(kappa, space, step)
            return readonly(values_to_rgb(S[:, row, col], cmap))

        return self.rgb_cache.get((kappa, space, float(step), component, cmap), compute)

    def check(self, sym: SymmetryClass, space: str, step: float) -> Any:
        """``sarr_viz.analysis.check`` on the session's grid (cached)."""
        from ..analysis import check

        return self.checks.get((sym.kappa, space, float(step)), lambda: check(sym, space, step))

    # -- glyphs --------------------------------------------------------------------------
    def object_names(self) -> list[str]:
        from ..geometry import asset_names

        return ["auto", *asset_names(), *self.mesh_paths]

    def glyph(self, obj: str, sym: str | SymmetryClass) -> Glyph:
        """The glyph mesh for an object choice (``auto`` = the class's own glyph)."""
        from ..geometry import glyph_for_class, load_asset, load_mesh

        if obj == "auto":
            obj = glyph_for_class(resolve(sym))
        if obj.startswith("mesh:"):
            if obj not in self.mesh_paths:
                raise InputError(f"unknown mesh {obj[5:]!r}; loaded with --mesh: {', '.join(self.mesh_paths) or 'none'}")
            path = self.mesh_paths[obj]
            return self.glyphs.get(obj, lambda: glyph_from_mesh(obj, load_mesh(path, center=True, max_faces=20000), str(path)))
        return self.glyphs.get(obj, lambda: glyph_from_mesh(obj, load_asset(obj), f"asset {obj}"))


_TORCH_LOCK = threading.Lock()


@contextlib.contextmanager
def _torch_single_thread(x: Any) -> Iterator[None]:
    """Run one torch computation on one intra-op thread, then restore the setting.

    With viser's threads busy, torch's OpenMP workers spin against them: on two cores
    the grid SARR took 170 ms with two threads and 9 ms with one.  The lock keeps
    concurrent sessions from restoring each other's setting.
    """
    if not hasattr(x, "numpy") or not hasattr(x, "dim"):
        yield
        return
    import torch

    with _TORCH_LOCK:
        before = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            yield
        finally:
            torch.set_num_threads(before)


def _violation_masks(result: Any) -> tuple[np.ndarray, np.ndarray]:
    """(P2 mask, P4 mask) of a :class:`sarr_viz.analysis.CheckResult`, both ``(N,)`` bool.

    P4 fails at a pose where the jump test finds a discontinuity or the local Lipschitz
    estimate exceeds the result's limit; poses at gimbal lock (where every Euler-based
    representation is discontinuous) are left out of the P4 mask and counted apart.
    """
    p2 = np.asarray(result.p2_bad, bool)
    lip = np.asarray(result.lipschitz, np.float64)
    with np.errstate(invalid="ignore"):
        over = np.isinf(lip) | (np.nan_to_num(lip, nan=0.0, posinf=np.inf) > result.lipschitz_limit)
    p4 = (np.asarray(result.jump, bool) | over) & ~np.asarray(result.gimbal, bool)
    return p2, p4


class Session:
    """One client's view of the explorer.

    Args:
        model: the shared :class:`Model`.
        scene, gui: viser ``SceneApi`` / ``GuiApi`` of the client (or of the server).
        client: the viser ``ClientHandle`` (None when bound to the server-wide scene).
        settings: the initial view (default: T-LESS class II on ``T``).
        build_gui: False for a scene-only session (benchmarks).
    """

    def __init__(
        self,
        model: Model,
        scene: Any,
        gui: Any,
        client: Any = None,
        settings: ViewSettings | None = None,
        build_gui: bool = True,
        initial_camera: Any = None,
    ) -> None:
        self.model = model
        self.initial_camera = initial_camera
        self.client = client
        self.scene_api = scene
        self.lock = threading.RLock()
        self.settings = settings or ViewSettings()
        self.view = sc.GridView(scene)
        self.timings = Timings()
        self.selected: int | None = None
        self.info: Any = None
        self.depth_rgb: np.ndarray | None = None
        self.error: str | None = None
        self.uploads: dict[str, Glyph] = {}
        self.custom: SymmetryClass | None = None
        self.check_counts: dict[str, int] = {}
        self.predictions: Any = None
        self.planes: list[tuple[int, float]] = []
        self.prediction_selected: int | None = None
        self._glyph: Glyph | None = None
        self._glyph_clicked_at = -1e9
        self._glyph_key: tuple | None = None
        self.gui = None
        if build_gui:
            from .gui import ExplorerGui

            self.gui = ExplorerGui(self, gui)
        with self.lock:
            # Shadow maps cost extra render passes (slow under software WebGL) and add
            # nothing to a chart of poses.
            scene.configure_default_lights(enabled=True, cast_shadow=False)
            if not model.environment_map:
                # Without image-based light, a hemisphere light keeps the shaded sides of
                # the glyphs readable (the default lights alone leave them black).
                scene.configure_environment_map(None)
                scene.add_light_hemisphere("/sarr/lights/hemisphere", sky_color=(255, 255, 255), ground_color=(120, 120, 130), intensity=1.6)
            self._rebuild_all()
            self._point_camera()
            if self.gui is not None:
                self.gui.sync()

    # ------------------------------------------------------------------------------------
    # derived values
    @property
    def sym(self) -> SymmetryClass:
        s = self.settings.sym
        if self.custom is not None and s == self.custom.name:
            return self.custom
        return resolve(s)

    @property
    def layout(self) -> sc.GridLayout:
        return self.model.layout(self.settings.space, self.settings.step)

    def point_colors(self) -> np.ndarray:
        """The colours the point cloud should have now (component, or check overlay)."""
        st = self.settings
        rgb = self.model.colors(self.sym.kappa, st.space, st.step, st.component, st.cmap)
        if st.check:
            p2, p4 = self._check_masks()
            bad = p2 | p4
            if bad.any():
                # Dim the rest so the violations stand out.
                rgb = (rgb.astype(np.uint16) * 2 // 5 + 150).astype(np.uint8)
                rgb[p4] = (255, 150, 0)
                rgb[p2] = sc.VIOLATION_COLOR
        return rgb

    def _check_masks(self) -> tuple[np.ndarray, np.ndarray]:
        st = self.settings
        res = self.model.check(self.sym, st.space, st.step)
        p2, p4 = _violation_masks(res)
        self.check_counts = {
            "p2": int(p2.sum()),
            "p4": int(p4.sum()),
            "n": int(len(p2)),
            "gimbal": int(np.asarray(getattr(res, "gimbal", np.zeros(0, bool)), bool).sum()),
        }
        return p2, p4

    def glyph(self) -> Glyph:
        st = self.settings
        if st.obj.startswith("upload:"):
            if st.obj not in self.uploads:
                raise InputError(f"no uploaded mesh {st.obj[7:]!r}")
            return self.uploads[st.obj]
        return self.model.glyph(st.obj, self.sym)

    def glyph_rotations(self) -> np.ndarray:
        """``(M, 3, 3)`` glyph rotations: the grid pose, or its canonic pose."""
        lay = self.layout
        e = lay.grid.euler[self.view.glyph_index]
        if self.settings.glyph_pose == "canonic":
            e = canonicalize_euler(e, self.sym)
        return euler_to_matrix(e)

    def glyph_colors(self) -> np.ndarray:
        n = len(self.view.glyph_index)
        col = np.tile(np.asarray(sc.NEUTRAL_GLYPH, np.uint8), (n, 1))
        if self.settings.check:
            p2, p4 = self._check_masks()
            idx = self.view.glyph_index
            col[p4[idx]] = (255, 150, 0)
            col[p2[idx]] = sc.VIOLATION_COLOR
        return col

    # ------------------------------------------------------------------------------------
    # building the scene
    def _rebuild_all(self) -> None:
        lay = self.layout
        self.view.show_grid(lay, self.point_colors())
        self._rebuild_glyphs()
        self.planes = sc.boundary_planes(self.sym.kappa, lay)
        self.view.show_boundaries(self.planes)
        self._apply_visibility()

    def _rebuild_glyphs(self) -> None:
        st = self.settings
        lay = self.layout
        g = self.glyph()
        self._glyph = g
        idx = sc.glyph_subset(lay, st.sparsity)
        self.view.glyph_index = idx
        scale = sc.glyph_scale(g.radius, lay, st.sparsity)
        wxyz = sc.matrix_to_wxyz(self.glyph_rotations())
        self.view.show_glyphs(g.vertices, g.faces, idx, wxyz, scale, self.glyph_colors(), self._on_glyph_click)
        self._glyph_key = (g.name, st.space, st.step, st.sparsity)

    def _apply_visibility(self) -> None:
        st = self.settings
        for part, on in (
            ("points", st.show_points),
            ("glyphs", st.show_glyphs),
            ("axes", st.show_axes),
            ("boundaries", st.show_boundaries),
            ("glyph_axes", st.show_glyph_axes),
        ):
            self.view.set_visible(part, on)  # type: ignore[arg-type]

    def _point_camera(self) -> None:
        """Frame the grid in the part of the view the control panel leaves free."""
        lay = self.layout
        c = lay.center
        half = np.array([(lay.hi[i] - lay.lo[i]) / 2 * sc.SCENE_UNITS_PER_DEG for i in range(3)])
        fov = 0.9  # viser's default vertical field of view is about 50 degrees
        if self.client is not None:
            fov = float(self.client.camera.fov) or fov
        if lay.flat[1]:  # a sheet in alpha-gamma: face on, from a little above
            d = 1.4 * max(half[2], 0.6 * half[0] + 0.5) / math.tan(fov / 2)
            direction = np.array([0.18, -1.0, 0.22])
        else:
            d = 1.7 * float(np.linalg.norm(half)) / math.tan(fov / 2)
            # From low alpha, low beta, high gamma: the three axis lines (drawn from the
            # low corner) lie on the silhouette, in front of the data.
            direction = np.array([-0.8, -1.1, 0.75])
        direction = direction / np.linalg.norm(direction)
        # Shift the target right so the grid sits left of centre, clear of the panel.
        right = np.cross(direction * -1.0, np.array([0.0, 0.0, 1.0]))
        right = right / (np.linalg.norm(right) or 1.0)
        look = c + right * 0.12 * d * math.tan(fov / 2)
        pos = look + direction * d
        if self.client is not None:
            cam = self.client.camera
            with self.client.atomic():
                cam.up_direction = (0.0, 0.0, 1.0)
                cam.position = tuple(float(x) for x in pos)
                cam.look_at = tuple(float(x) for x in look)
        elif self.initial_camera is not None:
            self.initial_camera.position = tuple(float(x) for x in pos)
            self.initial_camera.look_at = tuple(float(x) for x in look)
            self.initial_camera.up = (0.0, 0.0, 1.0)

    def _send_colors(self, what: str) -> None:
        t0 = time.perf_counter()
        self.view.set_colors(self.point_colors())
        self.timings.record(what, time.perf_counter() - t0)

    # ------------------------------------------------------------------------------------
    # public API (each call takes the lock)
    def set_class(self, name: str) -> None:
        """Switch the symmetry class (a shipped name, or ``custom:K``): only colours, glyph
        poses (canonic mode) and boundary planes change; the grid stays on the client."""
        with self.lock:
            t0 = time.perf_counter()
            if self.custom is not None and name == self.custom.name:
                cls = self.custom
            else:
                cls = resolve(name)
            if cls.name == self.settings.sym:
                return
            old_glyph = self._glyph.name if self._glyph else None
            self.settings = self.settings.with_(sym=cls.name)
            self.view.set_colors(self.point_colors())
            self.timings.record("class_colors", time.perf_counter() - t0)
            new_glyph = self.glyph()
            if new_glyph.name != old_glyph:
                self._rebuild_glyphs()
            else:
                if self.settings.glyph_pose == "canonic":
                    self.view.set_glyph_poses(sc.matrix_to_wxyz(self.glyph_rotations()))
                if self.settings.check:
                    self.view.set_glyph_colors(self.glyph_colors())
            self.planes = sc.boundary_planes(cls.kappa, self.layout)
            self.view.show_boundaries(self.planes)
            self._refresh_selection()
            self.timings.record("class", time.perf_counter() - t0)
            self._sync_gui()

    def set_kappa(self, text: str) -> SymmetryClass:
        """A custom class from typed kappa (``1,1,6``); raises on bad input, state unchanged."""
        with self.lock:
            kappa = resolve(text if "," in text else f"custom:{text}").kappa
            cls = SymmetryClass(name=f"custom:{format_kappa(kappa)}", kappa=kappa, space=self.settings.space, description="typed in")
            self.custom = cls
            if self.gui is not None:
                self.gui.add_class_option(cls.name)
            self.set_class(cls.name)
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
            self._refresh_selection(scene=False)
            self._sync_gui()

    def set_cmap(self, cmap: str) -> None:
        with self.lock:
            if cmap not in COLORMAPS:
                raise InputError(f"unknown colormap {cmap!r}; choose from {', '.join(COLORMAPS)}")
            if cmap == self.settings.cmap:
                return
            self.settings = self.settings.with_(cmap=cmap)
            self._send_colors("cmap")
            self._sync_gui()

    def set_space(self, space: str, step: float | None = None) -> None:
        """Another rotation grid: rebuilds points, glyphs and planes (new positions)."""
        with self.lock:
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
            if (space, st) == (self.settings.space, self.settings.step):
                return
            t0 = time.perf_counter()
            self.settings = self.settings.with_(space=space, step=st, sparsity=default_sparsity(space, st))
            self.selected = None
            self.view.clear_selection()
            self._rebuild_all()
            self._point_camera()
            self.timings.record("space", time.perf_counter() - t0)
            self._sync_gui()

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
            self._sync_gui()

    def upload_mesh(self, name: str, content: bytes) -> str:
        """Validate, load and select an uploaded mesh; returns its object key."""
        with self.lock:
            safe, mesh = load_uploaded_mesh(name, content)
            key = f"upload:{safe}"
            self.uploads[key] = glyph_from_mesh(key, mesh, f"upload {safe}")
            if self.gui is not None:
                self.gui.add_object_option(key)
            self.settings = self.settings.with_(obj="")  # force the rebuild even on re-upload
            self.set_object(key)
            return key

    def set_sparsity(self, sparsity: Sequence[int]) -> None:
        with self.lock:
            sp = tuple(max(1, int(s)) for s in sparsity)
            if len(sp) != 3:
                raise InputError(f"sparsity needs 3 values (alpha, beta, gamma), got {len(sp)}")
            if sp == self.settings.sparsity:
                return
            self.settings = self.settings.with_(sparsity=sp)  # type: ignore[arg-type]
            self._rebuild_glyphs()
            self._sync_gui()

    def set_glyph_pose(self, mode: str) -> None:
        with self.lock:
            if mode not in ("raw", "canonic"):
                raise InputError(f"glyph pose must be raw or canonic, got {mode!r}")
            if mode == self.settings.glyph_pose:
                return
            self.settings = self.settings.with_(glyph_pose=mode)  # type: ignore[arg-type]
            self.view.set_glyph_poses(sc.matrix_to_wxyz(self.glyph_rotations()))
            self._sync_gui()

    def set_check(self, on: bool) -> dict[str, int]:
        """Highlight the P2/P4 violations of ``sarr-viz check``; returns the counts."""
        with self.lock:
            on = bool(on)
            if on != self.settings.check:
                self.settings = self.settings.with_(check=on)
                self._send_colors("check")
                self.view.set_glyph_colors(self.glyph_colors())
                self._sync_gui()
            return dict(self.check_counts) if on else {}

    def set_visible(self, part: str, on: bool) -> None:
        with self.lock:
            key = f"show_{part}"
            if not hasattr(self.settings, key):
                raise InputError(f"unknown scene part {part!r}")
            self.settings = self.settings.with_(**{key: bool(on)})
            self.view.set_visible(part, bool(on))  # type: ignore[arg-type]
            self._sync_gui()

    # -- inspect ---------------------------------------------------------------------------
    def select(self, index: int | None) -> Any:
        """Select grid pose ``index`` (None clears): inspect panel, markers, both poses."""
        with self.lock:
            if index is None:
                self.selected = None
                self.info = None
                self.view.clear_selection()
                self._sync_gui()
                return None
            n = len(self.layout)
            if not 0 <= int(index) < n:
                raise InputError(f"pose index {index} is outside the grid (0..{n - 1})")
            if self.selected == int(index) and self.info is not None:
                return self.info
            self.selected = int(index)
            self._refresh_selection()
            return self.info

    def select_glyph(self, instance: int) -> Any:
        """Select the grid pose of glyph ``instance`` (the batched mesh's instance index)."""
        with self.lock:
            idx = self.view.glyph_index
            if not 0 <= int(instance) < len(idx):
                raise InputError(f"glyph {instance} does not exist ({len(idx)} glyphs)")
            return self.select(int(idx[int(instance)]))

    def select_ray(self, origin: Sequence[float], direction: Sequence[float]) -> int | None:
        """Select what a click ray hits: a glyph, else the nearest grid point along it."""
        with self.lock:
            lay = self.layout
            if self.settings.show_glyphs and len(self.view.glyph_index):
                gi = sc.pick_along_ray(origin, direction, self.view.glyph_positions(), self.view.glyph_radius)
                if gi is not None:
                    self.select_glyph(gi)
                    return self.selected
            if not self.settings.show_points:
                return None
            hit = sc.pick_along_ray(origin, direction, lay.positions, lay.point_size * 0.75)
            if hit is not None:
                self.select(hit)
            return hit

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
        from .inspect import depth_image, pose_info, side_by_side

        if self.selected is None:
            return
        lay = self.layout
        sym = self.sym
        info = pose_info(lay.grid.euler[self.selected], sym, self.selected)
        self.info = info
        if scene:
            g = self._glyph or self.glyph()
            canon_pos = sc.display_angles(np.radians(info.canonic_deg), lay.space) * sc.SCENE_UNITS_PER_DEG
            # Show the canonic point only where it lies inside the grid's box.
            inside = bool(np.all(canon_pos >= lay.lo * sc.SCENE_UNITS_PER_DEG - 1e-6) and np.all(canon_pos <= lay.hi * sc.SCENE_UNITS_PER_DEG + 1e-6))
            self.view.show_selection(lay.positions[self.selected], canon_pos if inside else None, g.vertices, g.faces, info.R, info.R_canonic)
            try:
                _, raw = depth_image(g.mesh, info.R)
                _, can = depth_image(g.mesh, info.R_canonic)
                self.depth_rgb = side_by_side(raw, can)
                self.depth_error = None
            except SarrVizError as exc:
                self.depth_rgb = None
                self.depth_error = str(exc)
        self._sync_gui()

    # -- predictions -------------------------------------------------------------------------
    def load_predictions(self, gt: str, pred: str, dataset: str | None = None, classes: str | None = None,
                         models: str | None = None, obj: str | None = None) -> Any:
        """Load a ground-truth and a prediction CSV (paths inside the allowed folders)."""
        from .predictions import load_prediction_set

        with self.lock:
            files = self.model.files
            ps = load_prediction_set(
                files.resolve(gt, "ground-truth CSV"),
                files.resolve(pred, "prediction CSV"),
                dataset=dataset or None,
                classes=files.resolve(classes, "class map") if classes else None,
                models=files.resolve_dir(models, "models folder") if models else None,
                glyph=obj or None,
            )
            return self.show_prediction_set(ps)

    def show_prediction_set(self, ps: Any) -> Any:
        """Show an already scored :class:`~sarr_viz.app.predictions.PredictionSet`."""
        with self.lock:
            self.predictions = ps
            self.prediction_selected = None
            self.view.clear_prediction()
            self.view.clear_prediction_cloud()
            if self.gui is not None:
                self.gui.show_predictions(ps)
            if len(ps):
                self.select_instance(0)
            return ps

    def select_instance(self, rank: int) -> Any:
        """Show instance ``rank`` (0 = largest error): GT, canonic GT and prediction meshes."""
        with self.lock:
            ps = self.predictions
            if ps is None:
                raise InputError("load a ground truth and a prediction CSV first")
            if not 0 <= int(rank) < len(ps):
                raise InputError(f"instance {rank} does not exist ({len(ps)} instances)")
            self.prediction_selected = int(rank)
            inst = ps.instance(int(rank))
            mesh = ps.mesh_for(inst.obj_id, self.model, self)
            lay = self.layout
            size = 0.22 * max(lay.extent, 1.0)
            # Further left than the inspected poses, top down: GT, canonic GT, prediction.
            anchor = np.array([lay.lo[0] * sc.SCENE_UNITS_PER_DEG - 2.6 * size, lay.center[1], lay.center[2] + 1.3 * size])
            self.view.show_prediction(mesh.vertices, mesh.faces, inst.poses(), anchor, size)
            if self.gui is not None:
                self.gui.show_instance(inst)
            return inst

    def show_all_instances(self, on: bool) -> None:
        with self.lock:
            ps = self.predictions
            if self.gui is not None:
                self.gui._set_quiet(lambda: setattr(self.gui.all_points, "value", bool(on)))
            if not on or ps is None:
                self.view.clear_prediction_cloud()
                return
            gt_pos, pred_pos, ok = ps.euler_positions(self.layout.space)
            self.view.show_prediction_cloud(gt_pos, pred_pos, ok)

    # ------------------------------------------------------------------------------------
    # errors and GUI sync
    def guarded(self, fn: Callable[[], Any]) -> Any:
        """Run ``fn``; show a user error in the GUI instead of raising (callbacks use this)."""
        try:
            out = fn()
        except (SarrVizError, ValueError, OSError) as exc:
            self.show_error(str(exc))
            return None
        except Exception as exc:  # never let one bad callback take the client down
            self.show_error(f"internal error: {type(exc).__name__}: {exc}")
            import traceback

            traceback.print_exc()
            return None
        self.clear_error()
        return out

    def show_error(self, message: str) -> None:
        with self.lock:
            self.error = message
            if self.gui is not None:
                self.gui.show_error(message)
            if self.client is not None:
                try:
                    self.client.add_notification("sarr-viz", message, color="red", auto_close_seconds=8.0)
                except Exception:
                    pass

    def clear_error(self) -> None:
        with self.lock:
            if self.error is not None:
                self.error = None
                if self.gui is not None:
                    self.gui.show_error(None)

    def _sync_gui(self) -> None:
        if self.gui is not None:
            self.gui.sync()

    def close(self) -> None:
        """Forget the client's scene nodes (called on disconnect)."""
        with self.lock:
            self.predictions = None
            self.uploads.clear()


def kappa_note(sym: SymmetryClass) -> str:
    """One line about a class for the GUI: kappa, description, known SO(3) failures."""
    why = known_failure(sym.kappa)
    base = f"κ = ({sym.kappa_str})" + (f" — {sym.description}" if sym.description else "")
    if sym.object_ids:
        base += f"; objects {', '.join(str(i) for i in sym.object_ids)}"
    if why:
        base += f"\n\n⚠ SARR is known not to hold on SO(3) here: {why}"
    return base

