"""Small shaded drawings of a mesh at many poses, as matplotlib polygons (no OpenGL).

A glyph is the class's mesh (``sarr_viz.geometry``) seen by the BOP camera at pose ``R``:
``x_cam = R @ x_model``, the camera looks down ``+z`` with ``x`` right and ``y`` down.  Each
glyph is drawn orthographically as its camera-facing triangles, far to near (painter's
algorithm), with a Lambert shade; all glyphs of a panel go into one ``PolyCollection`` whose
vertices are in points and whose offsets are data coordinates, so a glyph keeps its size
and shape whatever the axes' aspect ratio and layout.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import InputError
from ..geometry import glyph_mesh, load_mesh, mesh_for_group
from ..groups import RotationGroup
from ..symmetry import SymLike

__all__ = ["Glyph", "load_glyph", "group_glyph", "glyph_polygons", "draw_glyphs", "MAX_GLYPH_FACES"]

# Faces kept for drawing: enough for the shipped glyphs (<= ~1000), few enough that a
# hundred glyphs draw in well under a second.
MAX_GLYPH_FACES = 1500
# Light direction in camera coordinates (from upper left, towards the scene) and levels.
_LIGHT = np.array([0.45, 0.55, 1.0]) / np.linalg.norm([0.45, 0.55, 1.0])
_AMBIENT = 0.35
_BASE_RGB = np.array([0.80, 0.80, 0.82])


@dataclass(frozen=True)
class Glyph:
    """A mesh normalised for drawing.

    Attributes:
        name: where it came from (asset name or file).
        vertices: ``(V, 3)`` float64, centred, scaled to a bounding radius of 1.
        faces: ``(F, 3)`` int64.
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray


def _cluster_vertices(v: np.ndarray, f: np.ndarray, max_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """Vertex-clustering simplification for display (no decimation backend is installed).

    Snaps vertices to a grid, merges each cell into its mean and drops collapsed faces;
    the grid is refined until the face count fits.  Silhouettes survive; fine detail does not.
    """
    best = (v, f)
    lo = v.min(axis=0)
    span = float(np.ptp(v, axis=0).max()) or 1.0
    for cells in (96, 64, 48, 32, 24, 16, 12):
        key = np.floor((v - lo) / span * cells).astype(np.int64)
        _, cluster, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
        cluster = cluster.reshape(-1)
        centres = np.zeros((len(counts), 3))
        np.add.at(centres, cluster, v)
        centres /= counts[:, None]
        ff = cluster[f]
        ff = ff[(ff[:, 0] != ff[:, 1]) & (ff[:, 1] != ff[:, 2]) & (ff[:, 0] != ff[:, 2])]
        # Drop duplicate faces (same corners), keeping the first in file order.
        _, first = np.unique(np.sort(ff, axis=1), axis=0, return_index=True)
        ff = ff[np.sort(first)]
        best = (centres, ff)
        if len(ff) <= max_faces:
            break
    return best


def load_glyph(sym: SymLike | None = None, mesh: str | os.PathLike | None = None, max_faces: int = MAX_GLYPH_FACES) -> Glyph:
    """The glyph of a symmetry class (its shipped asset) or of a mesh file.

    Args:
        sym: class or kappa; its glyph is ``sarr_viz.geometry.glyph_mesh(sym)``.
        mesh: a mesh file (PLY/OBJ/STL/GLB/OFF) to draw instead; centred at its surface
            centroid, simplified for display if it has more than ``max_faces`` faces.
        max_faces: face budget per glyph.

    Returns:
        :class:`Glyph` (radius-1 vertices).

    Raises:
        InputError: a bad mesh file (from ``sarr_viz.geometry.load_mesh``).
    """
    if mesh is not None:
        m = load_mesh(mesh, center=True, max_faces=max_faces)
        name = os.fspath(mesh)
    elif sym is not None:
        m = glyph_mesh(sym)
        name = f"glyph of {sym}"
    else:
        raise InputError("a glyph needs a symmetry class or a mesh file")
    return _to_glyph(name, np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64), max_faces)


def _to_glyph(name: str, v: np.ndarray, f: np.ndarray, max_faces: int) -> Glyph:
    """Simplify ``(V, 3)`` vertices and ``(F, 3)`` faces to the face budget and scale to radius 1."""
    if len(f) > max_faces:
        v, f = _cluster_vertices(v, f, max_faces)
    r = float(np.sqrt((v * v).sum(axis=1)).max())
    if not r > 0:
        raise InputError(f"{name}: mesh has no extent (all vertices at one point)")
    return Glyph(name, v / r, f)


