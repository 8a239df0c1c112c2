"""Symmetry detection does not depend on the pose: random rigid motions (rotation and offset)
of every shipped asset and of meshes whose axes the hull and the moments do not show (a soccer
ball with curved panels, a fine gear, a noisy scan-like icosphere) give one group type and
order each.  The expected groups are the manifest's (assets) or stated by construction.

Here a few motions per mesh; ``benchmarks/bench_detect.py --pose`` runs 20 of each.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from sarr_viz import geometry
from sarr_viz.geometry.detect import detect_symmetry

MANIFEST = {a["name"]: a for a in json.loads((geometry.ASSETS_DIR / "manifest.json").read_text())["assets"]}


def _moved(mesh: trimesh.Trimesh, seed: int) -> trimesh.Trimesh:
    """The mesh turned by a random rotation and moved by up to 100 mm."""
    rng = np.random.default_rng(seed)
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    T[:3, 3] = rng.uniform(-100, 100, 3)
    m = trimesh.Trimesh(np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces), process=False)
    m.apply_transform(T)
    return m


def _gear() -> trimesh.Trimesh:
    m = geometry.toothed_rim(16)  # C16 (teeth on top only)
    while len(m.faces) < 10000:
        m = m.subdivide()
    return m


def _noisy_icosphere() -> trimesh.Trimesh:
    m = trimesh.creation.icosphere(subdivisions=4, radius=40.0)
    rng = np.random.default_rng(11)
    m.vertices = m.vertices + rng.normal(0.0, 0.02, m.vertices.shape)  # 0.025 % of the diameter
    return m


BUILT = {
    "soccer ball": (lambda: geometry.soccer_ball(), ("I", 60)),
    "soccer ball, curved panels": (lambda: geometry.soccer_ball(subdivisions=1, inflate=0.5), ("I", 60)),
    "gear, 16 teeth, 11k faces": (_gear, ("C16", 16)),
    "noisy icosphere": (_noisy_icosphere, ("SO3", "inf")),
}


def _type_order(det) -> tuple[str, object]:
    g = det.group.to_json()
    return g["type"], g["order"]


@pytest.mark.parametrize("name", list(MANIFEST))
def test_every_shipped_asset_has_one_group_in_any_pose(name):
    mesh = geometry.load_asset(name)
    expected = (MANIFEST[name]["group"]["type"], MANIFEST[name]["group"]["order"])
    for seed in (1, 2):
        det = detect_symmetry(_moved(mesh, 1000 * seed + len(name)))
        assert _type_order(det) == expected, (name, seed)
        assert not det.exhausted


@pytest.mark.parametrize("name", list(BUILT))
def test_meshes_with_hidden_axes_have_one_group_in_any_pose(name):
    build, expected = BUILT[name]
    mesh = build()
    for seed in (3, 4):
        det = detect_symmetry(_moved(mesh, seed))
        assert _type_order(det) == expected, (name, seed)
        assert not det.exhausted


def test_an_exhausted_search_says_so(monkeypatch, capsys):
    """With no budget left the search cannot prove its group complete: the report and the JSON say so."""
    from sarr_viz.geometry import search

    monkeypatch.setattr(search, "MAX_TESTED_AXES", 0)
    det = detect_symmetry(_moved(geometry.soccer_ball(), 5))
    assert det.exhausted and det.group.order < 60
    text = det.summary()
    assert "ran out" in text and "found so far" in text.splitlines()[3]
    assert det.to_dict()["group_complete"] is False
