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
from ..sarr import component_index, forward_from_euler
from ..symmetry import SymmetryClass, resolve
from .files import FileAccess
from .layout import GridLayout, layout_grid
from .state import Glyph, SharedCache, ViewSettings, glyph_from_mesh, readonly

__all__ = ["Model", "DEFAULT_POINT_BUDGET"]

# Points one client is sent at most: software WebGL (SwiftShader) on two cores draws
# about 10^5 points per frame without freezing the page; the 5 deg SO(3) grid has 373,248.
DEFAULT_POINT_BUDGET = 100_000


class Model:
    """What all sessions of one server share (thread-safe).

    Args:
        files: the allow-list of readable paths.
        meshes: ``--mesh`` files offered as glyphs (they must be in ``files``).
        environment_map: use viser's image-based lighting on clients whose WebGL runs
            on a GPU (it is never used under software WebGL, where it stalls the page).
        point_budget: most points sent to one browser; larger grids send the faces of
            the Euler box.
    """

    def __init__(
        self,
        files: FileAccess | None = None,
        meshes: Sequence[str | os.PathLike] = (),
        environment_map: bool = True,
        point_budget: int = DEFAULT_POINT_BUDGET,
    ) -> None:
        if int(point_budget) < 1:
            raise InputError(f"point budget must be at least 1, got {point_budget}")
        self.files = files or FileAccess()
        self.environment_map = environment_map
        self.point_budget = int(point_budget)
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
        """Compute what the first page needs (grid, colours, glyph), so the first client
        does not wait for it."""
        sym = resolve(settings.sym)
        self.colors(sym.kappa, settings.space, settings.step, settings.component, settings.cmap)
        if not settings.obj.startswith("upload:"):
            self.glyph(settings.obj, sym)

    # -- grids and colours ---------------------------------------------------------------
    def layout(self, space: str, step: float) -> GridLayout:
        return self.layouts.get((space, float(step)), lambda: layout_grid(space, step))

    def sarr_values(self, kappa: tuple[float, float, float], space: str, step: float) -> np.ndarray:
        """``(N, 2, 3)`` float32 SARR of every grid pose (numpy; colours need 8 bits)."""

        def compute() -> np.ndarray:
            S = forward_from_euler(self.layout(space, step).grid.euler, kappa)
            return readonly(np.ascontiguousarray(S, np.float32))

        return self.sarr_cache.get((kappa, space, float(step)), compute)

    def colors(self, kappa: tuple[float, float, float], space: str, step: float, component: str, cmap: str) -> np.ndarray:
        """``(N, 3)`` uint8 point colours of one component through ``cmap`` (range [-1, 1])."""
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
