"""What every explorer session shares: readable files, ``--mesh`` glyphs, cached results.

Grid layouts, SARR values of a class on a grid, colours, ``check`` results and glyph
meshes are computed once and shared through :class:`~sarr_viz.app.state.SharedCache`.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

import numpy as np

from ..analysis import CheckResult, check
from ..colors import values_to_rgb
from ..errors import InputError
from ..geometry import asset_names, glyph_for_class, load_asset, load_mesh
from ..geometry.mesh import decimate
from ..sarr import component_index, forward_from_euler
from ..symmetry import SymmetryClass, resolve
from .files import FileAccess
from .layout import GridLayout, drawn_indices, layout_grid
from .state import Glyph, SharedCache, ViewSettings, glyph_from_mesh, readonly

__all__ = ["Model", "DEFAULT_POINT_BUDGET"]

# Points one client is sent at most: software WebGL (SwiftShader) on two cores draws
# about 10^5 points per frame without freezing the page; the 5 deg SO(3) grid has 373,248.
DEFAULT_POINT_BUDGET = 100_000
# Glyph triangles one client is sent at most (all glyphs together): a 5,120-face sphere at
# 729 SO(3) glyphs would be 3.7 million; each glyph is decimated to its share instead.
DEFAULT_TRIANGLE_BUDGET = 60_000


class Model:
    """What all sessions of one server share (thread-safe).

    Args:
        files: the allow-list of readable paths.
        meshes: ``--mesh`` files offered as glyphs (they must be in ``files``).
        environment_map: use viser's image-based lighting on clients whose WebGL runs
            on a GPU (it is never used under software WebGL, where it stalls the page).
        point_budget: most points sent to one browser; larger grids send the faces of
            the Euler box.
        triangle_budget: most glyph triangles sent to one browser (each glyph mesh is
            decimated to ``triangle_budget / glyphs`` faces where it has more).
    """

    def __init__(
        self,
        files: FileAccess | None = None,
        meshes: Sequence[str | os.PathLike] = (),
        environment_map: bool = True,
        point_budget: int = DEFAULT_POINT_BUDGET,
        triangle_budget: int = DEFAULT_TRIANGLE_BUDGET,
    ) -> None:
        if int(point_budget) < 1:
            raise InputError(f"point budget must be at least 1, got {point_budget}")
        self.triangle_budget = int(triangle_budget)
        self.files = files or FileAccess()
        self.environment_map = environment_map
        self.point_budget = int(point_budget)
        # One cache per kind; the colours and SARR values are those of the drawn poses
        # (on the 5 deg SO(3) grid the 30,248 on the box's faces: 0.7 MB and 0.1 MB).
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
        """Compute what the first page needs (grid, colours, glyph), so the first client
        does not wait for it."""
        sym = resolve(settings.sym)
        self.colors(sym.kappa, settings.space, settings.step, settings.component, settings.cmap)
        if not settings.obj.startswith("upload:"):
            self.glyph(settings.obj, sym)

    # -- grids and colours ---------------------------------------------------------------
    def layout(self, space: str, step: float) -> GridLayout:
        return self.layouts.get((space, float(step)), lambda: layout_grid(space, step))

    def drawn(self, space: str, step: float) -> np.ndarray:
        """``(M,)`` grid indices of the poses a browser is sent (all, or the box's faces
        above the point budget; increasing)."""
        return self.layouts.get(("drawn", space, float(step), self.point_budget), lambda: readonly(drawn_indices(self.layout(space, step), self.point_budget)))

    def sarr_values(self, kappa: tuple[float, float, float], space: str, step: float) -> np.ndarray:
        """``(M, 2, 3)`` float32 SARR of the drawn poses (:meth:`drawn`; colours need 8 bits)."""

        def compute() -> np.ndarray:
            euler = self.layout(space, step).grid.euler[self.drawn(space, step)]
            return readonly(np.ascontiguousarray(forward_from_euler(euler, kappa), np.float32))

        return self.sarr_cache.get((kappa, space, float(step)), compute)

    def colors(self, kappa: tuple[float, float, float], space: str, step: float, component: str, cmap: str) -> np.ndarray:
        """``(M, 3)`` uint8 colours of the drawn poses: one component through ``cmap`` on [-1, 1]."""
        row, col = component_index(component)

        def compute() -> np.ndarray:
            S = self.sarr_values(kappa, space, step)
            return readonly(values_to_rgb(S[:, row, col], cmap))

        return self.rgb_cache.get((kappa, space, float(step), component, cmap), compute)

    def check_key(self, sym: SymmetryClass, space: str, step: float) -> tuple:
        return (sym.kappa, space, float(step))

    def has_check(self, sym: SymmetryClass, space: str, step: float) -> bool:
        return self.check_key(sym, space, step) in self.checks

    def check(self, sym: SymmetryClass, space: str, step: float) -> CheckResult:
        """``sarr_viz.analysis.check`` on a session's grid (cached)."""
        return self.checks.get(self.check_key(sym, space, step), lambda: check(sym, space, step))

    # -- glyphs --------------------------------------------------------------------------
    def object_names(self) -> list[str]:
        return ["auto", *asset_names(), *self.mesh_paths]

    def glyph(self, obj: str, sym: str | SymmetryClass) -> Glyph:
        """The glyph mesh for an object choice (``auto`` = the class's own glyph)."""
        if obj == "auto":
            obj = glyph_for_class(resolve(sym))
        if obj.startswith("mesh:"):
            if obj not in self.mesh_paths:
                raise InputError(f"unknown mesh {obj[5:]!r}; loaded with --mesh: {', '.join(self.mesh_paths) or 'none'}")
            path = self.mesh_paths[obj]
            return self.glyphs.get(obj, lambda: glyph_from_mesh(obj, load_mesh(path, center=True, max_faces=20000), str(path)))
        return self.glyphs.get(obj, lambda: glyph_from_mesh(obj, load_asset(obj), f"asset {obj}"))

    def display_glyph(self, glyph: Glyph, n_glyphs: int) -> Glyph:
        """The glyph as drawn ``n_glyphs`` times: decimated to its share of the triangle
        budget (at least 12 faces) where it has more (cached; the full mesh stays for
        rendering the inset)."""
        max_faces = max(12, self.triangle_budget // max(int(n_glyphs), 1))
        if len(glyph.faces) <= max_faces:
            return glyph
        key = ("display", glyph.name, hash(glyph.vertices.tobytes()), max_faces)
        return self.glyphs.get(key, lambda: glyph_from_mesh(glyph.name, decimate(glyph.mesh, max_faces), glyph.source))