def group_glyph(group: RotationGroup, max_faces: int = MAX_GLYPH_FACES) -> Glyph | None:
    """A shipped mesh whose rotation symmetry group is exactly ``group``, as a glyph; None where none ships
    (:func:`sarr_viz.geometry.mesh_for_group`: the group type's mesh turned by the group's frame).
    For groups that no kappa expresses (``T``, ``I``, ``D6@0.1,0.2,0.3``)."""
    found = mesh_for_group(group)
    if found is None:
        return None
    m = found[0]
    v = np.asarray(m.vertices, dtype=np.float64)
    return _to_glyph(f"glyph of group {group.spec()}", v, np.asarray(m.faces, dtype=np.int64), max_faces)


def glyph_polygons(glyph: Glyph, R: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Camera-facing triangles of the glyph at each pose, far to near, with shades.

    Args:
        glyph: the glyph (radius 1).
        R: ``(M, 3, 3)`` model-to-camera rotations.

    Returns:
        ``(tri, shade, owner)``: ``(P, 3, 2)`` triangle corners in units of the glyph radius
        (x right, y **up**, i.e. the camera's ``(x, -y)``); ``(P,)`` shades in [0, 1];
        ``(P,)`` index of the pose each triangle belongs to, grouped by pose.
    """
    R = np.asarray(R, dtype=np.float64)
    if R.ndim != 3 or R.shape[1:] != (3, 3):
        raise ValueError(f"expected (M, 3, 3) rotations, got shape {R.shape}")
    cam = np.einsum("mij,vj->mvi", R, glyph.vertices)  # (M, V, 3)
    tri3 = cam[:, glyph.faces]  # (M, F, 3, 3)
    normal = np.cross(tri3[:, :, 1] - tri3[:, :, 0], tri3[:, :, 2] - tri3[:, :, 0])
    norm = np.linalg.norm(normal, axis=-1)
    ok = norm > 1e-12
    normal = normal / np.where(ok, norm, 1.0)[..., None]
    # The camera sits at -z looking along +z: a face is seen when its normal points to -z.
    facing = ok & (normal[..., 2] < 0)
    depth = tri3[..., 2].mean(axis=-1)
    m_idx, f_idx = np.nonzero(facing)
    # Far (large z) first within each pose; poses in input order.
    order = np.lexsort((-depth[m_idx, f_idx], m_idx))
    m_idx, f_idx = m_idx[order], f_idx[order]
    t = tri3[m_idx, f_idx][..., :2] * np.array([1.0, -1.0])
    lambert = np.clip(-(normal[m_idx, f_idx] @ _LIGHT), 0.0, 1.0)
    shade = _AMBIENT + (1.0 - _AMBIENT) * lambert
    return t, shade, m_idx


def draw_glyphs(
    ax: Any,
    glyph: Glyph,
    R: np.ndarray,
    centres: np.ndarray,
    radius_pt: float,
    zorder: float = 3.0,
    base_rgb: Any = None,
) -> Any:
    """Draw the glyph at each pose, centred at data points, ``radius_pt`` points in radius.

    Args:
        ax: a 2D matplotlib axes.
        glyph: from :func:`load_glyph`.
        R: ``(M, 3, 3)`` poses.
        centres: ``(M, 2)`` data coordinates of the glyph centres.
        radius_pt: glyph bounding radius in typographic points (1/72 inch).
        zorder: drawing order.
        base_rgb: surface colour (RGB in [0, 1]); light grey by default.

    Returns:
        The ``PolyCollection`` added (None when no face is visible).
    """
    from matplotlib.collections import PolyCollection
    from matplotlib.transforms import Affine2D

    centres = np.asarray(centres, dtype=np.float64)
    if centres.shape != (len(R), 2):
        raise ValueError(f"expected ({len(R)}, 2) glyph centres, got shape {centres.shape}")
    tri, shade, owner = glyph_polygons(glyph, R)
    if len(tri) == 0:
        return None
    rgb = _BASE_RGB if base_rgb is None else np.asarray(base_rgb, dtype=np.float64)[:3]
    face = np.clip(shade[:, None] * rgb[None, :], 0.0, 1.0)
    colors = np.concatenate([face, np.ones((len(face), 1))], axis=1)
    fig = ax.figure
    # Vertices in points (scaled by radius), placed at each triangle's pose centre in data space.
    coll = PolyCollection(
        list(tri * radius_pt),
        facecolors=colors,
        edgecolors=colors,
        linewidths=0.15,
        offsets=centres[owner],
        offset_transform=ax.transData,
        transform=Affine2D().scale(1.0 / 72.0) + fig.dpi_scale_trans,
        zorder=zorder,
        antialiased=True,
    )
    ax.add_collection(coll, autolim=False)
    return coll
