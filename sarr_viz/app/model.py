"""What every explorer session shares: readable files, ``--mesh`` glyphs, cached results.

Grid layouts, the SARR and harmonic values of a symmetry on a set of poses (the drawn grid
poses, or a sphere view's directions at one in-plane angle), colours, ``check`` results and
glyph meshes are computed once and shared through :class:`~sarr_viz.app.state.SharedCache`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Hashable, Sequence

import numpy as np

from .. import harmonic
from ..analysis import CheckResult, check
from ..colors import component_values, values_to_rgb
from ..errors import InputError
from ..geometry import asset_for_group, asset_names, glyph_for_class, load_asset, load_mesh, mesh_for_group
from ..geometry.mesh import decimate
from ..sarr import euler_to_matrix, forward, forward_from_euler
from ..symmetry import SymmetryClass
from .choice import GROUP_OPTIONS, SymChoice, harmonic_index, symmetry_choice
from .files import FileAccess
from .layout import GridLayout, drawn_indices, layout_grid
from .sphere import DEFAULT_DIRECTIONS, SphereLayout, sphere_layout
from .state import Glyph, SharedCache, ViewSettings, glyph_from_mesh, readonly

__all__ = ["Model", "PoseSet", "DEFAULT_POINT_BUDGET"]

# Points one client is sent at most: software WebGL (SwiftShader) on two cores draws
# about 10^5 points per frame without freezing the page; the 5 deg SO(3) grid has 373,248.
DEFAULT_POINT_BUDGET = 100_000
# Glyph triangles one client is sent at most (all glyphs together): a 5,120-face sphere at
# 729 SO(3) glyphs would be 3.7 million; each glyph is decimated to its share instead.
DEFAULT_TRIANGLE_BUDGET = 60_000


@dataclass(frozen=True, eq=False)
class PoseSet:
    """Poses whose component values and colours are cached under ``key``.

    Attributes:
        key: hashable and unique per set (``("grid", space, step, budget)``, or a sphere
            view's ``("sphere", n, axis, psi)``).
        euler: ``(M, 3)`` radians where the angles themselves are given (grids: SARR is then
            computed from the grid's own angles), else None.
        matrices: ``(M, 3, 3)`` the rotations (computed from ``euler`` when not given).
    """

    key: Hashable
    euler: np.ndarray | None = None
    R: np.ndarray | None = None

    @property
    def matrices(self) -> np.ndarray:
        if self.R is not None:
            return self.R
        assert self.euler is not None
        return euler_to_matrix(self.euler)

    def __len__(self) -> int:
        return len(self.euler) if self.euler is not None else len(self.matrices)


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
        self.harmonic_cache = SharedCache(maxsize=6)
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
            self.glyph(key)

    def warm(self, settings: ViewSettings) -> None:
        """Compute what the first page needs (grid, colours, glyph), so the first client
        does not wait for it."""
        choice = symmetry_choice(settings.sym)
        self.colors(choice, settings.component, settings.cmap, self.grid_poses(settings.space, settings.step))
        # The harmonic embedding's set-up (imports and the first bands: about 0.6 s; then
        # 0.05-0.3 s per group, C18 and C23 0.7 s) is paid here for the first page's symmetry
        # and the named groups of the class list, not by the first page or a class change.
        for c in (choice, *(symmetry_choice(g) for g in GROUP_OPTIONS)):
            _ = c.harmonic
        if not settings.obj.startswith("upload:"):
            self.glyph(settings.obj, choice)

    # -- grids and colours ---------------------------------------------------------------
    def layout(self, space: str, step: float) -> GridLayout:
        return self.layouts.get((space, float(step)), lambda: layout_grid(space, step))

    def drawn(self, space: str, step: float) -> np.ndarray:
        """``(M,)`` grid indices of the poses a browser is sent (all, or the box's faces
        above the point budget; increasing)."""
        return self.layouts.get(("drawn", space, float(step), self.point_budget), lambda: readonly(drawn_indices(self.layout(space, step), self.point_budget)))

    def grid_poses(self, space: str, step: float) -> PoseSet:
        """The drawn poses of a grid (:meth:`drawn`) as a :class:`PoseSet`."""
        key = ("grid", space, float(step), self.point_budget)
        return self.layouts.get(("poses", *key), lambda: PoseSet(key, euler=readonly(self.layout(space, step).grid.euler[self.drawn(space, step)])))

    def sphere_layout(self) -> SphereLayout:
        """The sphere view's directions: :data:`~sarr_viz.app.sphere.DEFAULT_DIRECTIONS`, or
        the point budget where that is smaller (cached)."""
        n = min(DEFAULT_DIRECTIONS, self.point_budget)
        return self.layouts.get(("sphere", n), lambda: sphere_layout(n))

    def sphere_poses(self, view: Any) -> PoseSet:
        """A sphere view's poses now (its slice: shown axis and in-plane angle) as a :class:`PoseSet`."""
        key = ("sphere", len(view.layout), tuple(np.round(view.a, 12)), tuple(np.round(view.b, 12)), round(float(view.psi), 12))
        return PoseSet(key, R=readonly(np.ascontiguousarray(view.poses)))

    def sarr_values(self, kappa: tuple[float, float, float], poses: PoseSet) -> np.ndarray:
        """``(M, 2, 3)`` float32 SARR of a pose set (colours need 8 bits)."""

        def compute() -> np.ndarray:
            S = forward_from_euler(poses.euler, kappa) if poses.euler is not None else forward(poses.matrices, kappa)
            return readonly(np.ascontiguousarray(S, np.float32))

        return self.sarr_cache.get((kappa, poses.key), compute)

    def harmonic_values(self, choice: SymChoice, poses: PoseSet) -> np.ndarray:
        """``(M, d)`` float32 harmonic embedding (:func:`sarr_viz.harmonic.encode`) of a pose set."""
        return self.harmonic_cache.get(
            (choice.spec, poses.key), lambda: readonly(np.ascontiguousarray(harmonic.encode(poses.matrices, choice.group), np.float32))
        )

    def component_values(self, choice: SymChoice, component: str, poses: PoseSet) -> np.ndarray:
        """``(M,)`` float32: one SARR or harmonic component of a pose set (InputError if not offered)."""
        k = harmonic_index(choice, component)
        if k is not None:
            return self.harmonic_values(choice, poses)[:, k]
        assert choice.kappa is not None
        return component_values(self.sarr_values(choice.kappa, poses), component)

    def colors(self, choice: SymChoice, component: str, cmap: str, poses: PoseSet) -> np.ndarray:
        """``(M, 3)`` uint8 colours of a pose set: one component through ``cmap`` on [-1, 1]."""
        k = harmonic_index(choice, component)
        which = ("h", choice.spec) if k is not None else ("sarr", choice.kappa)
        return self.rgb_cache.get((which, poses.key, component, cmap), lambda: readonly(values_to_rgb(self.component_values(choice, component, poses), cmap)))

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

    def glyph(self, obj: str, sym: SymChoice | SymmetryClass | None = None) -> Glyph:
        """The glyph mesh for an object choice (``auto``: the symmetry's own glyph, see
        :meth:`auto_glyph`; a kappa class's is :func:`sarr_viz.geometry.glyph_for_class`)."""
        if obj == "auto":
            if isinstance(sym, SymChoice):
                return self.auto_glyph(sym)
            if sym is None:
                raise InputError("the auto glyph needs a symmetry")
            obj = glyph_for_class(sym)
        if obj.startswith("mesh:"):
            if obj not in self.mesh_paths:
                raise InputError(f"unknown mesh {obj[5:]!r}; loaded with --mesh: {', '.join(self.mesh_paths) or 'none'}")
            path = self.mesh_paths[obj]
            return self.glyphs.get(obj, lambda: glyph_from_mesh(obj, load_mesh(path, center=True, max_faces=20000), str(path)))
        return self.glyphs.get(obj, lambda: glyph_from_mesh(obj, load_asset(obj), f"asset {obj}"))

    def auto_glyph(self, choice: SymChoice) -> Glyph:
        """The glyph of a symmetry: the shipped asset whose group it is
        (:func:`sarr_viz.geometry.asset_for_group`); for a named group in another frame, that
        type's asset turned into the frame; else the class's glyph
        (:func:`sarr_viz.geometry.glyph_for_class`), or the asymmetric ``tless_I``."""
        group = choice.group
        if choice.cls is not None and not choice.name.startswith("group:"):
            return self.glyph(glyph_for_class(choice.cls), choice)
        name = asset_for_group(group)
        if name is not None:
            return self.glyph(name, choice)
        found = mesh_for_group(group)
        if found is not None:
            mesh, key = found
            return self.glyphs.get(key, lambda: glyph_from_mesh(key, mesh, f"{key.partition('@')[0]} turned into the frame of {group.spec()}"))
        return self.glyph(glyph_for_class(choice.cls) if choice.cls is not None else "tless_I", choice)

    def display_glyph(self, glyph: Glyph, n_glyphs: int) -> Glyph:
        """The glyph as drawn ``n_glyphs`` times: decimated to its share of the triangle
        budget (at least 12 faces) where it has more (cached; the full mesh stays for
        rendering the inset)."""
        max_faces = max(12, self.triangle_budget // max(int(n_glyphs), 1))
        if len(glyph.faces) <= max_faces:
            return glyph
        key = ("display", glyph.name, hash(glyph.vertices.tobytes()), max_faces)
        return self.glyphs.get(key, lambda: glyph_from_mesh(glyph.name, decimate(glyph.mesh, max_faces), glyph.source))


