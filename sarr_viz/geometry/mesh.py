"""Loading CAD meshes (PLY/OBJ/STL/GLB/OFF) through trimesh, with clear errors.

BOP models are in millimetres; every mesh in sarr-viz is too.  ``load_mesh`` returns one
``trimesh.Trimesh`` (a multi-part scene is concatenated), optionally centred, scaled and
decimated for display.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Sequence

import numpy as np

from ..errors import InputError
from ..groups import RotationGroup
from ..io.models_info import models_info_entry

_MAX_COORD_MM = 1e9  # 1000 km: squared distances stay far inside float64
__all__ = ["load_mesh", "check_mesh_path", "surface_centroid", "mesh_diameter", "entry_for_mesh", "MESH_FORMATS", "Unit", "UNITS_MM",
           "UnitChoice", "mesh_units", "to_mm"]

MESH_FORMATS = ("ply", "obj", "stl", "glb", "gltf", "off")
Unit = Literal["mm", "cm", "m"]
UNITS_MM: dict[str, float] = {"mm": 1.0, "cm": 10.0, "m": 1000.0}  # millimetres per unit
UNIT_NAMES = {"mm": "millimetres", "cm": "centimetres", "m": "metres"}
PLAUSIBLE_MM = (5.0, 10000.0)  # an object diameter outside this (mm) is implausible for a pose dataset


def check_mesh_path(path: str | os.PathLike) -> Path:
    """``path`` as a Path when it names an existing file; else one line saying what it is.

    Raises:
        InputError: ``FILE: mesh file not found`` or ``FILE: is a folder, not a mesh file``.
    """
    p = Path(path)
    if not p.exists():
        raise InputError(f"{p}: mesh file not found")
    if p.is_dir():
        raise InputError(f"{p}: is a folder, not a mesh file")
    return p


def load_mesh(
    path: str | os.PathLike,
    center: bool = False,
    scale: float | None = None,
    max_faces: int | None = None,
):
    """Read a triangle mesh.

    Args:
        path: a PLY, OBJ, STL, GLB/glTF or OFF file (units as stored: BOP models are mm).
        center: move the area-weighted surface centroid to the origin (for a symmetric
            object that is its symmetry centre).
        scale: multiply coordinates by this (e.g. 1000 for a model stored in metres).
        max_faces: decimate to about this many faces (for display; needs a quadric
            decimation backend, else the mesh is returned as is).

    Returns:
        ``trimesh.Trimesh`` with float64 vertices ``(V, 3)`` and faces ``(F, 3)``.

    Raises:
        InputError: one line naming the file: missing, empty, unreadable/corrupt, or
            containing no triangles (a point cloud or lines only).
    """
    import trimesh

    p = check_mesh_path(path)
    if p.stat().st_size == 0:
        raise InputError(f"{p}: mesh file is empty")
    ext = p.suffix.lower().lstrip(".")
    if ext not in MESH_FORMATS:
        raise InputError(f"{p}: unsupported mesh format {p.suffix!r}; use one of {', '.join(MESH_FORMATS)}")
    try:
        loaded = trimesh.load(str(p), force=None, process=False)
    except Exception as exc:  # trimesh raises many types for corrupt files
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError(f"{p}: cannot read mesh ({reason[:160]})") from None
    mesh = _as_trimesh(loaded, p)
    if scale is not None:
        if not np.isfinite(scale) or scale <= 0:
            raise InputError(f"mesh scale must be a positive number, got {scale}")
        reach = float(np.abs(np.asarray(mesh.vertices)).max(initial=0.0)) * float(scale)
        if not reach <= _MAX_COORD_MM:
            raise InputError(
                f"{p}: scale {scale:g} puts vertices {reach:.3g} mm from the origin, over the {_MAX_COORD_MM:g} mm "
                "a mesh may reach (give the scale from the file's unit to mm, e.g. 1000 for metres)"
            )
        mesh.apply_scale(float(scale))
    if center:
        mesh.apply_translation(-surface_centroid(mesh))
    if max_faces is not None and len(mesh.faces) > max_faces:
        mesh = decimate(mesh, max_faces)
    return mesh


def _as_trimesh(loaded, p: Path):
    import trimesh

    if isinstance(loaded, trimesh.Scene):
        geoms = [g for g in loaded.dump() if isinstance(g, trimesh.Trimesh) and len(g.faces)]
        others = [g for g in loaded.geometry.values() if not isinstance(g, trimesh.Trimesh)]
        if not geoms:
            if others and all(isinstance(g, trimesh.PointCloud) for g in others):
                raise InputError(f"{p}: holds a point cloud only, no triangles")
            if others:
                raise InputError(f"{p}: holds no triangles (only {type(others[0]).__name__} geometry, e.g. lines)")
            raise InputError(f"{p}: holds no triangles (empty scene)")
        mesh: Any = trimesh.util.concatenate(geoms) if len(geoms) > 1 else geoms[0]
    elif isinstance(loaded, trimesh.PointCloud):
        raise InputError(f"{p}: holds a point cloud only, no triangles")
    elif isinstance(loaded, trimesh.Trimesh):
        mesh = loaded
    else:
        raise InputError(f"{p}: holds no triangles (only {type(loaded).__name__} geometry, e.g. lines)")
    if len(mesh.faces) == 0:
        if len(mesh.vertices):
            raise InputError(f"{p}: holds a point cloud only ({len(mesh.vertices)} vertices, no faces)")
        raise InputError(f"{p}: mesh has no vertices and no faces")
    faces = np.asarray(mesh.faces)
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise InputError(f"{p}: faces are not triangles (shape {faces.shape})")
    verts = np.asarray(mesh.vertices, dtype=np.float64)
    if not np.isfinite(verts).all():
        raise InputError(f"{p}: vertex coordinates contain NaN or infinity")
    if faces.min() < 0 or faces.max() >= len(verts):
        raise InputError(f"{p}: face indices out of range (0..{len(verts) - 1})")
    # Drop degenerate faces so areas (centroid, sampling) are meaningful; keep vertex order.
    out = trimesh.Trimesh(vertices=verts, faces=faces, process=False)
    area = out.area_faces
    if not np.any(area > 0):
        raise InputError(f"{p}: all {len(faces)} triangles are degenerate (zero area)")
    return out


def decimate(mesh, max_faces: int):
    """Quadric decimation to about ``max_faces`` faces (display only); unchanged if no backend."""
    try:
        return mesh.simplify_quadric_decimation(face_count=int(max_faces))
    except Exception:  # backend (fast_simplification) missing: fall back to the full mesh
        return mesh


def surface_centroid(mesh) -> np.ndarray:
    """Area-weighted centroid of the surface, ``(3,)`` mm.

    Every rotation symmetry of the surface fixes it, whatever the triangulation, so it is
    the natural symmetry centre (also for non-watertight or self-overlapping meshes).
    """
    area = np.asarray(mesh.area_faces, dtype=np.float64)
    centres = np.asarray(mesh.triangles_center, dtype=np.float64)
    total = area.sum()
    if total <= 0:
        return np.asarray(mesh.vertices, dtype=np.float64).mean(axis=0)
    return (centres * area[:, None]).sum(axis=0) / total


def mesh_diameter(vertices: np.ndarray) -> float:
    """Largest distance between two vertices (BOP's ``diameter``), in the mesh's units.

    The farthest pair lies on the convex hull.  Up to 3000 hull vertices all pairs are
    compared (exact); above, the extreme vertices along the 64 widest of 2000 directions
    are compared with every hull vertex, which finds the diametral pair in practice (never more than 0.1 %
    short: the directions are 4.5 degrees apart).
    """
    from scipy.spatial import ConvexHull, QhullError
    from scipy.spatial.distance import cdist, pdist

    v = np.asarray(vertices, dtype=np.float64)
    if len(v) < 2:
        return 0.0
    try:
        hv = v[ConvexHull(v).vertices]
    except (QhullError, ValueError):  # flat or degenerate: fall back to all points
        hv = v
    if len(hv) <= 3000:
        return float(pdist(hv).max())
    k = np.arange(2000) + 0.5
    z = 1 - 2 * k / 2000
    phi = np.pi * (1 + 5**0.5) * k
    dirs = np.stack([np.sqrt(1 - z * z) * np.cos(phi), np.sqrt(1 - z * z) * np.sin(phi), z], axis=1)
    spread, lo, hi = [], [], []
    for s in range(0, len(dirs), 100):  # chunks keep the projection matrix small
        proj = dirs[s : s + 100] @ hv.T  # (100, H): reductions along contiguous rows
        lo.append(proj.argmin(axis=1))
        hi.append(proj.argmax(axis=1))
        spread.append(proj.max(axis=1) - proj.min(axis=1))
    # Endpoints of the 64 widest directions, compared with every hull vertex.
    top = np.argsort(-np.concatenate(spread))[:64]
    ends = np.unique(np.concatenate([np.concatenate(lo)[top], np.concatenate(hi)[top]]))
    return float(cdist(hv[ends], hv).max())


def entry_for_mesh(mesh: Any, symmetry: RotationGroup | Sequence[float] | None = None, centre: Any = None) -> dict:
    """The BOP ``models_info.json`` entry of a mesh in mm (:func:`sarr_viz.io.models_info.models_info_entry`
    with the mesh's bounds and :func:`mesh_diameter`).

    Args:
        mesh: ``trimesh.Trimesh`` (model frame, mm).
        symmetry: its rotation group (e.g. ``detect_symmetry(mesh).group``) or a kappa; None
            for no symmetry keys.
        centre: ``(3,)`` symmetry centre in the model frame, mm (default: the origin).
    """
    v = np.asarray(mesh.vertices, dtype=np.float64)
    return models_info_entry(v, mesh_diameter(v), symmetry, centre)


@dataclass(frozen=True)
class UnitChoice:
    """The unit a mesh's coordinates were read in.

    Attributes:
        unit: ``"mm"``, ``"cm"`` or ``"m"``.
        to_mm: millimetres per coordinate unit (1, 10, 1000).
        guessed: the unit was guessed (none given and the diameter implausible in mm).
        warning: one line when the diameter is implausible for the unit given, or the unit was guessed; else None.
    """

    unit: str
    to_mm: float
    guessed: bool
    warning: str | None

    def to_json(self) -> dict:
        return {"input": self.unit, "to_mm": self.to_mm, "guessed": self.guessed, "warning": self.warning}


def mesh_units(vertices: Any, unit: str | None = None, name: str = "mesh") -> UnitChoice:
    """The unit of a mesh's coordinates: the one given, or millimetres unless implausible.

    BOP models are in millimetres, robotics (URDF) meshes usually in metres.  With no unit
    given, a diameter outside 5 mm .. 10 m read as mm is read in the unit that makes it
    plausible (metres first, then centimetres), with a one-line warning; a unit given is
    kept, with a warning when the diameter is implausible for it.

    Args:
        vertices: ``(V, 3)`` coordinates as stored.
        unit: ``"mm"``, ``"cm"``, ``"m"`` or None (guess).
        name: the mesh, for the warning.

    Raises:
        InputError: an unknown unit.
    """
    if unit is not None and unit not in UNITS_MM:
        raise InputError(f"unknown unit {unit!r}; choose mm, cm or m")
    d = mesh_diameter(np.asarray(vertices, dtype=np.float64))
    lo, hi = PLAUSIBLE_MM
    if unit is not None:
        dm = d * UNITS_MM[unit]
        warn = None if lo <= dm <= hi else (f"{name}: diameter {dm:.4g} mm is implausible for an object in {UNIT_NAMES[unit]} "
                                           f"(expected {lo:g} mm .. {hi / 1000:g} m); check --units")
        return UnitChoice(unit, UNITS_MM[unit], False, warn)
    if lo <= d <= hi or d <= 0:
        return UnitChoice("mm", 1.0, False, None)
    if d > hi:
        return UnitChoice("mm", 1.0, True, f"{name}: diameter {d:.4g} mm is implausibly large for millimetres; kept mm (pass --units to choose)")
    guess = next((u for u in ("m", "cm") if lo <= d * UNITS_MM[u] <= hi), "m")
    f = UNITS_MM[guess]
    return UnitChoice(guess, f, True, f"{name}: diameter {d:.4g} is implausible in mm (< {lo:g} mm); read as {UNIT_NAMES[guess]} "
                                      f"(diameter {d * f:.4g} mm); pass --units mm to keep millimetres")


def to_mm(mesh: Any, unit: str | None = None, name: str = "mesh") -> tuple[Any, UnitChoice]:
    """The mesh in millimetres (a scaled copy where the unit is not mm) and the unit it was read in (:func:`mesh_units`)."""
    choice = mesh_units(mesh.vertices, unit, name)
    if choice.to_mm != 1.0:
        mesh = mesh.copy()
        mesh.apply_scale(choice.to_mm)
    return mesh, choice
