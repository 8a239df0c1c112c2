"""Geometry: asset API, glyph choice, mesh loading and its one-line errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from sarr_viz import geometry
from sarr_viz.errors import InputError
from sarr_viz.geometry import glyph_for_class, load_mesh
from sarr_viz.geometry.mesh import mesh_diameter
from sarr_viz.symmetry import ALL_CLASSES, parse_kappa, symmetry_group


def test_asset_api_lists_every_shipped_class_glyph():
    names = geometry.asset_names()
    for need in ["CUBOID", "CUB_XY", "CUB_XZ", "CUB_YZ", "CUBE", "CYLINDER", "TORUS", "SPHERE", "CONE"]:
        assert need in names
    for cls in ALL_CLASSES.values():
        name = glyph_for_class(cls)
        info = geometry.asset_info(name)
        # A shipped class's glyph carries exactly that class's kappa.
        kappa = tuple(math.inf if k == "inf" else float(k) for k in info["kappa"])
        assert kappa == cls.kappa, (cls.name, name)
        assert cls.name in info["classes"]


def test_asset_info_fields_and_load_asset_units():
    info = geometry.asset_info("tless:II")  # class-style names are accepted too
    assert info["name"] == "tless_II"
    assert set(info) >= {"name", "file", "kappa", "dims_mm", "description"}
    assert info["kappa"] == [1, 1, 2]
    m = geometry.load_asset("tless_II")
    ext = m.bounds[1] - m.bounds[0]
    assert np.allclose(ext, info["dims_mm"], atol=1e-3)  # mm, as the manifest says
    # The design (paper Fig. 2): an 80 x 60 x 40 mm box with a 40 x 20 x 12 mm boss on top (1 mm sunk in).
    assert np.allclose(ext, [80, 60, 51], atol=1e-6)
    with pytest.raises(InputError, match="unknown asset"):
        geometry.asset_info("NOPE")


@pytest.mark.parametrize(
    "sym, expected",
    [
        ("tless:II", "tless_II"),
        ("II", "tless_II"),
        ("itodd:IX", "itodd_IX"),
        ("CUB_XY", "CUB_XY"),
        ("1,1,inf", "CONE"),  # same kappa as a shipped asset: primitives first
        ("2,2,inf", "CYLINDER"),
        ("1,1,6", "itodd_IV"),  # nearest rim tooth count (5)
        ("inf,inf,1", "SPHERE"),
        ("2,3,2", "CUBOID"),
        ("1,3,1", "tless_I"),
    ],
)
def test_glyph_for_class_custom_kappa(sym, expected):
    assert glyph_for_class(sym) == expected


def test_glyph_mesh_builds_exact_rim_for_custom_n_fold():
    from sarr_viz.geometry.detect import detect_symmetry

    m = geometry.glyph_mesh("1,1,7")
    assert detect_symmetry(m).kappa == (1.0, 1.0, 7.0)


@pytest.mark.parametrize("name", geometry.asset_names())
def test_every_asset_is_centred_at_its_symmetry_centre(name):
    """Oracles independent of the generator's centring: every listed group element maps the
    surface onto itself about the origin (trimesh's closest-point query), and the origin is the
    mean of 200,000 points sampled uniformly on the surface (to the sampling error)."""
    m = geometry.build_asset(name)
    pts = np.asarray(m.sample(300, seed=1))
    for g in geometry.asset_group(name).sample(3)[1:6]:
        _, d, _ = m.nearest.on_surface(pts @ g.T)
        assert d.max() < 0.05, name  # mm: the faceting of curved assets, far below detection's 0.2 %
    mean = np.asarray(m.sample(200_000, seed=2)).mean(axis=0)
    assert np.linalg.norm(mean) < 0.3, name  # standard error about 0.05 mm for these sizes


@pytest.mark.parametrize(
    "name, faces, vertices",
    [("tetrahedron", 4, 4), ("cube", 12, 8), ("octahedron", 8, 6), ("dodecahedron", 36, 20), ("icosahedron", 20, 12)],
)
def test_platonic_solids(name, faces, vertices):
    m = geometry.platonic_solid(name, radius=50.0)
    assert len(m.faces) == faces and len(m.vertices) == vertices
    assert np.allclose(np.linalg.norm(m.vertices, axis=1), 50.0)  # circumradius
    assert m.is_watertight and m.volume > 0
    if name in ("tetrahedron", "octahedron", "icosahedron"):  # triangular faces: every hull edge is an edge
        edges = np.linalg.norm(np.diff(m.vertices[m.edges_unique], axis=1)[:, 0], axis=1)
        assert np.allclose(edges, edges[0])


def test_prism_pyramid_and_two_sided_rim():
    p = geometry.prism(6, 35.0, 50.0)
    assert len(p.vertices) == 12 and np.allclose(p.bounds[:, 2], [-25, 25]) and np.isclose(p.vertices[:, 0].max(), 35.0)
    y = geometry.pyramid(5, 30.0, 40.0)
    assert len(y.vertices) == 6 and np.isclose(y.vertices[:, 2].max(), 40.0) and y.is_watertight
    one = geometry.toothed_rim(7)
    two = geometry.toothed_rim(7, two_sided=True)
    assert len(two.faces) == len(one.faces) + 7 * 12  # 7 more teeth of 12 triangles
    assert np.isclose(two.bounds[0, 2], -one.bounds[1, 2])  # the bottom teeth mirror the top ones
    with pytest.raises(InputError):
        geometry.prism(2)
    with pytest.raises(InputError):
        geometry.platonic_solid("cuboctahedron")


def test_load_mesh_formats_center_and_scale(tmp_path):
    box = trimesh.creation.box(extents=[0.08, 0.06, 0.04])
    box.apply_translation([0.01, 0.02, 0.03])
    for ext in ("ply", "obj", "stl", "glb", "off"):
        p = tmp_path / f"box.{ext}"
        box.export(p)
        m = load_mesh(p, center=True, scale=1000.0)
        assert isinstance(m, trimesh.Trimesh)
        assert np.allclose(m.bounds[1] - m.bounds[0], [80, 60, 40], atol=1e-3), ext
        assert np.allclose(m.bounds.mean(axis=0), 0, atol=1e-3), ext


def test_load_mesh_decimates_for_display(tmp_path):
    m = trimesh.creation.icosphere(subdivisions=5, radius=50)
    p = tmp_path / "sphere.ply"
    m.export(p)
    out = load_mesh(p, max_faces=2000)
    try:
        import fast_simplification  # noqa: F401
    except ImportError:
        pytest.skip("no quadric decimation backend (fast_simplification) installed: full mesh returned")
    assert len(out.faces) <= 2200


def _one_line(exc: pytest.ExceptionInfo, path) -> None:
    msg = str(exc.value)
    assert "\n" not in msg
    assert str(path) in msg


@pytest.mark.parametrize(
    "name, content, match",
    [
        ("empty.ply", b"", "empty"),
        ("garbage.ply", b"this is not a ply file at all\x00\x01\x02", "cannot read|no triangles|point cloud"),
        ("truncated.ply", b"ply\nformat binary_little_endian 1.0\nelement vertex 100\nproperty float x\n"
         b"property float y\nproperty float z\nelement face 50\nproperty list uchar int vertex_indices\nend_header\n\x00\x01",
         "cannot read|no triangles|point cloud|out of range"),
        ("cloud.ply", b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
         b"end_header\n0 0 0\n1 0 0\n0 1 0\n", "point cloud"),
        ("lines.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2\nl 2 3\n", "no triangles|point cloud"),
        ("mesh.xyz", b"0 0 0\n", "unsupported mesh format"),
    ],
)
def test_load_mesh_errors_are_one_line_and_name_the_file(tmp_path, name, content, match):
    p = tmp_path / name
    p.write_bytes(content)
    with pytest.raises(InputError, match=match) as exc:
        load_mesh(p)
    _one_line(exc, p)


def test_load_mesh_missing_file(tmp_path):
    p = tmp_path / "nope.ply"
    with pytest.raises(InputError, match="not found") as exc:
        load_mesh(p)
    _one_line(exc, p)


def test_mesh_diameter_exact_and_large_meshes():
    from scipy.spatial.distance import pdist

    rng = np.random.default_rng(3)
    small = rng.normal(size=(500, 3)) * [40, 20, 10]
    assert mesh_diameter(small) == pytest.approx(pdist(small).max())
    torus = trimesh.creation.torus(35, 12, 200, 60)  # > 3000 hull vertices: direction method
    assert mesh_diameter(torus.vertices) == pytest.approx(94.0, rel=1e-3)


def test_symmetry_groups_of_glyph_kappas_are_what_spec_says():
    # The manifest kappa is meaningful only through G(kappa): a sanity link to SPEC §1.
    assert len(symmetry_group(parse_kappa("2,2,2")).elements) == 4
    assert len(symmetry_group(parse_kappa("4,4,4")).elements) == 24
