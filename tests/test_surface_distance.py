"""The point-to-mesh distance every symmetry decision uses is exact, whatever the triangle shapes.

The oracle is trimesh's exact point-triangle distance taken over *every* triangle of the mesh
(brute force), so no pruning of ours can hide behind it.  (trimesh's own
``proximity.closest_point`` is checked too where it is exact: it prunes with single-precision
boxes and can be off by ~1e-6 relative on fine meshes.)
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation
from trimesh.triangles import closest_point

from sarr_viz.geometry.detect import detect_symmetry
from sarr_viz.geometry.surface import MeshSurface


def _brute_force(mesh: trimesh.Trimesh, P: np.ndarray) -> np.ndarray:
    tri = np.asarray(mesh.triangles, dtype=np.float64)
    out = np.empty(len(P))
    for i, p in enumerate(P):  # the oracle: every triangle, no pruning
        out[i] = np.linalg.norm(closest_point(tri, np.repeat(p[None], len(tri), axis=0)) - p, axis=1).min()
    return out


def _strip_with_patch() -> trimesh.Trimesh:
    """A 3000 x 5 mm strip of two triangles and a fine 2 x 2 mm patch 0.1 mm above one end."""
    v = np.array([[0, 0, 0], [3000, 0, 0], [3000, 5, 0], [0, 5, 0]], dtype=float)
    strip = trimesh.Trimesh(v, [[0, 1, 2], [0, 2, 3]], process=False)
    patch = trimesh.creation.box(extents=[2, 2, 0.01]).subdivide().subdivide()
    patch.apply_translation([2999.0, 2.5, 0.105])
    return trimesh.util.concatenate([strip, patch])


def _slivers(seed: int) -> trimesh.Trimesh:
    """A fan of long thin triangles (a 200 mm disc cut into 400 slivers) over a fine grid."""
    n = 400
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rim = np.stack([100 * np.cos(ang), 100 * np.sin(ang), np.zeros(n)], axis=1)
    fan = trimesh.Trimesh(np.vstack([[0, 0, 0], rim]), [[0, 1 + i, 1 + (i + 1) % n] for i in range(n)], process=False)
    grid = trimesh.creation.box(extents=[20, 20, 0.5]).subdivide().subdivide().subdivide()
    grid.apply_translation([60.0, 0.0, 1.0])
    m = trimesh.util.concatenate([fan, grid])
    m.apply_transform(trimesh.transformations.random_rotation_matrix(np.random.default_rng(seed).random(3)))
    return m


def _distances(mesh: trimesh.Trimesh, P: np.ndarray) -> np.ndarray:
    surf = MeshSurface(mesh, np.zeros(3))
    _, j = surf.stree.query(P)
    return surf._to_surface(P, j)


def test_point_on_a_long_strip_under_small_triangles_is_on_the_surface():
    m = _strip_with_patch()
    P = np.array([[2999.0, 2.5, 0.0], [2999.5, 3.0, 0.0], [1500.0, 2.0, 0.0], [10.0, 1.0, 3.0]])
    d = _distances(m, P)
    ref = _brute_force(m, P)
    np.testing.assert_allclose(d, ref, rtol=1e-9, atol=1e-12)
    assert d[0] < 1e-12 and d[1] < 1e-12  # the old 8-nearest-centre search said 0.1 mm
    np.testing.assert_allclose(trimesh.proximity.closest_point(m, P)[1], ref, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("seed", [0, 1])
def test_distances_on_slivers_match_the_exact_query(seed):
    m = _slivers(seed)
    rng = np.random.default_rng(seed)
    on = trimesh.sample.sample_surface(m, 300, seed=seed)[0]
    P = np.vstack([on + rng.normal(0, s, on.shape) for s in (0.0, 0.05, 2.0)])
    d = _distances(m, P)
    np.testing.assert_allclose(d, _brute_force(m, P), rtol=1e-9, atol=1e-9)


def test_closest_points_lie_on_the_mesh_at_the_reported_distance():
    m = _slivers(3)
    surf = MeshSurface(m, np.zeros(3))
    P = np.random.default_rng(3).normal(0, 40, (200, 3))
    C = surf.closest(P, "surface")
    np.testing.assert_allclose(np.linalg.norm(C - P, axis=1), _brute_force(m, P), rtol=1e-9, atol=1e-9)
    assert np.abs(trimesh.proximity.signed_distance(m, C)).max() < 1e-6


def test_half_turn_of_a_sliver_mesh_is_decided_by_the_exact_distance():
    """A box whose long faces are a few slivers and whose ends are finely meshed: every half-turn
    about its axes maps it onto itself, so D2 (the approximate search overestimated the turned
    vertices near the fine ends and lost turns)."""
    box = trimesh.creation.box(extents=[3000.0, 5.0, 3.0])
    ends = [trimesh.creation.box(extents=[0.2, 5.0, 3.0]).subdivide().subdivide().subdivide() for _ in range(2)]
    ends[0].apply_translation([1500.1, 0, 0])
    ends[1].apply_translation([-1500.1, 0, 0])
    m = trimesh.util.concatenate([box, *ends])
    m.apply_transform(np.vstack([np.hstack([Rotation.random(random_state=4).as_matrix(), [[5.0], [-3.0], [2.0]]]), [0, 0, 0, 1]]))
    det = detect_symmetry(m, tol_mm=1e-3)
    assert det.group.type_name == "D2"


@pytest.mark.parametrize("seed", [0, 1])
def test_pruning_never_drops_a_triangle_within_reach(seed):
    """The exact pass drops a (point, triangle) pair only where the triangle cannot hold a point
    within the reach asked: checked at the reach of the pair's own exact distance, on ordinary
    triangles and on needles (third corner 0 to 1e-9 mm off the line) whose computed normal is
    off by up to tens of degrees, with points near their ends and middles."""
    rng = np.random.default_rng(seed)
    n = 600
    a = rng.uniform(-50, 50, (n, 3))
    b = a + rng.normal(0, 30, (n, 3))
    off = np.where((np.arange(n) % 3 == 0)[:, None], rng.normal(0, 10, (n, 3)), rng.normal(0, 1, (n, 3)) * (10.0 ** rng.integers(-16, -9, n))[:, None])
    c = a + rng.uniform(0, 1, (n, 1)) * (b - a) + off * (np.arange(n) % 5 != 1)[:, None]
    m = trimesh.Trimesh(np.concatenate([a, b, c]), np.arange(3 * n).reshape(3, n).T, process=False)
    surf = MeshSurface(m, np.zeros(3))
    w = rng.dirichlet([0.3, 0.3, 0.3], n)
    Q = np.einsum("nk,nkx->nx", w, surf.triangles) + rng.normal(0, 1, (n, 3)) * (10.0 ** rng.integers(-6, 1, n))[:, None]
    pi, ti = np.arange(n), np.arange(n)
    d = np.linalg.norm(closest_point(surf.triangles, Q) - Q, axis=1)
    assert surf._may_hold(Q, pi, ti, surf._slack(d)).all()
    assert not surf._may_hold(Q, pi, ti, 0.5 * d - 1e-6).all()  # and it does prune


def test_needles_and_zero_area_triangles_are_measured_exactly():
    """A mesh of needles alone (corners 1e-13 mm off a line, or on it; almost no area) is measured
    exactly, and its surface samples stay within budget (their spacing came from the area alone:
    it asked for 750 TiB)."""
    rng = np.random.default_rng(5)
    n = 200
    a = rng.uniform(-50, 50, (n, 3))
    b = a + rng.normal(0, 30, (n, 3))
    c = a + rng.uniform(0.2, 0.8, (n, 1)) * (b - a) + rng.normal(0, 1e-13, (n, 3)) * (np.arange(n) % 2)[:, None]
    m = trimesh.Trimesh(np.concatenate([a, b, c]), np.arange(3 * n).reshape(3, n).T, process=False)
    P = np.vstack([a + rng.normal(0, s, a.shape) for s in (1e-6, 0.01, 1.0)] + [(a + b) / 2 + rng.normal(0, 0.01, a.shape)])
    surf = MeshSurface(m, np.zeros(3))
    assert surf.sample_tri is not None and len(surf.sample_tri) <= 80 * 10000  # about 64 budgets
    ref = _brute_force(m, P)
    np.testing.assert_allclose(_distances(m, P), ref, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(surf.closest(P, "surface") - P, axis=1), ref, rtol=1e-9, atol=1e-9)
