"""Bad input to ``sarr-viz detect`` and ``sarr-viz primitives``, as a new user types it (issue 13).

Each case runs the real command (``sys.executable -m sarr_viz ...``) and must end in exit code
2 with exactly one stderr line that names the bad value, no traceback, and nothing written.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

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
    "assets folder that is a file": ({"f.txt": "x"}, ["primitives", "--out", "{d}/f.txt", "--name", "CUBE"], "f.txt: is a file"),
}


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_input_ends_in_one_line_exit_2_and_writes_nothing(case, tmp_path):
    files, argv, needle = CASES[case]
    for name, content in files.items():
        p = tmp_path / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(content if isinstance(content, str) else json.dumps(content))
    before = _snapshot(tmp_path)
    args = [a.replace("{d}", str(tmp_path)) for a in argv]
    env = {**os.environ, "PYTHONPATH": str(REPO), "PYOPENGL_PLATFORM": "egl", "MPLBACKEND": "Agg"}
    proc = subprocess.run([sys.executable, "-m", "sarr_viz", *args], capture_output=True, text=True, cwd=tmp_path, env=env, timeout=120)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, (case, proc.returncode, proc.stderr[-2000:])
    assert "Traceback" not in proc.stderr
    assert len(lines) == 1, (case, lines)
    assert needle.replace("{d}", str(tmp_path)) in lines[0], (case, lines[0])
    assert _snapshot(tmp_path) == before, case  # nothing written, nothing changed


def test_detect_help_shows_percent_once():
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    out = subprocess.run([sys.executable, "-m", "sarr_viz", "detect", "--help"], capture_output=True, text=True, env=env, timeout=120).stdout
    assert "0.2%" in out.replace("\n", " ") and "%%" not in out
