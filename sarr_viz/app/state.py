"""Per-client settings and the caches shared by all clients.

Each browser tab gets its own :class:`ViewSettings` (what it looks at) and lock; the
expensive, setting-independent results (grid layouts, SARR values of a class on a grid,
``check`` results) are computed once and shared through :class:`SharedCache`, whose lock
only guards the dictionary, never the computation of another key.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Hashable, Literal

import numpy as np

from ..colors import DEFAULT_CMAP
from ..errors import InputError
from ..orbits import AXIS_CHOICES

__all__ = ["ViewSettings", "SharedCache", "SPACE_STEPS", "VIEWS", "SHOWN_AXES", "default_step", "default_sparsity", "Glyph", "glyph_from_mesh"]

GlyphPose = Literal["raw", "canonic"]
VIEWS = ("euler", "sphere")
# The shown-axis choices of the sphere view: orbits.AXIS_CHOICES, "main" (the group's) first.
SHOWN_AXES = ("main", *(a for a in AXIS_CHOICES if a != "main"))

# Grid steps offered per space (degrees; the gamma step on the T-LESS spaces).
SPACE_STEPS: dict[str, tuple[float, ...]] = {
    "T": (5.0, 10.0),
    "T1": (5.0, 10.0),
    "T2": (5.0, 10.0),
    "so3": (5.0, 10.0, 15.0, 20.0, 30.0),
}


def default_step(space: str) -> float:
    """The grid step a space starts at (degrees): 5 on the T-LESS spaces, 10 on SO(3)."""
    return 5.0 if space in ("T", "T1", "T2") else 10.0


def default_sparsity(space: str, step: float) -> tuple[int, int, int]:
    """Glyph at every n-th grid value per axis (alpha, beta, gamma): about every 20 degrees
    of gamma on the T-LESS spaces, every 40 degrees on SO(3)."""
    if space in ("T", "T1", "T2"):
        return (2, 1, max(1, int(round(20.0 / step))))
    n = max(1, int(round(40.0 / step)))
    return (n, n, n)


@dataclass(frozen=True)
class ViewSettings:
    """What one client looks at (immutable: a change makes a new value).

    Attributes:
        sym: class name (``"tless:II"``), ``"custom:1,1,6"`` or a group ``"group:T@0.1,0.2,0.3"``
            (:mod:`sarr_viz.app.choice`).
        obj: glyph choice: ``"auto"`` (the class's glyph), an asset name, ``"mesh:NAME"``
            (a ``--mesh`` file) or ``"upload:NAME"``.
        space, step: rotation grid.
        component: SARR (``"s_gamma"``) or harmonic (``"h:l4 m-2"``) component that colours the points.
        cmap: colormap name.
        sparsity: glyph every n-th grid value along alpha, beta, gamma.
        glyph_pose: glyphs at the raw grid pose or at its canonic pose.
        check: highlight the P2/P4 violations found by ``sarr-viz check``.
        view: ``"euler"`` (the Euler box) or ``"sphere"`` (viewing directions).
        psi: the sphere view's in-plane angle (degrees).
        shown_axis: the sphere view's shown model axis: ``"main"`` (the group's), ``"x"``, ``"y"``, ``"z"``.
        show_*: what is drawn (``show_orbit``: the selected pose's orbit as ghost glyphs).
    """

    sym: str = "tless:II"
    obj: str = "auto"
    space: str = "T"
    step: float = 5.0
    component: str = "s_gamma"
    cmap: str = DEFAULT_CMAP
    sparsity: tuple[int, int, int] = (2, 1, 4)
    glyph_pose: GlyphPose = "raw"
    check: bool = False
    show_points: bool = True
    show_glyphs: bool = True
    show_axes: bool = True
    show_boundaries: bool = True
    show_glyph_axes: bool = False
    show_orbit: bool = True
    view: str = "euler"
    psi: float = 0.0
    shown_axis: str = "main"

    def with_(self, **kw: Any) -> "ViewSettings":
        return replace(self, **kw)


class SharedCache:
    """A small thread-safe LRU cache: ``get(key, compute)``.

    Concurrent requests for the same key compute it once (a per-key lock); different keys
    compute in parallel.
    """

    def __init__(self, maxsize: int = 32) -> None:
        self.maxsize = maxsize
        self._data: OrderedDict[Hashable, Any] = OrderedDict()
        self._lock = threading.Lock()
        self._key_locks: dict[Hashable, threading.Lock] = {}
        self.hits = 0
        self.misses = 0

    def get(self, key: Hashable, compute: Callable[[], Any]) -> Any:
        with self._lock:
            if key in self._data:
                self._data.move_to_end(key)
                self.hits += 1
                return self._data[key]
            klock = self._key_locks.setdefault(key, threading.Lock())
        with klock:
            with self._lock:
                if key in self._data:
                    self.hits += 1
                    return self._data[key]
            value = compute()
            with self._lock:
                self.misses += 1
                self._data[key] = value
                self._data.move_to_end(key)
                while len(self._data) > self.maxsize:
                    self._data.popitem(last=False)
                self._key_locks.pop(key, None)
            return value

    def __contains__(self, key: Hashable) -> bool:
        with self._lock:
            return key in self._data

    def clear(self) -> None:
        with self._lock:
            self._data.clear()


@dataclass
class Timings:
    """Server-side durations of the last updates (seconds), for the GUI and benchmarks."""

    last: dict[str, float] = field(default_factory=dict)

    def record(self, what: str, seconds: float) -> None:
        self.last[what] = float(seconds)


def readonly(a: np.ndarray) -> np.ndarray:
    """Mark a cached array read-only so no client can change what others share."""
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class Glyph:
    """A mesh ready to draw as a glyph.

    Attributes:
        name: what the GUI lists (``"tless_obj_05"``, ``"mesh:part.ply"``...).
        mesh: the ``trimesh.Trimesh`` in millimetres (for rendering).
        vertices, faces: float32 ``(V, 3)`` / uint32 ``(F, 3)``, in mm about the model origin.
        radius: largest vertex distance from the origin (mm).
        source: where it came from (asset name, file path, upload), for the GUI.
    """

    name: str
    mesh: Any
    vertices: np.ndarray
    faces: np.ndarray
    radius: float
    source: str


def glyph_from_mesh(name: str, mesh: Any, source: str) -> Glyph:
    """A :class:`Glyph` of a ``trimesh.Trimesh`` (mm); InputError naming ``source`` if it is empty."""
    v = np.asarray(mesh.vertices, np.float32)
    f = np.asarray(mesh.faces, np.uint32)
    if v.size == 0 or f.size == 0:
        raise InputError(f"{source}: the mesh has no triangles")
    r = float(np.sqrt((v.astype(np.float64) ** 2).sum(axis=1).max()))
    return Glyph(name, mesh, readonly(v), readonly(f), r, source)
