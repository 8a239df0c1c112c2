"""THE offscreen renderer of the project: depth, masks and colour images of meshes at BOP poses.

Every module that renders (the web app's inspect panel, the plot overlays, the synthetic
dataset generator) goes through :func:`get_renderer`, which wraps the one
``pyrender.OffscreenRenderer`` a process may hold (a second EGL renderer fails with EGL
error 12296).  The handle it returns is cheap; all handles share that renderer, and every
render call holds a process-wide lock, so threads may render concurrently.

Conventions (SPEC §1, BOP):

* A pose ``(R, t)`` maps model to camera coordinates: ``x_cam = R @ x_model + t``, ``t``
  in millimetres (mesh units are taken to be mm).
* The camera looks down ``+z`` with ``x`` right and ``y`` down (OpenCV/BOP); pixel
  ``(u, v)`` = column, row, with pixel centres at integer coordinates, so a point projects
  to ``u = fx x / z + cx``, ``v = fy y / z + cy``.  pyrender/OpenGL looks down ``-z`` with
  ``y`` up and puts pixel centres at ``+0.5``; both conversions happen here, once.
* Depth images hold the z coordinate in the camera frame (mm), 0 where no surface is
  seen (BOP's depth convention).

pyrender is imported lazily: ``PYOPENGL_PLATFORM`` defaults to ``egl`` (headless) and
numpy 2's missing ``np.infty`` is restored first.  Where EGL cannot start, the first
render call raises :class:`RenderError` naming the packages to install.
"""

from __future__ import annotations

import functools
import math
import os
import sys
import threading
import types
import weakref
from collections import OrderedDict
from typing import TYPE_CHECKING, Any, Callable, Sequence

import numpy as np

from .errors import SarrVizError

if TYPE_CHECKING:  # pragma: no cover
    import trimesh

__all__ = [
    "RenderError",
    "Renderer",
    "get_renderer",
    "default_intrinsics",
    "fit_distance",
    "INSTALL_HINT",
    "projected_boxes",
    "render_depth_crops",
]

INSTALL_HINT = (
    "offscreen rendering needs EGL and OpenGL: on Debian/Ubuntu `apt-get install libegl1 libgl1 "
    "libegl-mesa0` (plus `pip install pyrender PyOpenGL==3.1.0`), or set PYOPENGL_PLATFORM=osmesa "
    "with libosmesa6 installed"
)

# OpenGL's camera looks down -z with y up; BOP's looks down +z with y down.  With the
# scene expressed in BOP camera coordinates, the pyrender camera pose is this flip.
_CV_TO_GL = np.diag([1.0, -1.0, -1.0, 1.0])
_MESH_CACHE_SIZE = 64
_PYRENDER_SAMPLES = 4  # pyrender's multisampling (its main framebuffer)
_ROWS_STEP = 256  # atlas framebuffers grow in steps of this many rows (each new size reallocates)


class RenderError(SarrVizError, RuntimeError):
    """Offscreen rendering is unavailable or failed; the message says what to install."""


def default_intrinsics(width: int = 128, height: int = 128, fov_deg: float = 30.0) -> np.ndarray:
    """A pinhole ``K`` with square pixels and the principal point at the image centre.

    Args:
        width, height: image size in pixels.
        fov_deg: horizontal field of view in degrees.

    Returns:
        ``(3, 3)`` float64 ``[[f, 0, cx], [0, f, cy], [0, 0, 1]]`` with
        ``f = (width / 2) / tan(fov / 2)``, ``cx = (width - 1) / 2``, ``cy = (height - 1) / 2``
        (pixel centres at integer coordinates).
    """
    if width < 1 or height < 1:
        raise ValueError(f"image size must be positive, got {width}x{height}")
    if not 0.0 < fov_deg < 180.0:
        raise ValueError(f"field of view must lie in (0, 180) degrees, got {fov_deg}")
    f = (width / 2.0) / math.tan(math.radians(fov_deg) / 2.0)
    return np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0.0, 0.0, 1.0]])


def _check_K(K: Any) -> np.ndarray:
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3):
        raise ValueError(f"expected a (3, 3) camera matrix K, got shape {K.shape}")
    return K


def _mesh_radius(mesh: "trimesh.Trimesh") -> float:
    """Radius of the sphere about the model origin that holds every vertex (mm)."""
    v = np.asarray(mesh.vertices, dtype=np.float64)
    if v.size == 0:
        raise ValueError("cannot render an empty mesh (no vertices)")
    return float(np.sqrt((v * v).sum(axis=1).max()))


