"""Symmetry detection: the whole rotation group of a mesh, models_info.json in and out, the detect CLI.

The expected groups are stated by construction (a regular n-gon prism has D_n, a cube with a
bump on one face C_4 about that face's normal, ...), in the frame the shape is built in, and
conjugated by the random pose the test gives the mesh: they are not computed by the detector.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from sarr_viz import geometry
from sarr_viz.cli import main
from sarr_viz.errors import InputError
from sarr_viz.geometry import entry_for_mesh, platonic_solid, prism, pyramid, toothed_rim
from sarr_viz.geometry.detect import bop_tolerance, detect_symmetry, strict_tolerance
from sarr_viz.groups import named_group, parse_group, same_group
from sarr_viz.io.models_info import (
    merge_models_info,
    object_id_from_path,
    read_models_info,
    symmetry_from_entry,
    symmetry_from_models_info,
)

INF = math.inf


# --------------------------------------------------------------------------------------
# Test shapes: (builder, group spec in the build frame).  Bumps stand on face centres.


def _box(ext, centre=(0.0, 0.0, 0.0)):
    m = trimesh.creation.box(extents=ext)
    m.apply_translation(centre)
    return m


def _bumped_cube(faces):
    """A 60 mm cube with a 12 x 12 x 6 mm bump on the centre of each listed face (+-1, +-2, +-3 = +-x, +-y, +-z)."""
    parts = [_box([60, 60, 60])]
    for f in faces:
        c = np.zeros(3)
        c[abs(f) - 1] = np.sign(f) * 33.0
        ext = [12.0, 12.0, 12.0]
        ext[abs(f) - 1] = 6.0
        parts.append(_box(ext, c))
    return trimesh.util.concatenate(parts)


SHAPES = {
    "tetrahedron": (lambda: platonic_solid("tetrahedron", 45), "T"),
    "cube": (lambda: platonic_solid("cube", 45), "O"),
    "octahedron": (lambda: platonic_solid("octahedron", 45), "O"),
    "dodecahedron": (lambda: platonic_solid("dodecahedron", 45), "I"),
    "icosahedron": (lambda: platonic_solid("icosahedron", 45), "I"),
    "triangular prism": (lambda: prism(3, 35, 50), "D3"),
    "pentagonal prism": (lambda: prism(5, 35, 30), "D5"),
    "octagonal prism": (lambda: prism(8, 35, 40), "D8"),
    "triangular pyramid": (lambda: pyramid(3, 35, 60), "C3"),
    "square pyramid": (lambda: pyramid(4, 35, 50), "C4"),
    "hexagonal pyramid": (lambda: pyramid(6, 35, 40), "C6"),
    "gear, 7 teeth on top": (lambda: toothed_rim(7), "C7"),
    "gear, 5 teeth both sides": (lambda: toothed_rim(5, two_sided=True), "D5"),
    "gear, 12 teeth both sides": (lambda: toothed_rim(12, two_sided=True), "D12"),
    "box": (lambda: _box([80, 60, 40]), "D2"),
    "box with a boss on top": (lambda: geometry.build_asset("tless_II"), "C2"),
    "box with an off-centre lug": (lambda: geometry.build_asset("tless_I"), "C1"),
    "cube, bump on +z": (lambda: _bumped_cube([3]), "C4"),
    "cube, bumps on +-z": (lambda: _bumped_cube([3, -3]), "D4"),
    "cube, bumps on +x +y": (lambda: _bumped_cube([1, 2]), "C2@axis=1,1,0"),
    "cube, bumps on +x +y +z": (lambda: _bumped_cube([1, 2, 3]), "C3@axis=1,1,1"),
    "cube, bumps on all faces": (lambda: _bumped_cube([1, 2, 3, -1, -2, -3]), "O"),
    "cylinder": (lambda: geometry.build_asset("CYLINDER"), "Dinf"),
    "cone": (lambda: geometry.build_asset("CONE"), "Cinf"),
    "sphere": (lambda: geometry.build_asset("SPHERE"), "SO3"),
}
NOISE = 0.0004  # of the diameter, at most, per vertex: a fifth of the strict tolerance


def _posed(mesh, seed: int, noise: float):
    """The mesh subdivided (noisy case), each vertex moved by up to ``noise`` x diameter,
    then turned by a random rotation and moved off-centre: ``(mesh, R, t)``."""
    m = trimesh.Trimesh(np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces), process=False)
    rng = np.random.default_rng(seed)
    if noise:
        while len(m.faces) < 2000:
            m = m.subdivide()
        d = float(np.linalg.norm(m.bounds[1] - m.bounds[0]))
        dirs = rng.normal(size=m.vertices.shape)
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        m.vertices = m.vertices + dirs * rng.uniform(0, 1, (len(m.vertices), 1)) * noise * d
    R = Rotation.random(random_state=seed).as_matrix()
    t = rng.uniform(-30, 30, 3)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    m.apply_transform(T)
    return m, R, t


@pytest.mark.parametrize("noise", [0.0, NOISE], ids=["exact", "noisy"])
@pytest.mark.parametrize("name", list(SHAPES))
def test_full_group_of_posed_off_centre_shapes(name, noise):
    build, spec = SHAPES[name]
    shape = build()
    centre0 = geometry.surface_centroid(shape)
    seed = 7 + list(SHAPES).index(name) + (100 if noise else 0)
    mesh, R, t = _posed(shape, seed, noise)
    det = detect_symmetry(mesh)
    expected = parse_group(spec).conjugate(R)
    assert (det.group.type_name, det.group.order) == (expected.type_name, expected.order), name
    assert same_group(det.group, expected, tol=1e-2), name  # the same rotations, in the model frame
    assert det.problem is None
    if expected.order > 1:
        # Off-centre: the group is about the centroid, the offset is reported.
        assert det.off_centre
        assert np.allclose(det.centre_mm, R @ centre0 + t, atol=0.05)
        assert det.group_at_origin.order < det.group.order or det.group_at_origin.kind != det.group.kind


def test_full_group_agrees_with_its_models_info_annotation(tmp_path, capsys):
    """``detect --write-models-info`` writes the full group; ``detect --models-info`` reads it back."""
    mesh, R, _ = _posed(platonic_solid("icosahedron", 40), 3, NOISE)
    path = tmp_path / "obj_000004.ply"
    mesh.export(path)
    mi = tmp_path / "models_info.json"
    assert main(["detect", str(path), "--write-models-info", str(mi), "--json"]) == 0
    from_mesh = json.loads(capsys.readouterr().out)
    assert main(["detect", "--models-info", str(mi), "--json"]) == 0
    (from_file,) = json.loads(capsys.readouterr().out)["objects"]
    for key in ("type", "order"):
        assert from_mesh["group"][key] == from_file["group"][key]
    assert from_file["kappa"] == from_mesh["kappa"] and from_file["covers"] == from_mesh["covers"]
    (ann,) = symmetry_from_models_info(mi)
    assert ann.group.type_name == "I" and ann.group.order == 60
    assert same_group(ann.group, parse_group(from_mesh["group"]["spec"]), tol=1e-4)
    assert same_group(ann.group, named_group("I").conjugate(R), tol=1e-2)
    assert np.allclose(ann.centre_mm, from_mesh["centre_mm"], atol=1e-3)
    raw = json.loads(mi.read_text())["4"]
    assert len(raw["symmetries_discrete"]) == 59  # every element but the identity, BOP style
    # Written [R | t] map the mesh onto itself (BOP's own check, independent of the detector).
    v = np.asarray(mesh.vertices)
    for T in raw["symmetries_discrete"][::20]:
        T = np.asarray(T).reshape(4, 4)
        _, d, _ = mesh.nearest.on_surface(v @ T[:3, :3].T + T[:3, 3])
        assert d.max() < strict_tolerance(from_mesh["diameter_mm"])


def test_partial_kappa_is_never_presented_as_the_symmetry(capsys):
    """A tetrahedron with a 3-fold axis on z: today's per-axis answer 1,1,3 is 3 of its 12 turns."""
    tet = platonic_solid("tetrahedron", 45)
    up = Rotation.align_vectors([[0, 0, 1.0]], [[1, 1, 1.0]])[0].as_matrix()  # (1,1,1) -> z
    T = np.eye(4)
    T[:3, :3] = up
    tet.apply_transform(T)
    det = detect_symmetry(tet)
    assert det.group.type_name == "T" and det.kappa == (1.0, 1.0, 3.0)
    assert not det.kappa_exact and det.class_name is None and det.classes == []
    assert det.covers == "kappa 1,1,3 covers 3 of 12 turns of T"
    rec = det.to_dict()
    assert rec["group"]["type"] == "T" and rec["group"]["order"] == 12 and rec["kappa"] == [1, 1, 3]
    assert rec["class"] is None and rec["kappa_exact"] is False and rec["kappa_order"] == 3
    assert {a["fold"] for a in rec["group"]["axes"]} == {2, 3} and len(rec["group"]["axes"]) == 7
    text = det.summary()
    assert "covers 3 of 12 turns" in text and "not the object's symmetry class" in text
    # An icosahedron in the scipy frame: 2,2,2 is 4 of 60 turns; its class would be CUBOID's, but it is not one.
    ico = detect_symmetry(geometry.load_asset("ICOSAHEDRON"))
    assert ico.kappa == (2.0, 2.0, 2.0) and ico.covers == "kappa 2,2,2 covers 4 of 60 turns of I" and ico.class_name is None


