"""The shipped primitives and symmetry-class glyphs (``assets/primitives/``).

Every asset is built here with trimesh, in millimetres, centred at its symmetry centre
(the area-weighted surface centroid, which every symmetry fixes), and has *exactly* the
rotation group its manifest lists (``"group"``; for most assets ``G(kappa)`` of its kappa,
for the Platonic solids ``T``, ``O``, ``I`` in the standard frames of scipy's
``Rotation.create_group``): the detection tests check ``detect(asset)`` against it under the
strict tolerance.  Glyph design: a body with the
class's symmetry plus a detail that breaks exactly the turns the class lacks (the paper's
Fig. 2 object: a cuboid with a boss on top is class II).

``generate_primitives(out_dir)`` writes ``NAME.ply``, ``NAME.glb`` and ``manifest.json``
byte-identically on every run (fixed vertex order, no timestamps).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import InputError, SymmetryError
from ..groups import RotationGroup, group_from_kappa, named_group, same_group
from ..io.atomic import atomic_write_bytes, atomic_write_text
from ..io.jsonfile import read_json
from ..symmetry import SymLike, format_kappa, kappa_to_json, parse_group, parse_kappa, resolve
from .mesh import load_mesh, surface_centroid

__all__ = [
    "ASSETS_DIR",
    "AssetSpec",
    "ASSET_SPECS",
    "asset_names",
    "asset_info",
    "load_asset",
    "build_asset",
    "glyph_for_class",
    "glyph_mesh",
    "asset_group",
    "asset_for_group",
    "toothed_rim",
    "platonic_solid",
    "prism",
    "pyramid",
    "soccer_ball",
    "generate_primitives",
    "manifest",
]

ASSETS_DIR = Path(__file__).resolve().parents[2] / "assets" / "primitives"

# Facets for curved surfaces: fine enough that the faceting error (< 0.05 mm here) stays
# far below the strict detection tolerance (0.2 % of the diameter).
_SECTIONS = 64


# --------------------------------------------------------------------------------------
# Building blocks (all centred later, at the end of build_asset)


def _box(extents, centre=(0.0, 0.0, 0.0)):
    import trimesh

    m = trimesh.creation.box(extents=np.asarray(extents, dtype=np.float64))
    m.apply_translation(np.asarray(centre, dtype=np.float64))
    return m


def _revolve(profile, sections: int = _SECTIONS):
    """Solid of revolution about z from an ``(r, z)`` profile that starts and ends on the axis."""
    import trimesh

    return trimesh.creation.revolve(np.asarray(profile, dtype=np.float64), sections=int(sections))


def _cylinder(radius: float, height: float, axis: int = 2, centre=(0.0, 0.0, 0.0), sections: int = _SECTIONS):
    m = _revolve([[0, -height / 2], [radius, -height / 2], [radius, height / 2], [0, height / 2]], sections)
    if axis != 2:
        m.apply_transform(_axis_to(axis))
    m.apply_translation(np.asarray(centre, dtype=np.float64))
    return m


def _axis_to(axis: int) -> np.ndarray:
    """4x4 rotation taking the z axis to ``axis`` (0 = x, 1 = y)."""
    T = np.eye(4)
    if axis == 0:
        T[:3, :3] = [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]  # Ry(90): z -> x
    elif axis == 1:
        T[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]  # Rx(-90): z -> y
    return T


def _concat(parts):
    import trimesh

    return trimesh.util.concatenate(parts)


def toothed_rim(teeth: int, radius: float = 40.0, two_sided: bool = False) -> "object":
    """A flat ring with ``teeth`` teeth standing on its top face: kappa ``1,1,teeth`` (``C_n``).

    The ring's facets are a multiple of ``teeth`` so the triangulation is ``teeth``-fold too;
    teeth only on top break the 180-degree flips about x and y.  With ``two_sided`` the same
    teeth stand on the bottom face too: the group ``D_n`` (flips about x, the first tooth's axis).
    """
    if teeth < 1:
        raise InputError(f"a toothed rim needs at least 1 tooth, got {teeth}")
    r_in, r_out, h = radius - 6.0, radius + 6.0, 8.0
    sections = teeth * max(1, math.ceil(_SECTIONS / teeth))
    ring = _revolve([[r_in, -h / 2], [r_out, -h / 2], [r_out, h / 2], [r_in, h / 2], [r_in, -h / 2]], sections)
    pitch = 2 * math.pi * radius / teeth
    width = min(10.0, 0.5 * pitch)
    tooth_h = 8.0
    parts = [ring]
    for side in (1.0, -1.0) if two_sided else (1.0,):
        for k in range(teeth):
            t = _box([12.0, width, tooth_h], centre=(radius, 0.0, side * (h / 2 + tooth_h / 2 - 0.5)))
            phi = 2 * math.pi * k / teeth
            c, s = math.cos(phi), math.sin(phi)
            T = np.eye(4)
            T[:2, :2] = [[c, -s], [s, c]]
            t.apply_transform(T)
            parts.append(t)
    return _concat(parts)


def _hull_mesh(points: np.ndarray):
    import trimesh

    return trimesh.convex.convex_hull(np.asarray(points, dtype=np.float64))


_PHI = (1 + 5**0.5) / 2


def _icosahedron_vertices() -> np.ndarray:
    """(0, +-1, +-phi) and cyclic: 2-fold axes along x, y, z, the frame of scipy's ``I``."""
    out = []
    for a in (1.0, -1.0):
        for b in (_PHI, -_PHI):
            out += [(0.0, a, b), (a, b, 0.0), (b, 0.0, a)]
    return np.array(out)


def platonic_solid(name: str, radius: float = 40.0):
    """A Platonic solid with circumradius ``radius`` mm, centred, in the standard frame of
    its group (scipy's ``Rotation.create_group``): ``tetrahedron`` (``T``: vertices
    ``(1,1,1)``, ``(1,-1,-1)``, ...), ``cube`` and ``octahedron`` (``O``), ``dodecahedron`` and
    ``icosahedron`` (``I``) -> ``trimesh.Trimesh``.
    """
    key = name.strip().lower()
    if key == "tetrahedron":
        v = np.array([(1, 1, 1), (1, -1, -1), (-1, 1, -1), (-1, -1, 1)], dtype=np.float64)
    elif key == "cube":
        v = np.array([(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=np.float64)
    elif key == "octahedron":
        v = np.concatenate([np.eye(3), -np.eye(3)])
    elif key == "icosahedron":
        v = _icosahedron_vertices()
    elif key == "dodecahedron":
        ico = _hull_mesh(_icosahedron_vertices())
        v = np.asarray(ico.triangles_center)  # the dual: one vertex per icosahedron face
    else:
        raise InputError(f"unknown Platonic solid {name!r}; choose tetrahedron, cube, octahedron, dodecahedron or icosahedron")
    v = v / np.linalg.norm(v, axis=1, keepdims=True) * float(radius)
    return _hull_mesh(v)


def soccer_ball(radius: float = 40.0, subdivisions: int = 0, inflate: float = 0.0):
    """A truncated icosahedron (group ``I``, 2-fold axes along x, y, z) -> ``trimesh.Trimesh``.

    Its 60 corners lie a third of the way along the icosahedron's edges; each of the 12
    pentagons and 20 hexagons is fanned from a centre vertex (raised 1 % so it is a hull
    vertex), so the triangulation keeps the whole group.  ``subdivisions`` midpoint steps
    (4x faces each) and ``inflate`` in [0, 1] (vertices pushed that part of the way onto
    the circumscribed sphere) make a ball with curved panels, as a scanned or modelled one.

    Args:
        radius: circumradius before inflation, mm.
        subdivisions: midpoint subdivision steps (180 faces, then 720, 2880, 11520, ...).
        inflate: 0 (flat panels) .. 1 (every vertex on the sphere).
    """
    ico = _hull_mesh(_icosahedron_vertices())
    v, e = np.asarray(ico.vertices), np.asarray(ico.edges_unique)
    corners = np.vstack([v[e[:, 0]] * 2 / 3 + v[e[:, 1]] / 3, v[e[:, 0]] / 3 + v[e[:, 1]] * 2 / 3])
    dirs = np.vstack([v, np.asarray(ico.triangles_center)])
    dirs = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
    centres = dirs * (corners @ dirs.T).max(axis=0)[:, None] * 1.01
    mesh = _hull_mesh(np.vstack([corners, centres]))
    for _ in range(int(subdivisions)):
        mesh = mesh.subdivide()
    r = np.linalg.norm(mesh.vertices, axis=1, keepdims=True)
    pts = mesh.vertices * ((1.0 - inflate) + inflate * r.max() / r)
    mesh.vertices = pts * float(radius) / float(np.linalg.norm(pts, axis=1).max())
    return mesh


def _polygon(n: int, radius: float, z: float) -> np.ndarray:
    a = 2 * np.pi * np.arange(n) / n
    return np.stack([radius * np.cos(a), radius * np.sin(a), np.full(n, float(z))], axis=1)


def prism(n: int, radius: float = 35.0, height: float = 50.0):
    """A regular ``n``-gon prism about z (a corner on +x), centred: the group ``D_n`` in its
    standard frame (unless the proportions make it a cube) -> ``trimesh.Trimesh``."""
    if n < 3:
        raise InputError(f"a prism needs at least 3 sides, got {n}")
    return _hull_mesh(np.concatenate([_polygon(n, radius, -height / 2), _polygon(n, radius, height / 2)]))


def pyramid(n: int, radius: float = 35.0, height: float = 50.0):
    """A regular ``n``-gon pyramid about z (base corner on +x, apex on +z): the group ``C_n``
    (unless ``n = 3`` and the proportions make it a regular tetrahedron) -> ``trimesh.Trimesh``."""
    if n < 3:
        raise InputError(f"a pyramid needs at least 3 sides, got {n}")
    return _hull_mesh(np.concatenate([_polygon(n, radius, 0.0), [[0.0, 0.0, float(height)]]]))


# --------------------------------------------------------------------------------------
# The catalogue


@dataclass(frozen=True)
class AssetSpec:
    """One shipped asset.

    Attributes:
        name: file stem.
        symmetry: its rotation group as a kappa (``"2,2,inf"``: the group ``G(kappa)``) or a
            group spec (``"T"``, ``"O"``, ``"I"``, see :func:`sarr_viz.groups.parse_group`).
        description: one line.
        build: builds the mesh (before centring).
        classes: shipped classes this asset is the glyph of.
    """

    name: str
    symmetry: str
    description: str
    build: Callable[[], object]
    classes: tuple[str, ...] = ()

    def group(self) -> RotationGroup:
        """The asset's rotation group in its model frame."""
        if "," in self.symmetry:
            return group_from_kappa(parse_kappa(self.symmetry))
        return parse_group(self.symmetry)

    @property
    def kappa(self) -> str:
        """The largest kappa subgroup of the group, as text (``"2,2,2"`` for the tetrahedron)."""
        return format_kappa(self.group().kappa_subgroup())

    @property
    def kappa_exact(self) -> bool:
        """Whether the kappa is the asset's whole group (only then is it a glyph of that kappa)."""
        return self.group().exact_kappa() is not None


def _cuboid(x, y, z):
    return lambda: _box([x, y, z])


def _tless_body_with_top_boss():
    # The paper's Fig. 2 object: cuboid with a detail on top (breaks the x and y flips).
    return _concat([_box([80, 60, 40]), _box([40, 20, 12], centre=(0, 0, 20 + 5))])


def _tless_I():
    # Off-centre lug on the +x face breaks every turn.
    return _concat([_box([80, 60, 40]), _box([16, 14, 12], centre=(40 + 6, 14, 8))])


def _tless_III():
    # Square body with a cross on top: four-fold about z, no flips.
    return _concat(
        [
            _box([60, 60, 40]),
            _box([40, 12, 10], centre=(0, 0, 20 + 4)),
            _box([12, 40, 10], centre=(0, 0, 20 + 4)),
        ]
    )


def _tless_IV():
    # Lamp-shade frustum with a knob on top: continuous about z, no flip.
    return _revolve([[0, 0], [40, 0], [20, 60], [8, 60], [8, 72], [0, 72]])


def _tless_V():
    # Class II's glyph lying on its side (boss on +y): two-fold about y only, as the
    # paper notes class V objects are class II ones with another "upright" pose.
    m = _tless_body_with_top_boss()
    m.apply_transform(_axis_to(1))
    return m


def _itodd_I():
    # L-bracket with an off-centre peg: no symmetry.
    return _concat(
        [
            _box([70, 40, 8], centre=(0, 0, 0)),
            _box([8, 40, 50], centre=(-31, 0, 25 - 4)),
            _cylinder(5, 14, centre=(18, 10, 4 + 7 - 1)),
        ]
    )


def _itodd_II():
    # Flat plate with two through posts: the three 180-degree flips, nothing more.
    return _concat([_box([100, 60, 8]), _cylinder(6, 24, centre=(-36, 0, 0)), _cylinder(6, 24, centre=(36, 0, 0))])


def _itodd_III():
    # Bolt: shaft and a chamfered head at one end: continuous about z, no flip.
    return _revolve([[0, 0], [10, 0], [10, 40], [22, 40], [22, 48], [18, 52], [0, 52]])


def _itodd_V():
    # Clamp: a U opening towards +y with a screw along y: two-fold about y only.
    return _concat(
        [
            _box([80, 12, 20], centre=(0, -24, 0)),
            _box([12, 48, 20], centre=(-34, 0, 0)),
            _box([12, 48, 20], centre=(34, 0, 0)),
            _cylinder(4, 44, axis=1, centre=(0, -14, 0), sections=32),
        ]
    )


def _itodd_IX():
    # Spool: a cylinder with wider caps at both ends: continuous about z and the flips.
    return _revolve([[0, -36], [30, -36], [30, -30], [22, -30], [22, 30], [30, 30], [30, 36], [0, 36]])


def _cone():
    return _revolve([[0, 0], [35, 0], [0, 70]])


def _sphere():
    import trimesh

    return trimesh.creation.icosphere(subdivisions=4, radius=40.0)


def _torus():
    import trimesh

    return trimesh.creation.torus(major_radius=35.0, minor_radius=12.0, major_sections=_SECTIONS, minor_sections=24)


ASSET_SPECS: dict[str, AssetSpec] = {
    s.name: s
    for s in (
        AssetSpec("CUBOID", "2,2,2", "box 80 x 60 x 40 mm, every face a non-square rectangle", _cuboid(80, 60, 40), ("CUBOID",)),
        AssetSpec("CUB_XY", "2,2,4", "box 60 x 60 x 90 mm, faces parallel to XY are squares", _cuboid(60, 60, 90), ("CUB_XY",)),
        AssetSpec("CUB_XZ", "2,4,2", "box 60 x 90 x 60 mm, faces parallel to XZ are squares", _cuboid(60, 90, 60), ("CUB_XZ",)),
        AssetSpec("CUB_YZ", "4,2,2", "box 90 x 60 x 60 mm, faces parallel to YZ are squares", _cuboid(90, 60, 60), ("CUB_YZ",)),
        AssetSpec("CUBE", "4,4,4", "cube 60 mm", _cuboid(60, 60, 60), ("CUBE",)),
        AssetSpec("CYLINDER", "2,2,inf", "cylinder about z, radius 30 mm, height 80 mm", lambda: _cylinder(30, 80), ("CYLINDER",)),
        AssetSpec("TORUS", "2,2,inf", "torus about z, radii 35 and 12 mm", _torus, ("TORUS",)),
        AssetSpec("SPHERE", "inf,inf,inf", "sphere, radius 40 mm (icosphere)", _sphere, ("SPHERE",)),
        AssetSpec("CONE", "1,1,inf", "cone about z, base radius 35 mm, height 70 mm", _cone),
        AssetSpec("tless_I", "1,1,1", "T-LESS class I glyph: cuboid with an off-centre lug on +x", _tless_I, ("tless:I",)),
        AssetSpec("tless_II", "1,1,2", "T-LESS class II glyph: cuboid with a centred boss on top (paper Fig. 2)", _tless_body_with_top_boss, ("tless:II",)),
        AssetSpec("tless_III", "1,1,4", "T-LESS class III glyph: square block with a cross on top", _tless_III, ("tless:III",)),
        AssetSpec("tless_IV", "1,1,inf", "T-LESS class IV glyph: frustum with a knob on top", _tless_IV, ("tless:IV",)),
        AssetSpec("tless_V", "1,2,1", "T-LESS class V glyph: the class II glyph lying on its side (boss on +y)", _tless_V, ("tless:V",)),
        AssetSpec("itodd_I", "1,1,1", "ITODD class I glyph: L-bracket with an off-centre peg", _itodd_I, ("itodd:I",)),
        AssetSpec("itodd_II", "2,2,2", "ITODD class II glyph: flat plate with two through posts", _itodd_II, ("itodd:II",)),
        AssetSpec("itodd_III", "1,1,inf", "ITODD class III glyph: bolt with a chamfered head", _itodd_III, ("itodd:III",)),
        AssetSpec("itodd_IV", "1,1,5", "ITODD class IV glyph: rim with 5 teeth on top", lambda: toothed_rim(5), ("itodd:IV",)),
        AssetSpec("itodd_V", "1,2,1", "ITODD class V glyph: U-clamp opening towards +y with a screw", _itodd_V, ("itodd:V",)),
        AssetSpec("itodd_VI", "1,1,18", "ITODD class VI glyph: rim with 18 teeth on top", lambda: toothed_rim(18), ("itodd:VI",)),
        AssetSpec("itodd_VII", "1,1,23", "ITODD class VII glyph: rim with 23 teeth on top", lambda: toothed_rim(23), ("itodd:VII",)),
        AssetSpec("itodd_VIII", "1,1,12", "ITODD class VIII glyph: rim with 12 teeth on top", lambda: toothed_rim(12), ("itodd:VIII",)),
        AssetSpec("itodd_IX", "2,2,inf", "ITODD class IX glyph: spool (cylinder with wider caps at both ends)", _itodd_IX, ("itodd:IX",)),
        AssetSpec("TETRAHEDRON", "T", "regular tetrahedron, circumradius 45 mm: group T, 2-fold axes along x, y, z",
                  lambda: platonic_solid("tetrahedron", 45.0)),
        AssetSpec("OCTAHEDRON", "O", "regular octahedron, circumradius 45 mm: group O, corners on x, y, z",
                  lambda: platonic_solid("octahedron", 45.0)),
        AssetSpec("ICOSAHEDRON", "I", "regular icosahedron, circumradius 40 mm: group I, 2-fold axes along x, y, z",
                  lambda: platonic_solid("icosahedron", 40.0)),
        AssetSpec("D6_PRISM", "2,2,6", "hexagonal prism about z, circumradius 35 mm, height 50 mm: group D6 (a corner on +x)",
                  lambda: prism(6, 35.0, 50.0)),
    )
}


def asset_names() -> list[str]:
    """Names of the shipped assets, in manifest order."""
    return list(ASSET_SPECS)


def _spec(name: str) -> AssetSpec:
    if name in ASSET_SPECS:
        return ASSET_SPECS[name]
    low = {k.lower(): k for k in ASSET_SPECS}
    key = name.strip().lower().replace(":", "_")
    if key in low:
        return ASSET_SPECS[low[key]]
    raise InputError(f"unknown asset {name!r}; known assets: {', '.join(ASSET_SPECS)}")


def _finish(mesh):
    """Centre at the symmetry centre and fix a canonical float64 form."""
    import trimesh

    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    out = trimesh.Trimesh(vertices=v, faces=f, process=False)
    c = surface_centroid(out)
    # Round the centre so tiny float noise does not move the files between platforms.
    out.vertices = v - np.round(c, 9)
    return out


@lru_cache(maxsize=64)
def _built(name: str):
    return _finish(_spec(name).build())


def build_asset(name: str):
    """Build an asset from code (float64, exactly as designed) -> ``trimesh.Trimesh``, mm."""
    return _built(_spec(name).name).copy()


def _info(spec: AssetSpec, mesh) -> dict:
    ext = mesh.bounds[1] - mesh.bounds[0]
    group = spec.group()
    return {
        "name": spec.name,
        "file": f"{spec.name}.ply",
        "glb": f"{spec.name}.glb",
        "group": {k: v for k, v in group.to_json().items() if k in ("type", "order", "spec")},
        "kappa": kappa_to_json(group.kappa_subgroup()),
        "kappa_exact": spec.kappa_exact,
        "dims_mm": [round(float(e), 3) for e in ext],
        "faces": int(len(mesh.faces)),
        "classes": list(spec.classes),
        "description": spec.description,
    }


def manifest() -> list[dict]:
    """The manifest records, built from code (what ``manifest.json`` must contain)."""
    return [_info(s, _built(s.name)) for s in ASSET_SPECS.values()]


def asset_info(name: str) -> dict:
    """One manifest record: ``name``, ``file`` (PLY), ``glb``, ``group`` (``type``, ``order``
    and ``spec``, which :func:`sarr_viz.groups.parse_group` reads back), ``kappa`` (the largest kappa subgroup, ints and ``"inf"``),
    ``kappa_exact`` (whether that kappa is the whole group), ``dims_mm`` (bounding-box extents
    x, y, z), ``faces``, ``classes``, ``description``.

    Read from the shipped ``manifest.json`` where present, else built from code.
    """
    spec = _spec(name)
    path = ASSETS_DIR / "manifest.json"
    if path.is_file():
        try:
            records = read_json(path)["assets"]
            for rec in records:
                if rec.get("name") == spec.name:
                    return dict(rec)
        except (ValueError, KeyError, TypeError):  # InputError (unreadable, not JSON) is a ValueError
            raise InputError(f"{path}: not a valid sarr-viz asset manifest; regenerate it with `sarr-viz primitives`") from None
    return _info(spec, _built(spec.name))


def load_asset(name: str):
    """The shipped mesh of an asset (mm, centred at its symmetry centre) -> ``trimesh.Trimesh``.

    Reads ``assets/primitives/NAME.ply``; falls back to building it from code if the file
    is missing (e.g. an installed package without the assets folder).
    """
    spec = _spec(name)
    path = ASSETS_DIR / f"{spec.name}.ply"
    if path.is_file():
        return load_mesh(path)
    return build_asset(spec.name)


def glyph_for_class(sym: SymLike) -> str:
    """The asset name that shows a class or kappa.

    A shipped class gets its own glyph (``tless:II -> "tless_II"``, ``CUB_XY -> "CUB_XY"``); any
    other kappa gets an asset with the same kappa where one exists, else a sensible
    stand-in: ``SPHERE`` for two or more continuous axes, ``CYLINDER``/``CONE`` for a
    continuous z with/without flips, the rim with the nearest tooth count for ``1,1,n``,
    ``CUBOID`` for three 2-fold-or-more axes, ``tless_I`` otherwise.  (Use
    :func:`glyph_mesh` for a mesh with exactly that kappa where one can be built.)
    """
    cls = resolve(sym)
    for spec in ASSET_SPECS.values():
        if cls.name in spec.classes:
            return spec.name
    key = format_kappa(cls.kappa)
    for spec in ASSET_SPECS.values():  # same kappa (as its whole group): primitives first, then glyphs
        if spec.kappa_exact and spec.kappa == key:
            return spec.name
    kx, ky, kz = cls.kappa
    n_inf = sum(math.isinf(k) for k in cls.kappa)
    if n_inf >= 2:
        return "SPHERE"
    if math.isinf(kz):
        return "CYLINDER" if (kx > 1 or ky > 1) else "CONE"
    if n_inf == 1:
        return "CYLINDER"
    if kx == 1 and ky == 1:
        rims = {1: "tless_I", 2: "tless_II", 4: "tless_III", 5: "itodd_IV", 12: "itodd_VIII", 18: "itodd_VI", 23: "itodd_VII"}
        return rims[min(rims, key=lambda n: (abs(n - kz), n))]
    if min(cls.kappa) >= 2:
        return "CUBOID"
    return "tless_I"


def glyph_mesh(sym: SymLike):
    """A mesh with exactly the class's kappa where one can be built, else the stand-in.

    ``1,1,n`` for any n gets a rim with n teeth; other kappa get :func:`glyph_for_class`'s asset.
    """
    cls = resolve(sym)
    kx, ky, kz = cls.kappa
    name = glyph_for_class(cls)
    if kx == 1 and ky == 1 and not math.isinf(kz) and kz > 2 and _spec(name).kappa != format_kappa(cls.kappa):
        return _finish(toothed_rim(int(kz)))
    return load_asset(name)


def asset_group(name: str) -> RotationGroup:
    """The rotation group of a shipped asset, in its model frame (what its manifest lists)."""
    return _spec(name).group()


def asset_for_group(group: RotationGroup | str) -> str | None:
    """The shipped asset whose group is exactly ``group`` (same rotations), or None.

    ``"T" -> "TETRAHEDRON"``, ``"O" -> "CUBE"``, ``"I" -> "ICOSAHEDRON"``, ``"D6" -> "D6_PRISM"``
    (a group spec or a :class:`~sarr_viz.groups.RotationGroup`; a frame other than the
    asset's gives None).
    """
    g = parse_group(group) if isinstance(group, str) else group
    for spec in ASSET_SPECS.values():
        if same_group(spec.group(), g):
            return spec.name
    return None


def mesh_for_group(group: RotationGroup):
    """A mesh whose rotation symmetry group is exactly ``group`` (in the model frame), with a name.

    Returns ``(mesh, name)`` -- the name is the asset's (``"TETRAHEDRON"``) or the asset turned
    into the frame (``"TETRAHEDRON@0.1,0.2,0.3"``) -- or None where nothing fits.

    The shipped asset of that group where one ships in that frame; else the mesh of the
    group's type in its standard frame (the asset, ``T -> TETRAHEDRON``, ``D6 -> D6_PRISM``,
    or :func:`glyph_mesh` of its kappa, e.g. a rim with n teeth for ``C_n``) turned by the
    group's frame ``F``: a mesh fixed by ``G`` turned by ``F`` is fixed by ``F G F^T``.  The
    one rule for the explorer's and the figures' glyph of a group.
    """
    name = asset_for_group(group)
    if name is not None:
        return load_asset(name), name
    std = named_group(group.type_name)
    name = asset_for_group(std)
    try:
        mesh = load_asset(name) if name is not None else glyph_mesh(std)
    except SymmetryError:  # no asset and no kappa class for the standard group
        return None
    turned = mesh.copy()
    T = np.eye(4)
    T[:3, :3] = np.asarray(group.frame, dtype=np.float64)
    turned.apply_transform(T)
    return turned, f"{name or glyph_for_class(std)}@{group.spec().partition('@')[2]}"


# --------------------------------------------------------------------------------------
# Writing the assets deterministically


def _ply_bytes(mesh) -> bytes:
    from trimesh.exchange.ply import export_ply

    return export_ply(mesh, encoding="binary", vertex_normal=False, include_attributes=False)


def _glb_bytes(mesh) -> bytes:
    import trimesh
    from trimesh.exchange.gltf import export_glb

    m = trimesh.Trimesh(vertices=mesh.vertices, faces=mesh.faces, process=False)
    scene = trimesh.Scene()
    scene.add_geometry(m, geom_name="mesh", node_name="mesh")
    return export_glb(scene, include_normals=False)


def _merged_records(path: Path, fresh: list[dict]) -> list[dict]:
    """``fresh`` records merged into those of the manifest at ``path`` (if any), in shipped order.

    Raises:
        InputError: a manifest that is there but not a sarr-viz manifest (it is not overwritten).
    """
    if not path.is_file():
        return fresh
    data = read_json(path)
    old = data.get("assets") if isinstance(data, dict) else None
    if not isinstance(old, list) or not all(isinstance(r, dict) and "name" in r for r in old):
        raise InputError(f"{path}: not a sarr-viz assets manifest (no 'assets' list of records); move it away first")
    by_name = {str(r["name"]): r for r in old} | {r["name"]: r for r in fresh}
    order = [n for n in ASSET_SPECS if n in by_name] + [n for n in by_name if n not in ASSET_SPECS]
    return [by_name[n] for n in order]


def generate_primitives(out_dir: str | os.PathLike = ASSETS_DIR, names: list[str] | None = None) -> list[Path]:
    """Write ``NAME.ply``, ``NAME.glb`` per asset and ``manifest.json`` into ``out_dir``.

    With ``names``, a ``manifest.json`` already in ``out_dir`` keeps its other assets' records
    (the shipped folder stays whole when one asset is regenerated).

    Deterministic: the same bytes on every run (the generator has no randomness and the
    writers add no timestamps).  Files are written atomically.

    Returns:
        The paths written, manifest last.

    Raises:
        InputError: an unknown asset name, or an output path that is a file or cannot be created.
    """
    out = Path(out_dir)
    chosen = [_spec(n).name for n in names] if names else list(ASSET_SPECS)
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: is a file, not a folder for the assets")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{out}: cannot create the folder ({exc.strerror or exc})") from None
    records = _merged_records(out / "manifest.json", [r for r in manifest() if r["name"] in chosen])
    written: list[Path] = []
    for name in chosen:
        mesh = _built(name)
        for ext, data in (("ply", _ply_bytes(mesh)), ("glb", _glb_bytes(mesh))):
            p = out / f"{name}.{ext}"
            atomic_write_bytes(p, data)
            written.append(p)
    doc = {
        "description": "sarr-viz primitives and symmetry-class glyphs; mm, centred at the symmetry centre; "
        "regenerate with `sarr-viz primitives --out DIR`",
        "units": "mm",
        "assets": records,
    }
    p = out / "manifest.json"
    atomic_write_text(p, json.dumps(doc, indent=2) + "\n")
    written.append(p)
    return written
