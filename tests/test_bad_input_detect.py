"""Bad input to ``sarr-viz detect`` and ``sarr-viz primitives``, as a new user types it (issue 13, 24).

Each case runs ``sarr_viz.cli.main`` in-process and must end in exit code 2 with exactly one
stderr line that names the bad value, no traceback, and nothing written; the first case of
each subcommand also runs as a real process (``sys.executable -m sarr_viz ...``).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from .conftest import assert_one_line_error, first_per_command, run_cli, run_cli_process

REPO = Path(__file__).resolve().parents[1]
CUBE = REPO / "assets" / "primitives" / "CUBE.ply"

GOOD_ENTRY = {"diameter": 10.0, "min_x": 0, "min_y": 0, "min_z": 0, "size_x": 1, "size_y": 1, "size_z": 1}

# name: (files to create {name: content}, argv with {d} for the temp folder, text the line must contain)
CASES = {
    "continuous symmetry given as an object": (
        {"mi.json": {"1": {**GOOD_ENTRY, "symmetries_continuous": {"axis": [0, 0, 1], "offset": [0, 0, 0]}}}},
        ["detect", "--models-info", "{d}/mi.json"], "symmetries_continuous must be a list"),
    "NaN continuous axis": (
        {"mi.json": '{"1": {"diameter": 10, "symmetries_continuous": [{"axis": [0, 0, NaN], "offset": [0, 0, 0]}]}}'},
        ["detect", "--models-info", "{d}/mi.json"], "symmetries_continuous[0].axis [0.0, 0.0, nan]"),
    "infinite discrete entry": (
        {"mi.json": '{"1": {"diameter": 10, "symmetries_discrete": [[1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,Infinity]]}}'},
        ["detect", "--models-info", "{d}/mi.json"], "symmetries_discrete[0] has a non-finite entry"),
    "infinite offset": (
        {"mi.json": '{"1": {"diameter": 10, "symmetries_continuous": [{"axis": [0, 0, 1], "offset": [0, 0, Infinity]}]}}'},
        ["detect", "--models-info", "{d}/mi.json"], "offset [0.0, 0.0, inf] is not finite"),
    "discrete matrix of 15 numbers": (
        {"mi.json": {"1": {**GOOD_ENTRY, "symmetries_discrete": [[1] * 15]}}},
        ["detect", "--models-info", "{d}/mi.json"], "symmetries_discrete[0] is not 16 numbers"),
    "a reflection as a symmetry": (
        {"mi.json": {"1": {**GOOD_ENTRY, "symmetries_discrete": [[1, 0, 0, 0, 0, 1, 0, 0, 0, 0, -1, 0, 0, 0, 0, 1]]}}},
        ["detect", "--models-info", "{d}/mi.json"], "symmetries_discrete[0] is not a rotation"),
    "object id that is not a number": (
        {"mi.json": {"one": GOOD_ENTRY}}, ["detect", "--models-info", "{d}/mi.json"], "key 'one' is not an integer"),
    "models_info that is not JSON": (
        {"mi.json": "not json"}, ["detect", "--models-info", "{d}/mi.json"], "mi.json:1: not valid JSON"),
    "models_info missing": ({}, ["detect", "--models-info", "{d}/nope.json"], "nope.json: no such file"),
    "object not in models_info": (
        {"mi.json": {"1": GOOD_ENTRY}}, ["detect", "--models-info", "{d}/mi.json", "--obj-id", "7"], "no object 7"),
    "negative --obj-id": ({"mi.json": {"1": GOOD_ENTRY}}, ["detect", "--models-info", "{d}/mi.json", "--obj-id", "-1"], "-1"),
    "negative --obj-id when writing": (
        {}, ["detect", str(CUBE), "--write-models-info", "{d}/out.json", "--obj-id", "-1"], "--obj-id must be a non-negative"),
    "--max-fold far too large": ({}, ["detect", str(CUBE), "--max-fold", "100000"], "--max-fold must be between 2 and 360, got 100000"),
    "--max-fold 1": ({}, ["detect", str(CUBE), "--max-fold", "1"], "got 1"),
    "negative tolerance": ({}, ["detect", str(CUBE), "--tol-mm", "-1"], "got -1.0"),
    "NaN tolerance": ({}, ["detect", str(CUBE), "--tol-mm", "nan"], "got nan"),
    "infinite tolerance": ({}, ["detect", str(CUBE), "--tol-mm", "inf"], "got inf"),
    "zero scale": ({}, ["detect", str(CUBE), "--scale", "0"], "got 0.0"),
    "huge scale": ({}, ["detect", str(CUBE), "--scale", "1e300"], "scale 1e+300 puts vertices"),  # issue 24.6: ValueError
    "scale not a number": ({}, ["detect", str(CUBE), "--scale", "big"], "argument --scale: invalid float value: 'big'"),
    "mesh missing": ({}, ["detect", "{d}/missing.ply"], "missing.ply: mesh file not found"),
    "mesh is a folder": ({}, ["detect", "{d}"], "is a folder"),
    "mesh that is not a mesh": ({"junk.ply": "this is not a ply file"}, ["detect", "{d}/junk.ply"], "junk.ply"),
    "no mesh and no models_info": ({}, ["detect"], "give a MESH file"),
    "models_info output in a missing folder": (
        {}, ["detect", str(CUBE), "--write-models-info", "{d}/nodir/m.json", "--obj-id", "1"], "folder {d}/nodir does not exist"),
    "models_info output onto a folder": ({"sub/keep.txt": "x"}, ["detect", str(CUBE), "--write-models-info", "{d}/sub", "--obj-id", "1"], "is a folder"),
    "models_info output onto a broken file": (
        {"mi.json": "not json"}, ["detect", str(CUBE), "--write-models-info", "{d}/mi.json", "--obj-id", "1"], "mi.json:1: not valid JSON"),
    "models_info output with a bad annotation": (
        {"mi.json": {"3": {**GOOD_ENTRY, "symmetries_continuous": {"axis": [0, 0, 1]}}}},
        ["detect", str(CUBE), "--write-models-info", "{d}/mi.json", "--obj-id", "1"], "object 3: symmetries_continuous"),
    "no object id for --write-models-info": (
        {}, ["detect", str(CUBE), "--write-models-info", "{d}/m.json"], "pass --obj-id"),
    "unknown asset": ({}, ["primitives", "--out", "{d}/assets", "--name", "NOPE"], "unknown asset 'NOPE'"),
    "unknown asset in --list": ({}, ["primitives", "--list", "--name", "NOPE"], "unknown asset 'NOPE'"),
    "a manifest that is not ours in --out": (  # issue 24.2: it is merged into, so it must be a manifest
        {"a/manifest.json": {"x": 1}}, ["primitives", "--out", "{d}/a", "--name", "CUBE"], "not a sarr-viz assets manifest"),
    "assets folder that is a file": ({"f.txt": "x"}, ["primitives", "--out", "{d}/f.txt", "--name", "CUBE"], "f.txt: is a file"),
}


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _prepare(case: str, tmp_path: Path) -> tuple[list[str], str]:
    files, argv, needle = CASES[case]
    for name, content in files.items():
        p = tmp_path / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(content if isinstance(content, str) else json.dumps(content))
    return [a.replace("{d}", str(tmp_path)) for a in argv], needle.replace("{d}", str(tmp_path))


@pytest.mark.parametrize("case", list(CASES))
def test_bad_input_ends_in_one_line_exit_2_and_writes_nothing(case, tmp_path, capsys, monkeypatch):
    args, needle = _prepare(case, tmp_path)
    monkeypatch.chdir(tmp_path)
    before = _snapshot(tmp_path)
    code, _, err = run_cli(args, capsys)
    assert_one_line_error(code, err, args[0], needle)
    assert _snapshot(tmp_path) == before, case  # nothing written, nothing changed


@pytest.mark.parametrize("case", first_per_command([(k, v[1]) for k, v in CASES.items()]))
def test_bad_input_as_a_process(case, tmp_path):
    args, needle = _prepare(case, tmp_path)
    before = _snapshot(tmp_path)
    code, _, err = run_cli_process(args, tmp_path, timeout=120)
    assert_one_line_error(code, err, args[0], needle)
    assert _snapshot(tmp_path) == before, case


def test_detect_help_shows_percent_once(capsys):
    code, out, _ = run_cli(["detect", "--help"], capsys)
    assert code == 0
    assert "0.2%" in out.replace("\n", " ") and "%%" not in out


def test_one_asset_into_a_full_folder_keeps_every_manifest_record(tmp_path, capsys):
    """Issue 24.2: ``primitives --name CUBE`` into the shipped folder (its default --out) used to
    leave a manifest of that one asset; the manifest now keeps all, byte-identical."""
    shipped = (REPO / "assets" / "primitives" / "manifest.json").read_bytes()
    (tmp_path / "manifest.json").write_bytes(shipped)
    code, out, err = run_cli(["primitives", "--out", str(tmp_path), "--name", "CUBE"], capsys)
    assert code == 0, err
    assert (tmp_path / "manifest.json").read_bytes() == shipped
    assert (tmp_path / "CUBE.ply").read_bytes() == (REPO / "assets" / "primitives" / "CUBE.ply").read_bytes()
    assert len(json.loads(shipped)["assets"]) > 20  # all of them, not one
