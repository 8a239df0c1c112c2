"""Geometry: primitives, Platonic solids and glyphs, CAD mesh loading, full-group symmetry detection.

``import sarr_viz.geometry`` is light: trimesh is imported inside the functions that need it.
"""

from __future__ import annotations

from .mesh import MESH_FORMATS, check_mesh_path, entry_for_mesh, load_mesh, mesh_diameter, surface_centroid
from .primitives import (
    ASSET_SPECS,
    ASSETS_DIR,
    asset_for_group,
    asset_group,
    asset_info,
    asset_names,
    build_asset,
    generate_primitives,
    glyph_for_class,
    glyph_mesh,
    load_asset,
    manifest,
    mesh_for_group,
    platonic_solid,
    prism,
    pyramid,
    soccer_ball,
    toothed_rim,
)

__all__ = [
    "ASSETS_DIR",
    "ASSET_SPECS",
    "MESH_FORMATS",
    "asset_for_group",
    "mesh_for_group",
    "asset_group",
    "asset_info",
    "asset_names",
    "build_asset",
    "entry_for_mesh",
    "generate_primitives",
    "glyph_for_class",
    "glyph_mesh",
    "load_asset",
    "load_mesh",
    "check_mesh_path",
    "manifest",
    "mesh_diameter",
    "platonic_solid",
    "prism",
    "pyramid",
    "soccer_ball",
    "surface_centroid",
    "toothed_rim",
]
