"""Symmetry detection, models_info.json in and out, and the detect CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import trimesh

from sarr_viz import geometry
from sarr_viz.cli import main
from sarr_viz.errors import InputError
from sarr_viz.geometry.detect import bop_tolerance, detect_symmetry, strict_tolerance
from sarr_viz.io.models_info import (
    entry_for_mesh,
    kappa_from_entry,
    kappa_from_models_info,
    merge_models_info,
    object_id_from_path,
    read_models_info,
)

INF = math.inf


def _kappa(info_kappa):
    return tuple(INF if k == "inf" else float(k) for k in info_kappa)


@pytest.mark.parametrize("name", geometry.asset_names())
def test_detected_kappa_of_every_shipped_asset_equals_its_manifest(name):
    det = detect_symmetry(geometry.load_asset(name))
    assert det.kappa == _kappa(geometry.asset_info(name)["kappa"])
    assert not det.off_centre
    assert det.tolerance_mm == pytest.approx(strict_tolerance(det.diameter_mm))


def test_off_centre_mesh_is_reported_with_its_offset():
    m = geometry.build_asset("tless_II")
    m.apply_translation([7.0, -3.0, 2.0])
    det = detect_symmetry(m)
    assert det.off_centre
    assert det.kappa == (1.0, 1.0, 2.0)
    assert det.kappa_at_origin == (1.0, 1.0, 1.0)
    assert np.allclose(det.centre_mm, [7.0, -3.0, 2.0], atol=1e-6)
    assert "off-centre" in det.summary()
    # models_info entry: t = c - R c, so the turn about the true axis maps the model onto itself
    e = entry_for_mesh(m, det.kappa, centre=det.centre_mm)
    T = np.asarray(e["symmetries_discrete"][0]).reshape(4, 4)
    v = np.asarray(m.vertices)
    moved = v @ T[:3, :3].T + T[:3, 3]
    from scipy.spatial import cKDTree

    assert cKDTree(v).query(moved)[0].max() < 1e-6
    back = kappa_from_entry(1, e)
    assert back.kappa == (1.0, 1.0, 2.0) and any("off-centre" in n for n in back.notes)


def test_shift_along_the_only_axis_is_not_off_centre():
    m = geometry.build_asset("itodd_IV")
    m.apply_translation([0.0, 0.0, 25.0])  # still on the z axis: symmetric about the origin
    det = detect_symmetry(m)
    assert det.kappa == (1.0, 1.0, 5.0) and not det.off_centre


def test_near_miss_turns_do_not_count_every_turn_must_pass():
    # 24 turns of 15 deg on a 23-tooth rim miss by only 0.65 deg (about 0.5 mm at the teeth):
    # with a loose 1 mm tolerance the single turn passes, but the 24-fold group does not.
    det = detect_symmetry(geometry.load_asset("itodd_VII"), tol_mm=1.0)
    assert det.kappa == (1.0, 1.0, 23.0)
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
    assert strict.kappa == (1.0, 1.0, 1.0) and strict.problem is None
    # BOP's 15 mm rule hides the bump (and is loose enough to accept more turns still)
    assert all(b >= 2 for b in bop.kappa)
    assert bop.metric == "vertex" and bop.tolerance_mm == pytest.approx(bop_tolerance(bop.diameter_mm)) == 15.0
    # a tolerance between bump and faceting: exactly the cuboid's group, and consistent
    mid = detect_symmetry(m, tol_mm=5.0)
    assert mid.kappa == (2.0, 2.0, 2.0) and mid.problem is None


def test_loose_tolerance_inconsistency_is_reported():
    # With 15 mm an 80 x 60 x 40 box passes 10-fold turns about x, but products with the
    # other axes' turns do not map it onto itself: the report says so.
    m = trimesh.creation.box(extents=[80, 60, 40]).subdivide_to_size(max_edge=4.0)
    det = detect_symmetry(m, rule="bop")
    assert det.kappa[0] > 2
    assert det.problem and "too loose" in det.problem
    assert det.to_dict()["consistent"] is False


def test_max_fold_and_tolerance_validation():
    m = geometry.load_asset("itodd_VI")
    assert detect_symmetry(m, max_fold=12).kappa == (1.0, 1.0, 9.0)  # 18 not tested: best order <= 12 is 9
    with pytest.raises(InputError):
        detect_symmetry(m, tol_mm=-1)
    with pytest.raises(InputError):
        detect_symmetry(m, max_fold=1)


def test_detect_cli_json(capsys):
    path = geometry.ASSETS_DIR / "itodd_IX.ply"
    assert main(["detect", str(path), "--json"]) == 0
    rec = json.loads(capsys.readouterr().out)
    assert rec["kappa"] == [2, 2, "inf"]
    assert rec["class"] == "itodd:IX"
    assert rec["off_centre"] is False
    assert any(c["fold"] == "inf" and c["symmetric"] for c in rec["candidates"] if c["axis"] == "z")


def test_detect_cli_human_output_and_errors(tmp_path, capsys):
    assert main(["detect", str(geometry.ASSETS_DIR / "tless_III.ply")]) == 0
    out = capsys.readouterr().out
    assert "kappa: 1,1,4" in out and "tless:III" in out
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
    assert recs[12]["kappa"] == [2, 2, "inf"] and recs[3]["kappa"] == [2, 2, 2]


def test_write_models_info_needs_an_object_id(tmp_path, capsys):
    assert main(["detect", str(geometry.ASSETS_DIR / "CUBE.ply"), "--write-models-info", str(tmp_path / "m.json")]) == 2
    assert "--obj-id" in capsys.readouterr().err
    assert object_id_from_path("models/obj_000027.ply") == 27


def _T(R, t=(0, 0, 0)):
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return np.round(T, 6).ravel().tolist()


def test_kappa_from_bop_annotations():
    from scipy.spatial.transform import Rotation

    rz = lambda a: Rotation.from_euler("z", a, degrees=True).as_matrix()  # noqa: E731
    rx = lambda a: Rotation.from_euler("x", a, degrees=True).as_matrix()  # noqa: E731
    # T-LESS-style: a 180-degree turn about z
    assert kappa_from_entry(5, {"diameter": 1, "symmetries_discrete": [_T(rz(180))]}).kappa == (1, 1, 2)
    # only the generator listed: closure gives the 4-fold group, with a note
    r = kappa_from_entry(27, {"diameter": 1, "symmetries_discrete": [_T(rz(90))]})
    assert r.kappa == (1, 1, 4) and r.classes == ["tless:III"] and r.notes
    # continuous z with the x flip
    r = kappa_from_entry(12, {"diameter": 1, "symmetries_continuous": [{"axis": [0, 0, 1], "offset": [0, 0, 0]}], "symmetries_discrete": [_T(rx(180))]})
    assert r.kappa == (2, 2, INF)
    # a diagonal axis: not a kappa group, and says why
    r = kappa_from_entry(9, {"diameter": 1, "symmetries_continuous": [{"axis": [1, 1, 0], "offset": [0, 0, 0]}]})
    assert r.kappa is None and "not one of the object's x, y, z axes" in r.why
    d3 = Rotation.from_rotvec(np.ones(3) / math.sqrt(3) * 2 * math.pi / 3).as_matrix()
    r = kappa_from_entry(8, {"diameter": 1, "symmetries_discrete": [_T(d3)]})
    assert r.kappa is None and "120-degree" in r.why
    # a reflection is not a rotation
    r = kappa_from_entry(7, {"diameter": 1, "symmetries_discrete": [_T(np.diag([1.0, 1.0, -1.0]))]})
    assert r.kappa is None and "reflection" in r.why
    # no annotation: no symmetry
    assert kappa_from_entry(1, {"diameter": 1}).kappa == (1, 1, 1)


def test_every_shipped_kappa_round_trips_through_models_info(tmp_path):
    for name in geometry.asset_names():
        kappa = _kappa(geometry.asset_info(name)["kappa"])
        merge_models_info(tmp_path / "mi.json", 1, entry_for_mesh(geometry.load_asset(name), kappa))
        (res,) = kappa_from_models_info(tmp_path / "mi.json")
        assert res.kappa == kappa, name
    info = read_models_info(tmp_path / "mi.json")
    assert list(info) == [1]
    with pytest.raises(InputError, match="no object 5"):
        kappa_from_models_info(tmp_path / "mi.json", [5])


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