def fit_distance(mesh: "trimesh.Trimesh", K: Any, size: tuple[int, int] | int, fill: float = 0.8) -> float:
    """Camera distance (mm) at which the mesh fills ``fill`` of the image in any pose.

    The mesh's bounding sphere about its model origin (the point the pose's ``t``
    places) is made to project to a disc whose radius is ``fill`` times the distance from
    the principal point to the nearest image border.  Use it as ``t = (0, 0, d)``.

    Args:
        mesh: the mesh (mm).
        K: ``(3, 3)`` intrinsics.
        size: ``(width, height)`` in pixels, or one int for a square image.
        fill: fraction of the half-image the object spans, in (0, 1].

    Returns:
        The distance along the optical axis, mm.
    """
    K = _check_K(K)
    w, h = (size, size) if isinstance(size, (int, np.integer)) else size
    if not 0.0 < fill <= 1.0:
        raise ValueError(f"fill must lie in (0, 1], got {fill}")
    r = _mesh_radius(mesh)
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    # Pixels from the principal point to the nearest border, converted to a tangent.
    half = min(cx + 0.5, w - 0.5 - cx, cy + 0.5, h - 0.5 - cy)
    tan_half = fill * half / max(fx, fy)
    if tan_half <= 0:
        raise ValueError(f"the principal point ({cx}, {cy}) lies outside the {w}x{h} image")
    # A sphere of radius r at distance d subtends a cone of half-angle asin(r / d).
    return float(r / math.sin(math.atan(tan_half)))


def _pose_matrix(R: Any, t_mm: Any) -> np.ndarray:
    R = np.asarray(R, dtype=np.float64)
    t = np.asarray(t_mm, dtype=np.float64).reshape(-1)
    if R.shape != (3, 3):
        raise ValueError(f"expected a (3, 3) rotation R, got shape {R.shape}")
    if t.shape != (3,):
        raise ValueError(f"expected a translation t of 3 numbers (mm), got shape {np.asarray(t_mm).shape}")
    if not (np.isfinite(R).all() and np.isfinite(t).all()):
        raise ValueError("cannot render a pose with non-finite R or t")
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def _identity(obj: Any) -> Any:
    return obj


class _Entry:
    """A cached pyrender mesh and the scene nodes that currently show it."""

    __slots__ = ("ref", "hash", "mesh", "nodes")

    def __init__(self, ref: Any, mesh_hash: int, mesh: Any) -> None:
        self.ref = ref
        self.hash = mesh_hash
        self.mesh = mesh
        self.nodes: list[Any] = []


def _no_viewer(*args: Any, **kwargs: Any) -> Any:
    raise RenderError("pyrender's on-screen Viewer is not loaded by sarr_viz.render (offscreen only); "
                      "import pyrender before sarr_viz renders to use it")


def _skip_pyrender_viewer() -> None:
    """pyrender's package imports its on-screen viewer and with it pyglet (0.12 s of CPU at
    every start, in every render worker); offscreen rendering never uses it."""
    stub = types.ModuleType("pyrender.viewer")
    stub.Viewer = _no_viewer  # type: ignore[attr-defined]
    sys.modules.setdefault("pyrender.viewer", stub)


def _planes(items: Sequence[tuple[Any, np.ndarray, Any]]) -> tuple[float, float]:
    """Near and far planes (mm) hugging the meshes of a pass: depth-buffer precision where it matters."""
    near, far = math.inf, 0.0
    for mesh, pose, _ in items:
        r = _mesh_radius(mesh)
        z = float(pose[2, 3])
        near, far = min(near, z - 1.01 * r), max(far, z + 1.01 * r)
    far = max(far, 2.0)
    return min(max(near, far * 1e-4, 1e-3), far * 0.5), far


def _sample_position() -> tuple[float, float] | None:
    """Where sample 0 of a pixel with pyrender's samples lies (GL window coordinates), asked of
    the current context on a small framebuffer made for the question; None if GL cannot say."""
    from OpenGL import GL

    try:
        buf, fb = GL.glGenRenderbuffers(1), GL.glGenFramebuffers(1)
        GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, buf)
        GL.glRenderbufferStorageMultisample(GL.GL_RENDERBUFFER, _PYRENDER_SAMPLES, GL.GL_DEPTH_COMPONENT24, 8, 8)
        GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, fb)
        GL.glFramebufferRenderbuffer(GL.GL_DRAW_FRAMEBUFFER, GL.GL_DEPTH_ATTACHMENT, GL.GL_RENDERBUFFER, buf)
        pos = np.zeros(2, np.float32)
        GL.glGetMultisamplefv(GL.GL_SAMPLE_POSITION, 0, pos)
        GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, 0)
        GL.glDeleteFramebuffers(1, [fb])
        GL.glDeleteRenderbuffers(1, [buf])
        return float(pos[0]), float(pos[1])
    except Exception:  # an old GL without the query
        return None


def _set_samples(inner: Any, samples: int) -> None:
    """Give pyrender's multisample framebuffer (colour and depth) ``samples`` samples (0: one, plain)."""
    from OpenGL import GL

    w, h = inner._main_fb_dims
    for buf, fmt in ((inner._main_cb_ms, GL.GL_RGBA), (inner._main_db_ms, GL.GL_DEPTH_COMPONENT24)):
        GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, buf)
        GL.glRenderbufferStorageMultisample(GL.GL_RENDERBUFFER, samples, fmt, w, h)


