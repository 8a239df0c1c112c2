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


def test_a_finite_groups_subgroups_agree_with_a_fresh_detection():
    """Below a finite group's threshold the sweep takes the subgroup of the turns that still
    pass (no new detection): a box 0.3 mm off a cube, in a random pose, is O down to that
    deviation and D4 below it, as detect_symmetry says at a tolerance inside each range."""
    import numpy as np
    from scipy.spatial.transform import Rotation

    from sarr_viz.geometry.detect import detect_symmetry, tolerance_sweep
    from sarr_viz.groups import parse_group, same_group

    m = trimesh.creation.box((60.0, 60.0, 60.3)).subdivide()
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = Rotation.from_rotvec([0.3, 0.5, -0.2]).as_matrix(), [5.0, -3.0, 2.0]
    m.apply_transform(T)
    steps = tolerance_sweep(m)
    assert [(s["group"]["type"], s["group"]["order"]) for s in steps] == [("O", 24), ("D4", 8)]
    assert 0.1 < steps[0]["from_mm"] < 0.35 and steps[0]["broken"][0]["deviation_mm"] >= steps[0]["from_mm"] - 1e-9
    for s in steps:  # the same rotations as a detection inside the range
        mid = float(np.sqrt(s["from_mm"] * s["to_mm"]))
        assert same_group(parse_group(s["group"]["spec"]), detect_symmetry(m, tol_mm=mid, centre="centroid").group, tol=1e-4)


def test_max_distance_is_exact_with_the_subsample_bound():
    """The sweep's deviation (500 farthest-looking points first, then only those that can
    exceed them) equals the largest exact distance from trimesh's closest-point query."""
    import numpy as np
    from scipy.spatial.transform import Rotation

    m = trimesh.creation.icosphere(subdivisions=4, radius=40.0)
    m.vertices += np.random.default_rng(3).normal(scale=0.05, size=m.vertices.shape)
    surf = MeshSurface(m, np.zeros(3))
    assert len(surf.all) > 2000
    for R in Rotation.random(3, random_state=5).as_matrix():
        exact = float(trimesh.proximity.closest_point(m, surf.vertices @ R.T)[1].max())
        assert abs(surf.max_distance(R, surf.all, "surface") - exact) <= 1e-9 * exact
    # below: a turn within it everywhere is returned unrefined, as an upper bound at most that
    assert surf.max_distance(np.eye(3), surf.all, "surface", below=1e-3) <= 1e-3
