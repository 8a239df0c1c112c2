"""Meshes in metres or centimetres (robotics meshes, URDF) are detected as their millimetre originals.

Every shipped asset (mm) is written scaled to metres; ``detect --units m`` and the automatic
guess (with its one-line warning) must give the manifest group, and BOP's rule must not call
them SO3 (a 1 m cube read as 1.7 mm used to be swallowed by the 15 mm floor).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from sarr_viz import geometry
from sarr_viz.cli import main
from sarr_viz.errors import InputError
from sarr_viz.geometry.mesh import mesh_diameter, mesh_units, to_mm

MANIFEST = {a["name"]: a for a in json.loads((geometry.ASSETS_DIR / "manifest.json").read_text())["assets"]}


def _in_metres(name: str, folder) -> str:
    m = geometry.load_asset(name)
    m.apply_scale(0.001)
    path = folder / f"{name}_m.ply"
    m.export(path)
    return str(path)


def _detect(capsys, *args: str) -> tuple[dict, str]:
    capsys.readouterr()
    assert main(["detect", *args, "--json"]) == 0
    out = capsys.readouterr()
    return json.loads(out.out), out.err


@pytest.mark.parametrize("name", list(MANIFEST))
def test_metre_copies_of_every_asset_get_the_millimetre_group(name, tmp_path, capsys):
    path = _in_metres(name, tmp_path)
    expected = (MANIFEST[name]["group"]["type"], MANIFEST[name]["group"]["order"])
    given, err = _detect(capsys, path, "--units", "m")
    assert (given["group"]["type"], given["group"]["order"]) == expected
    assert given["units"] == {"input": "m", "to_mm": 1000.0, "guessed": False, "warning": None} and err == ""
    guessed, err = _detect(capsys, path)
    assert (guessed["group"]["type"], guessed["group"]["order"]) == expected
    assert guessed["units"]["guessed"] and guessed["units"]["input"] == "m"
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "read as metres" in lines[0] and path in lines[0]
    assert abs(guessed["diameter_mm"] - given["diameter_mm"]) < 1e-6 * given["diameter_mm"]
    bop, _ = _detect(capsys, path, "--bop-rule")
    assert (bop["group"]["type"] == "SO3") == (name == "SPHERE")


def test_units_in_the_report_and_models_info_in_mm(tmp_path, capsys):
    path = _in_metres("CUBOID", tmp_path)
    capsys.readouterr()
    assert main(["detect", path, "--units", "m"]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert "input in m, x 1000 to mm" in first and "every distance below in mm" in first
    info = tmp_path / "models_info.json"
    assert main(["detect", path, "--write-models-info", str(info), "--obj-id", "3", "--json"]) == 0
    entry = json.loads(info.read_text())["3"]
    assert abs(entry["diameter"] - float(np.linalg.norm([80, 60, 40]))) < 1e-3  # mm, not m
    assert abs(entry["size_x"] - 80.0) < 1e-4  # the PLY stores float32


def test_explicit_unit_is_kept_with_a_warning_when_implausible(tmp_path, capsys):
    path = _in_metres("CUBE", tmp_path)
    rec, err = _detect(capsys, path, "--units", "mm")
    assert rec["units"]["input"] == "mm" and not rec["units"]["guessed"]
    assert rec["diameter_mm"] < 1.0 and "implausible" in err and len(err.strip().splitlines()) == 1
    choice = mesh_units(np.array([[0.0, 0, 0], [0.02, 0, 0]]))  # 2 cm read as mm: 0.02 mm -> metres (20 mm)
    assert choice.unit == "m" and choice.to_mm == 1000.0
    assert mesh_units(np.array([[0.0, 0, 0], [100.0, 0, 0]])).warning is None
    with pytest.raises(InputError, match="unknown unit 'inch'"):
        mesh_units(np.zeros((2, 3)), "inch")
    m, c = to_mm(geometry.load_asset("CUBE"), "cm")
    assert c.to_mm == 10.0 and abs(mesh_diameter(np.asarray(m.vertices)) - 10 * 60 * 3**0.5) < 1e-6


def test_explorer_upload_reads_a_metre_mesh_in_mm(tmp_path):
    from sarr_viz.app.files import load_uploaded_mesh

    up = load_uploaded_mesh("cube_m.ply", open(_in_metres("CUBE", tmp_path), "rb").read())
    assert up.units.guessed and up.units.unit == "m" and "upload cube_m.ply" in up.units.warning
    assert abs(mesh_diameter(np.asarray(up.mesh.vertices)) - 60 * 3**0.5) < 1e-4  # float32 PLY