def test_continuous_groups_report_order_inf(capsys):
    path = geometry.ASSETS_DIR / "itodd_IX.ply"
    assert main(["detect", str(path), "--json"]) == 0
    rec = json.loads(capsys.readouterr().out)
    assert rec["group"]["type"] == "Dinf" and rec["group"]["order"] == "inf"
    assert rec["kappa"] == [2, 2, "inf"] and rec["kappa_exact"] is True
    assert rec["class"] == "itodd:IX"
    assert rec["off_centre"] is False
    assert any(c["fold"] == "inf" and c["symmetric"] for c in rec["candidates"] if c["axis"] == "z")


def test_off_centre_mesh_is_reported_with_its_offset():
    m = geometry.build_asset("tless_II")
    m.apply_translation([7.0, -3.0, 2.0])
    det = detect_symmetry(m)
    assert det.off_centre
    assert det.kappa == (1.0, 1.0, 2.0) and det.group.type_name == "C2"
    assert det.kappa_at_origin == (1.0, 1.0, 1.0) and det.group_at_origin.order == 1
    assert np.allclose(det.centre_mm, [7.0, -3.0, 2.0], atol=1e-6)
    assert "off-centre" in det.summary()
    # models_info entry: t = c - R c, so the turn about the true axis maps the model onto itself
    e = entry_for_mesh(m, det.group, centre=det.centre_mm)
    T = np.asarray(e["symmetries_discrete"][0]).reshape(4, 4)
    v = np.asarray(m.vertices)
    moved = v @ T[:3, :3].T + T[:3, 3]
    from scipy.spatial import cKDTree

    assert cKDTree(v).query(moved)[0].max() < 1e-6
    back = symmetry_from_entry(1, e)
    assert back.kappa == (1.0, 1.0, 2.0) and any("off-centre" in n for n in back.notes)
    # One centre only: about the origin nothing, about the centroid the C2 (not called off-centre).
    assert detect_symmetry(m, centre="origin").group.order == 1
    only = detect_symmetry(m, centre="centroid")
    assert only.group.type_name == "C2" and not only.off_centre and np.allclose(only.centre_mm, [7.0, -3.0, 2.0], atol=1e-6)
    assert np.allclose(back.centre_mm[:2], [7.0, -3.0], atol=1e-6)  # a point of the fixed z line


