"""``detect --sweep``: the group as a function of the tolerance, with its thresholds in mm.

A 32-segment UV sphere is D32 (its rings and meridians) at tight tolerances and SO3 once the
tolerance passes its faceting error; the threshold is the measured deviation of the turn that
breaks there, so below it the group is smaller and the deviation exceeds the tolerance.
"""

from __future__ import annotations

import json

import trimesh

from sarr_viz.cli import main
from sarr_viz.geometry.surface import MeshSurface


def test_uv_sphere_is_d32_up_to_its_faceting_and_so3_above(tmp_path, capsys):
    path = tmp_path / "uv_sphere.ply"
    trimesh.creation.uv_sphere(radius=40.0, count=[32, 16]).export(path)
    capsys.readouterr()
    assert main(["detect", str(path), "--sweep", "--json"]) == 0
    steps = json.loads(capsys.readouterr().out)["sweep"]
    types = [s["group"]["type"] for s in steps]
    assert types[0] == "SO3" and "D32" in types, types
    so3, d32 = steps[0], steps[types.index("D32")]
    assert d32["to_mm"] <= so3["from_mm"] + 1e-9  # D32 below the threshold, SO3 above it
    assert so3["broken"] and so3["broken"][0]["deviation_mm"] >= so3["from_mm"] - 1e-9
    assert 1e-5 <= so3["from_fraction"] < 1e-2
    for s in steps:  # loosest first, contiguous ranges
        assert s["from_mm"] <= s["to_mm"]
    assert all(a["from_mm"] >= b["to_mm"] - 1e-9 for a, b in zip(steps, steps[1:]))
    # The threshold is a real deviation: a turn of SO3 (the one listed) misses by that much.
    surf = MeshSurface(trimesh.load(path, process=False), [0.0, 0.0, 0.0])
    assert surf.radius > 39.0
    assert main(["detect", str(path), "--sweep"]) == 0
    text = capsys.readouterr().out
    assert "group vs tolerance" in text and "D32" in text and "breaks" in text