def _read_raw_depth(framebuffer: int, width: int, height: int, rows: int) -> np.ndarray:
    """``(rows, width)`` float32 depth buffer of the top ``rows`` rows of a single-sampled
    ``width x height`` framebuffer, rows bottom to top (GL's order)."""
    from OpenGL import GL

    rows = min(rows, height)
    GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, framebuffer)
    buf = GL.glReadPixels(0, height - rows, width, rows, GL.GL_DEPTH_COMPONENT, GL.GL_FLOAT)
    return np.frombuffer(buf, np.float32).reshape(rows, width)


def _linear_depth(raw: np.ndarray, near: float, far: float) -> np.ndarray:
    """Window depth in [0, 1] -> camera z (mm), 0 where the background shows.

    pyrender's conversion (its ``_read_main_framebuffer``), the same float32 operations in
    the same order, so a crop converted here equals the same pixels converted by pyrender.

    Args:
        raw: ``(h, w)`` float32 depth buffer values (1 = background).
        near, far: the pass's planes (mm).

    Returns:
        ``(h, w)`` float32 z in mm (a new array).
    """
    z = np.multiply(raw, 2.0, dtype=np.float32)  # in place from here: fewer passes, the same values
    z -= 1.0
    z *= far - near
    np.subtract(far + near, z, out=z)
    np.divide(2.0 * near * far, z, out=z)
    z[raw == 1.0] = 0.0
    return z