def test_shift_along_the_only_axis_is_not_off_centre():
    m = geometry.build_asset("itodd_IV")
    m.apply_translation([0.0, 0.0, 25.0])  # still on the z axis: symmetric about the origin
    det = detect_symmetry(m)
    assert det.kappa == (1.0, 1.0, 5.0) and not det.off_centre
    assert np.allclose(det.centre_mm, 0.0)


def test_near_miss_turns_do_not_count_every_turn_must_pass():
    # 24 turns of 15 deg on a 23-tooth rim miss by only 0.65 deg (about 0.5 mm at the teeth):
    # with a loose 1 mm tolerance the single turn passes, but the 24-fold group does not.
    det = detect_symmetry(geometry.load_asset("itodd_VII"), tol_mm=1.0)
    assert det.kappa == (1.0, 1.0, 23.0) and det.group.type_name == "C23"
    row24 = next(c for c in det.candidates if c["axis"] == "z" and c["fold"] == 24)
    assert not row24["symmetric"]


def test_strict_versus_bop_rule_on_a_small_detail():
    # BOP's rule compares vertices with vertices: give the body dense vertices, as scans have.
    body = trimesh.creation.box(extents=[80, 60, 40]).subdivide_to_size(max_edge=4.0)
    bump = trimesh.creation.box(extents=[4, 4, 3])
    bump.apply_translation([20, 10, 21.5])  # a 3 mm bump: below BOP's 15 mm, far above 0.2 %
    m = trimesh.util.concatenate([body, bump])
    m.apply_translation(-geometry.surface_centroid(m))
    strict = detect_symmetry(m)
    bop = detect_symmetry(m, rule="bop")
    assert strict.group.type_name == "C1" and strict.kappa == (1.0, 1.0, 1.0) and strict.problem is None
    # BOP's 15 mm rule hides the bump (and is loose enough to accept more turns still)
    assert all(b >= 2 for b in bop.kappa)
    assert bop.metric == "vertex" and bop.tolerance_mm == pytest.approx(bop_tolerance(bop.diameter_mm)) == 15.0
    # a tolerance between bump and faceting: exactly the cuboid's group, and consistent
    mid = detect_symmetry(m, tol_mm=5.0)
    assert mid.group.type_name == "D2" and mid.kappa == (2.0, 2.0, 2.0) and mid.problem is None


