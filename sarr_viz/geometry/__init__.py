"""Geometry: primitives and glyphs, CAD mesh loading, symmetry detection.

``import sarr_viz.geometry`` is light: trimesh and scipy are imported inside the functions.
"""

from __future__ import annotations

from .mesh import MESH_FORMATS, load_mesh, mesh_diameter, surface_centroid
from .primitives import (
    ASSET_SPECS,
    ASSETS_DIR,
    asset_info,
    asset_names,
    build_asset,
    generate_primitives,
    glyph_for_class,
    glyph_mesh,
    load_asset,
    manifest,
    toothed_rim,
)

__all__ = [
    "ASSETS_DIR",
    "ASSET_SPECS",
    "MESH_FORMATS",
    "asset_info",
    "asset_names",
    "build_asset",
    "generate_primitives",
    "glyph_for_class",
    "glyph_mesh",
    "load_asset",
    "load_mesh",
    "manifest",
    "mesh_diameter",
    "surface_centroid",
    "toothed_rim",
]