class _Backend:
    """The process-wide pyrender state: one OffscreenRenderer, one scene, a mesh cache."""

    def __init__(self) -> None:
        self.lock = threading.RLock()
        self.pid = os.getpid()
        self._pyrender: Any = None
        self._renderer: Any = None
        self._scene: Any = None
        self._camera: Any = None
        self._camera_node: Any = None
        self._light_node: Any = None
        self._cache: "OrderedDict[tuple, _Entry]" = OrderedDict()
        self._error: RenderError | None = None
        # Depth-only atlas passes render single-sampled and read the raw depth buffer
        # (:meth:`render_raw_depth`); every other pass keeps pyrender's 4x multisampling.
        self._samples = _PYRENDER_SAMPLES  # the samples of pyrender's framebuffer now
        self._want_samples = _PYRENDER_SAMPLES
        self._sample0: tuple[float, float] | None = None
        self._raw_rows = 0  # the rows a raw pass reads back

    # -- set-up --------------------------------------------------------------------------
    def _import(self) -> Any:
        os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
        if not hasattr(np, "infty"):  # pyrender still uses np.infty, removed in numpy 2
            np.infty = np.inf  # type: ignore[attr-defined]
        if "pyrender" not in sys.modules:
            _skip_pyrender_viewer()
        try:
            import pyrender
        except Exception as exc:  # ImportError, or OpenGL failing to load libEGL
            raise RenderError(f"cannot import pyrender ({type(exc).__name__}: {exc}); {INSTALL_HINT}") from exc
        return pyrender

    def _start(self, width: int, height: int) -> None:
        if self._error is not None:
            raise self._error
        pyrender = self._import()
        try:
            self._renderer = pyrender.OffscreenRenderer(width, height)
        except Exception as exc:
            platform = os.environ.get("PYOPENGL_PLATFORM", "")
            self._error = RenderError(
                f"cannot start the offscreen renderer (PYOPENGL_PLATFORM={platform}; "
                f"{type(exc).__name__}: {exc}); {INSTALL_HINT}"
            )
            raise self._error from exc
        self._pyrender = pyrender
        self._hook(self._renderer._renderer)
        self._sample0 = _sample_position()  # the context is current after OffscreenRenderer()
        self._release()
        self._scene = pyrender.Scene(bg_color=np.zeros(4), ambient_light=np.zeros(3))
        self._camera = pyrender.IntrinsicsCamera(fx=100.0, fy=100.0, cx=64.0, cy=64.0, znear=1.0, zfar=1000.0)
        self._camera_node = self._scene.add(self._camera, pose=_CV_TO_GL)
        light = pyrender.DirectionalLight(color=np.ones(3), intensity=0.0)
        # A head-light: attached at the camera, shining along its view direction.
        self._light_node = self._scene.add(light, pose=_CV_TO_GL)

    def _hook(self, inner: Any) -> None:
        """Wrap two methods of pyrender's renderer ``inner`` (on the instance): its framebuffer set-up,
        to give the framebuffer the samples the pass wants, and its read-back, to hand single-sampled
        passes the raw depth buffer (no multisample resolve, no colour blit, no conversion of the
        whole atlas: :func:`render_depth_crops` converts only its crops)."""
        configure, read = inner._configure_main_framebuffer, inner._read_main_framebuffer

        def configure_samples() -> None:
            if inner._main_fb is None or inner._main_fb_dims != (inner.viewport_width, inner.viewport_height):
                configure()  # pyrender (re)creates its framebuffers with 4 samples
                self._samples = _PYRENDER_SAMPLES
            if self._samples != self._want_samples:
                _set_samples(inner, self._want_samples)
                self._samples = self._want_samples

        def read_raw(scene: Any, flags: Any) -> Any:
            if self._want_samples != 0:
                return read(scene, flags)
            width, height = inner._main_fb_dims
            return _read_raw_depth(inner._main_fb_ms, width, height, self._raw_rows)

        inner._configure_main_framebuffer = configure_samples
        inner._read_main_framebuffer = read_raw

    def _release(self) -> None:
        """Make the GL context not current, so that the next call may come from another thread.

        pyrender's EGL platform leaves its context current on the rendering thread (its
        ``make_uncurrent`` does nothing), and EGL refuses to make a context current on a
        second thread while a first holds it (EGL_BAD_ACCESS, 12290).
        """
        platform = getattr(self._renderer, "_platform", None)
        display = getattr(platform, "_egl_display", None)
        if display is not None:
            from OpenGL.EGL import EGL_NO_CONTEXT, EGL_NO_SURFACE, eglMakeCurrent

            eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT)

    def ensure(self, width: int, height: int) -> None:
        if self.pid != os.getpid():
            if self._renderer is not None:
                # Mesa's render threads do not survive fork(): a child of a process that has
                # rendered hangs in its first glReadPixels, even with a new context.
                raise RenderError(
                    "cannot render in a process forked after its parent started the offscreen renderer "
                    "(EGL/Mesa hang there); use the 'spawn' start method (e.g. DataLoader(..., "
                    "multiprocessing_context='spawn')) or render only in the children"
                )
            self.__init__()  # type: ignore[misc]
        if self._renderer is None:
            self._start(width, height)
        r = self._renderer
        if r.viewport_width != width or r.viewport_height != height:
            r.viewport_width = width
            r.viewport_height = height

    # -- meshes --------------------------------------------------------------------------
    def _entry(self, mesh: "trimesh.Trimesh", rgba: tuple[float, ...] | None, smooth: bool) -> _Entry:
        try:
            mesh_hash = hash(mesh)
        except TypeError:
            mesh_hash = id(mesh)
        key = (id(mesh), rgba, smooth)
        entry = self._cache.get(key)
        if entry is not None and entry.ref() is mesh and entry.hash == mesh_hash:
            self._cache.move_to_end(key)
            return entry
        if entry is not None:  # a different (or changed) mesh under a recycled id
            self._drop(key)
        pyrender = self._pyrender
        material = None
        if rgba is not None:
            material = pyrender.MetallicRoughnessMaterial(
                baseColorFactor=list(rgba),
                metallicFactor=0.0,
                roughnessFactor=0.8,
                alphaMode="BLEND" if rgba[3] < 1.0 else "OPAQUE",
                doubleSided=True,
            )
        pmesh = pyrender.Mesh.from_trimesh(mesh, material=material, smooth=smooth)
        ref: Callable[[], Any]
        try:
            ref = weakref.ref(mesh)
        except TypeError:  # objects without weakref support stay alive
            ref = functools.partial(_identity, mesh)
        entry = _Entry(ref, mesh_hash, pmesh)
        self._cache[key] = entry
        while len(self._cache) > _MESH_CACHE_SIZE:
            self._drop(next(iter(self._cache)))
        return entry

    def _drop(self, key: tuple) -> None:
        entry = self._cache.pop(key)
        for node in entry.nodes:
            self._scene.remove_node(node)
        entry.nodes.clear()  # pyrender frees the GL buffers at the next render

    def _place(self, items: Sequence[tuple[Any, np.ndarray, tuple[float, ...] | None]], smooth: bool) -> None:
        """Show exactly ``items`` (mesh, 4x4 pose, rgba) in the scene; hide every other mesh."""
        wanted: dict[int, tuple[_Entry, list[np.ndarray]]] = {}
        for mesh, pose, rgba in items:
            entry = self._entry(mesh, rgba, smooth)
            wanted.setdefault(id(entry), (entry, []))[1].append(pose)
        shown = {id(e) for e, _ in wanted.values()}
        for entry in self._cache.values():
            if id(entry) not in shown:
                entry.mesh.is_visible = False
        for entry, poses in wanted.values():
            entry.mesh.is_visible = True
            while len(entry.nodes) < len(poses):
                entry.nodes.append(self._scene.add(entry.mesh, pose=np.eye(4)))
            # Keep one node (so the GL buffers stay uploaded); drop the extras.
            while len(entry.nodes) > len(poses):
                self._scene.remove_node(entry.nodes.pop())
            for node, pose in zip(entry.nodes, poses):
                self._scene.set_pose(node, pose)

    def _place_instanced(self, items: Sequence[tuple[Any, np.ndarray, Any]]) -> list[Any]:
        """Show ``items`` (mesh, 4x4 pose, _) as one instanced node per mesh (hiding every other
        mesh); returns the nodes, which are for one pass (the caller removes them).

        One draw call per mesh, not per item: pyrender's per-node Python work (~0.2 ms) dominated
        passes of many small crops.  The node's pose is the identity and each instance's matrix
        the item's pose: the shader's product is the same as for a node at that pose.
        """
        pyrender = self._pyrender
        groups: dict[int, tuple[_Entry, list[np.ndarray]]] = {}
        for mesh, pose, _ in items:
            entry = self._entry(mesh, None, False)
            groups.setdefault(id(entry), (entry, []))[1].append(pose)
        for entry in self._cache.values():
            entry.mesh.is_visible = False
        nodes = []
        for entry, poses in groups.values():
            prims = [pyrender.Primitive(positions=p.positions, indices=p.indices, material=p.material, mode=p.mode,
                                        poses=np.stack(poses)) for p in entry.mesh.primitives]
            nodes.append(self._scene.add(pyrender.Mesh(prims)))
        return nodes

    # -- rendering -----------------------------------------------------------------------
    def _set_camera(self, K: np.ndarray, near: float, far: float) -> None:
        cam = self._camera
        cam.fx, cam.fy = float(K[0, 0]), float(K[1, 1])
        # OpenGL puts pixel centres at +0.5; BOP/OpenCV at integer coordinates.
        cam.cx, cam.cy = float(K[0, 2]) + 0.5, float(K[1, 2]) + 0.5
        cam.znear, cam.zfar = near, far

    def render(
        self,
        width: int,
        height: int,
        K: np.ndarray,
        items: Sequence[tuple[Any, np.ndarray, tuple[float, ...] | None]],
        depth_only: bool,
        light: float = 0.0,
        ambient: float = 0.0,
        background: Sequence[float] = (0.0, 0.0, 0.0),
        smooth: bool = False,
    ) -> Any:
        with self.lock:
            self.ensure(width, height)
            self._set_camera(K, *_planes(items))
            self._place(items, smooth)
            pyrender = self._pyrender
            flags = pyrender.RenderFlags.DEPTH_ONLY if depth_only else pyrender.RenderFlags.RGBA
            if not depth_only:
                self._light_node.light.intensity = float(light)
                self._scene.ambient_light = np.full(3, float(ambient))
                self._scene.bg_color = np.array([*background[:3], 1.0], dtype=np.float64)
            return self._draw(flags, _PYRENDER_SAMPLES)

    def render_raw_depth(self, width: int, rows: int, K: np.ndarray,
                         items: Sequence[tuple[Any, np.ndarray, tuple[float, ...] | None]]) -> tuple[np.ndarray, float, float]:
        """One single-sampled depth-only pass of the top ``rows`` rows of a ``width``-wide image.

        The framebuffer keeps the largest height asked for at this width, in steps of
        :data:`_ROWS_STEP` rows (a new size makes pyrender reallocate its framebuffers); only
        the top ``rows`` are read back.

        Returns:
            ``(raw, near, far)``: ``(rows, width)`` float32 window depth in [0, 1]
            (1 = background), rows top to bottom (a view: convert with :func:`_linear_depth`),
            and the pass's near and far planes (mm).
        """
        with self.lock:
            fb_width, fb_height = getattr(getattr(self._renderer, "_renderer", None), "_main_fb_dims", (0, 0))
            tall = int(fb_height or 0) if fb_width == width else 0  # the framebuffer's height, not the last viewport's
            self.ensure(width, max(-(-rows // _ROWS_STEP) * _ROWS_STEP, tall))
            self._raw_rows = rows
            near, far = _planes(items)
            self._set_camera(K, near, far)
            nodes = self._place_instanced(items)
            try:
                raw = self._draw(self._pyrender.RenderFlags.DEPTH_ONLY, 0)
            finally:
                for node in nodes:  # pyrender frees their GL buffers at the next render
                    self._scene.remove_node(node)
            return raw[::-1], near, far

    def sample0(self, width: int, height: int) -> tuple[float, float]:
        """Where a multisampled pass samples the depth it reads back: a pixel's first sample, GL
        window coordinates, y up ((0.375, 0.125) in Mesa's 4x pattern; else the pixel centre)."""
        with self.lock:
            self.ensure(width, height)
            return self._sample0 if self._sample0 is not None else (0.5, 0.5)

    def _draw(self, flags: Any, samples: int) -> Any:
        """pyrender's render of the scene as placed, into a framebuffer of ``samples`` samples."""
        self._want_samples = samples
        try:
            return self._renderer.render(self._scene, flags=flags)
        except Exception as exc:
            raise RenderError(f"offscreen rendering failed ({type(exc).__name__}: {exc}); {INSTALL_HINT}") from exc
        finally:
            self._want_samples = _PYRENDER_SAMPLES
            self._release()


def projected_boxes(vertices: Any, R: Any, t_mm: Any, K: Any, width: int, height: int, pad: int = 2,
                    clip: bool = True) -> np.ndarray:
    """Pixel boxes holding a mesh's projection at ``I`` poses, clipped to the image.

    The projection of a triangle lies in the box of its projected corners, so the box of the
    projected vertices (plus ``pad`` pixels) holds every rendered pixel of a mesh in front of
    the camera.

    Args:
        vertices: ``(N, 3)`` mesh vertices (mm).
        R, t_mm: ``(I, 3, 3)`` and ``(I, 3)`` poses.
        K: ``(3, 3)`` or ``(I, 3, 3)`` intrinsics.
        width, height: image size.
        pad: pixels added on every side.
        clip: clip the boxes to the image (False: the whole projection, also outside it).

    Returns:
        ``(I, 4)`` int64 ``[x0, y0, x1, y1]`` (exclusive ends; empty where nothing is seen;
        the whole image where a vertex is behind the camera, with or without ``clip``).
    """
    v = np.asarray(vertices, np.float64).reshape(-1, 3)
    Rs, ts = np.asarray(R, np.float64), np.asarray(t_mm, np.float64)
    Ks = np.broadcast_to(np.asarray(K, np.float64), (len(Rs), 3, 3))
    cam = np.einsum("iab,nb->ina", Rs, v) + ts[:, None]
    q = np.einsum("iab,inb->ina", Ks, cam)
    behind = (cam[..., 2] <= 1e-6).any(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = q[..., :2] / q[..., 2:3]
    lo = np.floor(np.nan_to_num(uv.min(axis=1), nan=0.0)) - pad
    hi = np.ceil(np.nan_to_num(uv.max(axis=1), nan=0.0)) + pad + 1
    size = np.array([width, height], np.float64)
    if clip:
        lo, hi = np.clip(lo, 0, size), np.clip(hi, 0, size)
    lo = np.where(behind[:, None], 0.0, lo)
    hi = np.where(behind[:, None], size, hi)
    return np.concatenate([lo, np.maximum(hi, lo)], axis=1).astype(np.int64)


def _shelves(sizes: np.ndarray, max_width: int) -> tuple[np.ndarray, int, int]:
    """Shelf packing: ``(n, 2)`` ``(w, h)`` boxes -> ``(n, 2)`` positions, atlas width and height."""
    pos = np.zeros((len(sizes), 2), np.int64)
    x = y = shelf = width = 0
    for k, (w, h) in enumerate(sizes.tolist()):
        if x + w > max_width and x > 0:
            x, y, shelf = 0, y + shelf, 0
        pos[k] = (x, y)
        x, shelf, width = x + w, max(shelf, h), max(width, x + w)
    return pos, max(width, 1), max(y + shelf, 1)


def render_depth_crops(items: Sequence[tuple[Any, Any, Any, Any, Sequence[int]]], max_side: int = 2048) -> list[np.ndarray]:
    """Depth of many meshes, each alone in its own camera, in few render passes.

    Each item's crop ``[x0, y0, x1, y1]`` of its own image is laid out in one large image
    (an atlas), and its camera-frame points ``p`` are mapped by the affine map that keeps
    ``z`` and moves its pixels there (``x' = (fx x + (cx - x0 + X - cx') z) / fx'``, the same
    for y), so one pass renders all of them (one instanced draw per mesh, single-sampled, the
    crops shifted onto the sample a multisampled render reads back: :func:`_atlas_pose`).  A
    crop must hold the item's whole projection (:func:`projected_boxes`, ``clip=False``), or its
    pixels show in a neighbour's.  Values equal :meth:`Renderer.render_depth`'s up to rounding.

    Args:
        items: ``(mesh, R, t_mm, K, box)`` per object.
        max_side: the largest atlas side in pixels (more passes beyond it).

    Returns:
        One ``(y1 - y0, x1 - x0)`` float32 depth crop per item (mm, 0 = background).
    """
    boxes = np.array([np.asarray(b, np.int64).reshape(4) for *_, b in items], np.int64).reshape(-1, 4)
    sizes = np.maximum(boxes[:, 2:] - boxes[:, :2], 0)
    if (sizes > max_side).any():
        raise ValueError(f"a crop is larger than the atlas ({sizes.max()} > {max_side} px)")
    out: list[np.ndarray] = [np.zeros((int(h), int(w)), np.float32) for w, h in sizes.tolist()]
    todo = [k for k in range(len(items)) if sizes[k].min() > 0]
    while todo:
        pos, aw, ah = _shelves(sizes[todo], max_side)
        fit = [i for i, (x, y) in enumerate(pos.tolist()) if y + sizes[todo[i], 1] <= max_side]
        batch = [todo[i] for i in fit]
        pos = pos[fit]
        ah = int(max(y + sizes[k, 1] for k, (x, y) in zip(batch, pos.tolist())))
        # Few distinct atlas sizes: a new size reallocates the renderer's framebuffers.
        aw, ah = max_side if len(todo) > len(batch) or aw > max_side // 2 else aw, min(max_side, -(-ah // 32) * 32)
        sample0 = _BACKEND.sample0(int(aw), int(ah))
        placed = [(items[k][0], _atlas_pose(items[k], boxes[k], X, Y, sample0), None) for k, (X, Y) in zip(batch, pos.tolist())]
        raw, near, far = _BACKEND.render_raw_depth(int(aw), int(ah), _ATLAS_K, placed)
        for k, (X, Y) in zip(batch, pos.tolist()):
            w, h = sizes[k].tolist()
            out[k] = _linear_depth(raw[Y:Y + h, X:X + w], near, far)
        todo = [k for k in todo if k not in set(batch)]
    return out


_ATLAS_K = np.array([[1000.0, 0.0, 0.0], [0.0, 1000.0, 0.0], [0.0, 0.0, 1.0]])


def _atlas_pose(item: tuple[Any, Any, Any, Any, Any], box: np.ndarray, X: int, Y: int, sample0: tuple[float, float]) -> np.ndarray:
    """The 4x4 map (pose, then the affine map that keeps z) putting an item's crop at ``(X, Y)`` of the atlas.

    The atlas pass is single-sampled (a pixel sees its centre) while a multisampled render
    reads back the depth of the pixel's first sample (``sample0``, GL window coordinates,
    y up): the crop is shifted by the difference, so that both see the same points and give
    the same silhouettes.

    Args:
        item: ``(mesh, R, t_mm, K, box)``.
        box: ``(4,)`` the crop ``[x0, y0, x1, y1]`` in the item's image.
        X, Y: the crop's place in the atlas (px).
        sample0: the sample position (:meth:`_Backend.sample0`).
    """
    _, R, t, K, _ = item
    Kk, Ka = _check_K(K), _ATLAS_K
    dx, dy = 0.5 - sample0[0], sample0[1] - 0.5  # image coordinates, y down
    A = np.eye(4)
    A[0, 0], A[0, 1], A[0, 2] = Kk[0, 0] / Ka[0, 0], Kk[0, 1] / Ka[0, 0], (Kk[0, 2] + dx - box[0] + X - Ka[0, 2]) / Ka[0, 0]
    A[1, 1], A[1, 2] = Kk[1, 1] / Ka[1, 1], (Kk[1, 2] + dy - box[1] + Y - Ka[1, 2]) / Ka[1, 1]
    return A @ _pose_matrix(R, t)


_BACKEND = _Backend()
_HANDLES: dict[tuple[int, int], "Renderer"] = {}
_HANDLES_LOCK = threading.Lock()


class Renderer:
    """A handle on the process's one offscreen renderer, with its image size.

    Get it with :func:`get_renderer`; never construct ``pyrender.OffscreenRenderer``
    yourself.  Methods are thread-safe (they serialise on one lock).

    Attributes:
        width, height: image size in pixels.
        K: the default intrinsics, :func:`default_intrinsics` ``(width, height)``.
    """

    def __init__(self, width: int, height: int) -> None:
        if int(width) < 1 or int(height) < 1:
            raise ValueError(f"image size must be positive, got {width}x{height}")
        self.width = int(width)
        self.height = int(height)
        self.K = default_intrinsics(self.width, self.height)

    def __repr__(self) -> str:
        return f"Renderer({self.width}x{self.height})"

    def _K(self, K: Any) -> np.ndarray:
        return self.K if K is None else _check_K(K)

    def render_depth(self, mesh: "trimesh.Trimesh", R: Any, t_mm: Any, K: Any = None) -> np.ndarray:
        """Depth image of one mesh at pose ``(R, t)``.

        Args:
            mesh: a ``trimesh.Trimesh`` in mm (cached by identity; do not mutate it between
                calls without changing its content hash, which trimesh tracks).
            R: ``(3, 3)`` model-to-camera rotation.
            t_mm: ``(3,)`` translation, mm; the camera looks down ``+z``.
            K: ``(3, 3)`` intrinsics (default :attr:`K`).

        Returns:
            ``(height, width)`` float32: camera-frame z in mm, 0 where the background shows.
        """
        return self.render_depth_items([(mesh, R, t_mm)], K)

    def render_depth_items(self, items: Sequence[tuple[Any, Any, Any]], K: Any = None) -> np.ndarray:
        """Depth image of several ``(mesh, R, t_mm)`` together (nearest surface wins)."""
        placed = [(m, _pose_matrix(R, t), None) for m, R, t in items]
        if not placed:
            return np.zeros((self.height, self.width), np.float32)
        depth = _BACKEND.render(self.width, self.height, self._K(K), placed, depth_only=True)
        return np.ascontiguousarray(depth, dtype=np.float32)

    def render_mask(self, mesh: "trimesh.Trimesh", R: Any, t_mm: Any, K: Any = None) -> np.ndarray:
        """Silhouette of one mesh: ``(height, width)`` bool, True where the mesh is seen."""
        return self.render_depth(mesh, R, t_mm, K) > 0

    def render_labels(self, items: Sequence[tuple[Any, Any, Any]], K: Any = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Depth of a scene of several meshes and which one is seen at each pixel.

        Each item is rendered alone and the results are composed (exact z-buffering, one
        pass per item), which also gives every item's full, unoccluded silhouette.

        Args:
            items: ``(mesh, R, t_mm)`` per object.
            K: intrinsics (default :attr:`K`).

        Returns:
            ``(depth, labels, depths)``: the scene's ``(H, W)`` float32 depth in mm (0 =
            background); ``(H, W)`` int16 index of the visible item (-1 = background); and
            ``(n, H, W)`` float32 depth of each item alone (its full silhouette is ``> 0``).
        """
        Kc = self._K(K)
        if not items:
            empty = np.zeros((self.height, self.width), np.float32)
            return empty, np.full(empty.shape, -1, np.int16), np.zeros((0, *empty.shape), np.float32)
        depths = np.stack([self.render_depth(m, R, t, Kc) for m, R, t in items])
        z = np.where(depths > 0, depths, np.inf)
        labels = np.argmin(z, axis=0).astype(np.int16)
        scene = np.min(z, axis=0)
        labels[~np.isfinite(scene)] = -1
        scene[~np.isfinite(scene)] = 0.0
        return scene.astype(np.float32), labels, depths

    def render_color(
        self,
        items: Sequence[tuple[Any, Any, Any, Sequence[float]]],
        K: Any = None,
        light: float = 3.0,
        ambient: float = 0.35,
        background: Sequence[float] = (1.0, 1.0, 1.0),
        smooth: bool = False,
    ) -> np.ndarray:
        """Shaded colour image of several meshes, each in its own colour.

        Args:
            items: ``(mesh, R, t_mm, rgba)`` per object; ``rgba`` four numbers in [0, 1] or
                [0, 255] (alpha < 1 blends), e.g. ground truth green and prediction blue.
            K: intrinsics (default :attr:`K`).
            light: intensity of a directional head-light at the camera.
            ambient: ambient light level in [0, 1].
            background: RGB in [0, 1].
            smooth: smooth vertex normals (default flat faces, which read better for CAD).

        Returns:
            ``(height, width, 3)`` uint8 RGB.
        """
        placed = []
        for item in items:
            if len(item) != 4:
                raise ValueError(f"render_color items are (mesh, R, t_mm, rgba); got {len(item)} fields")
            mesh, R, t, rgba = item
            c = np.asarray(rgba, dtype=np.float64).reshape(-1)
            if c.shape not in ((3,), (4,)):
                raise ValueError(f"rgba must have 3 or 4 entries, got {np.asarray(rgba).shape}")
            if c.max() > 1.0:
                c = c / 255.0
            if c.shape == (3,):
                c = np.append(c, 1.0)
            placed.append((mesh, _pose_matrix(R, t), tuple(float(x) for x in np.clip(c, 0.0, 1.0))))
        if not placed:
            bg = (np.clip(np.asarray(background[:3], float), 0, 1) * 255).round().astype(np.uint8)
            return np.broadcast_to(bg, (self.height, self.width, 3)).copy()
        color, _ = _BACKEND.render(
            self.width, self.height, self._K(K), placed, depth_only=False, light=light,
            ambient=ambient, background=background, smooth=smooth,
        )
        return np.ascontiguousarray(color[..., :3], dtype=np.uint8)

    def render_gray(self, mesh: "trimesh.Trimesh", R: Any, t_mm: Any, K: Any = None, light: float = 3.0, ambient: float = 0.35) -> np.ndarray:
        """Shaded grayscale image of one mesh on black: ``(height, width)`` uint8."""
        rgb = self.render_color([(mesh, R, t_mm, (1.0, 1.0, 1.0, 1.0))], K, light=light, ambient=ambient, background=(0, 0, 0))
        # ITU-R 601 luma, as cv2.COLOR_RGB2GRAY (the paper's conversion).
        gray = rgb[..., 0] * 0.299 + rgb[..., 1] * 0.587 + rgb[..., 2] * 0.114
        return np.clip(np.rint(gray), 0, 255).astype(np.uint8)


def get_renderer(width: int = 128, height: int = 128) -> Renderer:
    """The renderer handle for ``width x height`` images (one shared pyrender renderer).

    The GL context starts on the first render call, not here, so calling this is cheap;
    :class:`RenderError` (what to install) is raised from the first render where EGL is
    missing.
    """
    key = (int(width), int(height))
    with _HANDLES_LOCK:
        handle = _HANDLES.get(key)
        if handle is None:
            handle = _HANDLES[key] = Renderer(*key)
        return handle