def test_loose_tolerance_inconsistency_is_reported():
    # With 15 mm an 80 x 60 x 40 box passes 10-fold turns about x, but they do not combine
    # with the other turns the tolerance accepts: the report says so, and the group is one
    # the mesh really passes (every element checked), not the closure of everything.
    m = trimesh.creation.box(extents=[80, 60, 40]).subdivide_to_size(max_edge=4.0)
    det = detect_symmetry(m, rule="bop")
    assert det.kappa[0] > 2
    assert det.problem and "too loose" in det.problem
    assert det.to_dict()["consistent"] is False
    from sarr_viz.geometry.surface import MeshSurface

    surf = MeshSurface(m, det.centre_mm)
    assert max(surf.distance(g, surf.all, "vertex", det.tolerance_mm) for g in det.group.elements) <= det.tolerance_mm


def test_max_fold_and_tolerance_validation():
    m = geometry.load_asset("itodd_VI")
    assert detect_symmetry(m, max_fold=12).kappa == (1.0, 1.0, 9.0)  # 18 not tested: best order <= 12 is 9
    for bad in ({"tol_mm": -1}, {"tol_mm": float("nan")}, {"max_fold": 1}, {"max_fold": 100000}, {"rule": "loose"}):
        with pytest.raises(InputError):
            detect_symmetry(m, **bad)


def test_detect_cli_human_output_and_errors(tmp_path, capsys):
    assert main(["detect", str(geometry.ASSETS_DIR / "tless_III.ply")]) == 0
    out = capsys.readouterr().out
    assert "kappa: 1,1,4" in out and "tless:III" in out and "group: C4 (order 4)" in out
    assert main(["detect", str(tmp_path / "missing.ply")]) == 2
    err = capsys.readouterr().err
    assert "missing.ply" in err and len(err.strip().splitlines()) == 1


def test_write_models_info_creates_and_merges(tmp_path, capsys):
    mi = tmp_path / "models_info.json"
    a = tmp_path / "obj_000012.ply"
    a.write_bytes((geometry.ASSETS_DIR / "itodd_IX.ply").read_bytes())
    b = tmp_path / "obj_000003.ply"
    b.write_bytes((geometry.ASSETS_DIR / "itodd_II.ply").read_bytes())
    assert main(["detect", str(a), "--write-models-info", str(mi)]) == 0
    assert main(["detect", str(b), "--write-models-info", str(mi)]) == 0
    assert main(["detect", str(b), "--write-models-info", str(mi)]) == 0  # replaces, keeps the other
    capsys.readouterr()
    raw = json.loads(mi.read_text())
    assert sorted(raw) == ["12", "3"]
    e12 = raw["12"]
    assert set(e12) >= {"diameter", "min_x", "min_y", "min_z", "size_x", "size_y", "size_z"}
    assert e12["symmetries_continuous"] == [{"axis": [0.0, 0.0, 1.0], "offset": [0.0, 0.0, 0.0]}]
    assert len(e12["symmetries_discrete"]) == 1 and len(e12["symmetries_discrete"][0]) == 16
    assert len(raw["3"]["symmetries_discrete"]) == 3  # 2,2,2: three 180-degree flips
    # BOP layout: one object per line, numeric key order
    lines = mi.read_text().splitlines()
    assert lines[0] == "{" and lines[1].startswith('  "3": ') and lines[2].startswith('  "12": ')
    assert main(["detect", "--models-info", str(mi), "--json"]) == 0
    recs = {r["obj_id"]: r for r in json.loads(capsys.readouterr().out)["objects"]}
    assert recs[12]["kappa"] == [2, 2, "inf"] and recs[12]["group"]["type"] == "Dinf" and recs[12]["group"]["order"] == "inf"
    assert recs[3]["kappa"] == [2, 2, 2] and recs[3]["group"]["type"] == "D2" and recs[3]["class"] == "itodd:II"
    assert main(["detect", "--models-info", str(mi)]) == 0
    out = capsys.readouterr().out
    assert "obj   3: group D2 (order 4)" in out and "kappa 2,2,2  class: itodd:II" in out


def test_write_models_info_needs_an_object_id(tmp_path, capsys):
    assert main(["detect", str(geometry.ASSETS_DIR / "CUBE.ply"), "--write-models-info", str(tmp_path / "m.json")]) == 2
    assert "--obj-id" in capsys.readouterr().err
    assert not (tmp_path / "m.json").exists()
    assert object_id_from_path("models/obj_000027.ply") == 27


def _T(R, t=(0, 0, 0), decimals=6):
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return np.round(T, decimals).ravel().tolist()


def test_group_and_kappa_from_bop_annotations():
    rz = lambda a: Rotation.from_euler("z", a, degrees=True).as_matrix()  # noqa: E731
    rx = lambda a: Rotation.from_euler("x", a, degrees=True).as_matrix()  # noqa: E731
    # T-LESS-style: a 180-degree turn about z
    r = symmetry_from_entry(5, {"diameter": 1, "symmetries_discrete": [_T(rz(180))]})
    assert r.group.type_name == "C2" and r.kappa == (1, 1, 2) and r.view.exact
    # only the generator listed: closure gives the 4-fold group, with a note
    r = symmetry_from_entry(27, {"diameter": 1, "symmetries_discrete": [_T(rz(90))]})
    assert r.group.type_name == "C4" and r.kappa == (1, 1, 4) and r.classes == ["tless:III"] and r.notes
    # continuous z with the x flip
    r = symmetry_from_entry(12, {"diameter": 1, "symmetries_continuous": [{"axis": [0, 0, 1], "offset": [0, 0, 0]}], "symmetries_discrete": [_T(rx(180))]})
    assert r.group.type_name == "Dinf" and r.kappa == (2, 2, INF) and r.view.exact
    # a diagonal continuous axis: Cinf, whose largest kappa subgroup is trivial, and it says so
    r = symmetry_from_entry(9, {"diameter": 1, "symmetries_continuous": [{"axis": [1, 1, 0], "offset": [0, 0, 0]}]})
    assert r.group.type_name == "Cinf" and r.kappa == (1, 1, 1) and not r.view.exact and r.classes == []
    assert r.view.covers == "kappa 1,1,1 covers 1 of inf turns of Cinf"
    d3 = Rotation.from_rotvec(np.ones(3) / math.sqrt(3) * 2 * math.pi / 3).as_matrix()
    r = symmetry_from_entry(8, {"diameter": 1, "symmetries_discrete": [_T(d3)]})
    assert r.group.type_name == "C3" and r.view.covers == "kappa 1,1,1 covers 1 of 3 turns of C3"
    # a reflection is not a rotation: one line naming the object and the field
    with pytest.raises(InputError, match=r"object 7: symmetries_discrete\[0\] is not a rotation"):
        symmetry_from_entry(7, {"diameter": 1, "symmetries_discrete": [_T(np.diag([1.0, 1.0, -1.0]))]})
    # no annotation: no symmetry
    r = symmetry_from_entry(1, {"diameter": 1})
    assert r.group.type_name == "C1" and r.kappa == (1, 1, 1) and r.view.exact


def test_few_decimal_annotations_still_identify_the_group():
    """BOP files print a few decimals: the cube group written with 4 decimals is still O (it was
    'no frame maps O onto them' before the groups fix)."""
    octa = named_group("O", frame=[0.3, 0.2, 0.1])
    entry = {"diameter": 1, "symmetries_discrete": [_T(g, decimals=4) for g in octa.elements[1:]]}
    r = symmetry_from_entry(1, entry)
    assert r.group.type_name == "O" and r.group.order == 24
    assert same_group(r.group, octa, tol=1e-3)


def test_every_shipped_group_round_trips_through_models_info(tmp_path):
    for name in geometry.asset_names():
        group = geometry.asset_group(name)
        merge_models_info(tmp_path / "mi.json", 1, entry_for_mesh(geometry.load_asset(name), group))
        (res,) = symmetry_from_models_info(tmp_path / "mi.json")
        assert same_group(res.group, group, tol=1e-6), name
        assert res.kappa == group.kappa_subgroup(), name
    info = read_models_info(tmp_path / "mi.json")
    assert list(info) == [1]
    with pytest.raises(InputError, match="no object 5"):
        symmetry_from_models_info(tmp_path / "mi.json", [5])


def test_mesh_mode_fit_judged_by_geometry():
    from sarr_viz.analysis import check

    mesh = geometry.load_asset("tless_II")
    good = check("II", "T", mesh=mesh)
    assert good.mesh_report["fits"] and good.ok
    too_much = check("III", "T", mesh=mesh)  # claims 90-degree turns the mesh lacks
    assert not too_much.holds["P1_mesh"] and too_much.mesh_report["p1_max_mm"] > 5 and not too_much.ok
    too_little = check("I", "T", mesh=mesh)  # misses the mesh's 180-degree turn
    assert not too_little.holds["P2_mesh"] and too_little.mesh_report["p2_violations"] > 0
    assert too_much.mesh_p1_mm.shape == (len(too_much.grid),)
