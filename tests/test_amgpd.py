"""sarr_viz.amgpd (AR_G): the batched A(M)GPD against a per-instance loop and the authors' code."""

from __future__ import annotations

import importlib.util
import json
import sys
import types

import numpy as np
import pytest

from sarr_viz.amgpd import (
    GroupedPrimitives,
    amgpd_auc,
    amgpd_curve,
    amgpd_distance,
    amgpd_rate,
    load_grouped_primitives,
)
from sarr_viz.errors import InputError

from .conftest import REFERENCE, SHARED, random_rotations

AUTHORS = SHARED / "reference" / "authors"


def _loop_distance(R_pred: np.ndarray, R_gt: np.ndarray, groups: list[np.ndarray]) -> float:
    """The distance of one pair, point by point (the module docstring's rule, written out)."""
    per_group = []
    for j, g in enumerate(groups):
        nearest = []
        for p in g:
            gt_p = R_gt @ p
            nearest.append(min(float(np.linalg.norm(gt_p - R_pred @ q)) for q in g))
        per_group.append(max(nearest) if len(groups) == 3 and j == 2 else sum(nearest) / len(nearest))
    if len(groups) == 3 and len(groups[2]) > 1:
        return max(per_group)
    return sum(per_group) / len(per_group)


def _loop_auc(d: list[float], max_dist: float = 0.05, top: float = 0.1) -> float:
    """The VOC area, one sorted distance at a time."""
    ok = sorted(x for x in d if x <= max_dist)
    area, prev = 0.0, 0.0
    for k, x in enumerate(ok):
        if x != prev:
            area += (x - prev) * (k + 1) / len(d)
            prev = x
    area += (top - prev) * len(ok) / len(d) if ok else 0.0
    return 100.0 * area / top


def _primitives() -> tuple[GroupedPrimitives, dict[int, list[np.ndarray]]]:
    rng = np.random.default_rng(5)
    groups = {
        1: [rng.normal(0, 0.03, (1, 3)), rng.normal(0, 0.03, (1, 3))],                      # two axis points
        2: [rng.normal(0, 0.03, (1, 3)), rng.normal(0, 0.03, (1, 3)), rng.normal(0, 0.03, (2, 3))],  # 3 groups, max
        3: [rng.normal(0, 0.03, (1, 3)), rng.normal(0, 0.03, (1, 3)), rng.normal(0, 0.03, (1, 3))],  # 3 groups, mean
        7: [rng.normal(0, 0.03, (4, 3))],                                                    # one group of 4
    }
    return GroupedPrimitives.from_groups(groups), groups


def test_batched_distance_and_auc_match_a_per_instance_loop():
    prims, groups = _primitives()
    n = 400
    obj = np.random.default_rng(6).choice([1, 2, 3, 7], n)
    R_gt = random_rotations(n, seed=7)
    # Errors from tiny to large, so that the AUC sees distances on both sides of 5 cm.
    R_pred = np.einsum("nij,njk->nik", R_gt, random_rotations(n, seed=8))
    near = np.arange(n) % 2 == 0
    R_pred[near] = np.einsum("nij,njk->nik", R_gt[near], _small(int(near.sum())))
    d = amgpd_distance(R_pred, R_gt, prims.index_of(obj), prims)
    ref = np.array([_loop_distance(R_pred[i], R_gt[i], groups[int(obj[i])]) for i in range(n)])
    np.testing.assert_allclose(d, ref, rtol=1e-12, atol=1e-15)
    assert (d < 0.05).any() and (d > 0.05).any()
    assert amgpd_auc(d) == pytest.approx(_loop_auc(ref.tolist()), abs=1e-9)
    assert amgpd_rate(d) == pytest.approx(100.0 * np.mean(ref < 0.01))
    # Ties (equal distances) take the VOC rule's first step.
    tied = np.array([0.01, 0.01, 0.02, 0.2, np.inf])
    assert amgpd_auc(tied) == pytest.approx(_loop_auc(tied.tolist()))
    curve = amgpd_curve(d, np.array([0.0, 0.01, 0.05, 0.1]))
    assert curve[1] == pytest.approx(np.mean(ref <= 0.01)) and curve[-1] == curve[-2]


def _small(n: int) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    v = np.random.default_rng(9).normal(0, 0.15, (n, 3))
    return Rotation.from_rotvec(v).as_matrix()


def test_a_discrete_symmetry_of_a_group_costs_nothing():
    """Object 7's one group of 4 points closed under a half-turn about z: the half-turn scores 0."""
    pts = np.array([[0.03, 0.0, 0.01], [-0.03, 0.0, 0.01], [0.0, 0.02, -0.01], [0.0, -0.02, -0.01]])
    prims = GroupedPrimitives.from_groups({7: [pts]})
    half = np.diag([-1.0, -1.0, 1.0])
    R = random_rotations(5, seed=3)
    d = amgpd_distance(R @ half, R, np.zeros(5, int), prims)
    np.testing.assert_allclose(d, 0.0, atol=1e-15)
    quarter = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    assert (amgpd_distance(R @ quarter, R, np.zeros(5, int), prims) > 1e-3).all()


def test_bad_grouped_primitives_name_the_file_and_entry(tmp_path):
    p = tmp_path / "gp.json"
    p.write_text(json.dumps([{"obj_id": 0, "groups": [[[0, 0, 1]]]}, {"obj_id": 1, "groups": [[[0, 1]]]}]))
    with pytest.raises(InputError, match=r"gp.json: entry #1 needs"):
        load_grouped_primitives(p)
    p.write_text(json.dumps([{"obj_id": 0, "groups": [[[0, 0, 0.1]]]}]))
    prims = load_grouped_primitives(p)
    assert prims.obj_ids.tolist() == [1]
    with pytest.raises(InputError, match=r"gp.json: no grouped primitives for obj_id 4"):
        prims.index_of(np.array([1, 4]))
    with pytest.raises(ValueError, match=r"\(N, 3, 3\)"):
        amgpd_distance(np.eye(3), np.eye(3), np.zeros(1, int), prims)


def _authors_amgpd(monkeypatch) -> types.ModuleType:
    """The authors' amgpd.py, imported as an oracle (its imports stubbed: it needs only numpy here)."""
    path = AUTHORS / "amgpd.py"
    if not path.is_file():
        pytest.skip(f"the authors' amgpd.py is not at {path}")
    utils = types.ModuleType("source.utils.result_utils")
    utils.rotational_error = utils.unpack_csv_gt = utils.unpack_csv_pred = None  # type: ignore[attr-defined]
    for name, mod in {"source": types.ModuleType("source"), "source.utils": types.ModuleType("source.utils"),
                      "source.utils.result_utils": utils}.items():
        monkeypatch.setitem(sys.modules, name, mod)
    spec = importlib.util.spec_from_file_location("authors_amgpd", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_es6d_file_agrees_with_the_authors_code(monkeypatch):
    gp = REFERENCE / "ES6D_tless_gp.json"
    if not gp.is_file():
        pytest.skip(f"ES6D grouped primitives not at {gp}")
    authors = _authors_amgpd(monkeypatch)
    theirs = authors.load_grouped_primitives(str(gp))
    prims = load_grouped_primitives(gp)
    assert prims.obj_ids.tolist() == list(range(1, 31))
    n = 300
    obj = np.arange(n) % 30 + 1
    R_gt = random_rotations(n, seed=11)
    R_pred = np.einsum("nij,njk->nik", R_gt, _small(n))
    R_pred[::7] *= 1.1  # not rotations: applied as given, as the authors do
    t = np.tile([10.0, -20.0, 700.0], (n, 1))
    d = amgpd_distance(R_pred, R_gt, prims.index_of(obj), prims)
    import copy

    ref = np.array([authors.calc_amgpd_distance(R_gt[i], t[i], R_pred[i], t[i], copy.deepcopy(theirs[obj[i] - 1]))
                    for i in range(n)])
    np.testing.assert_allclose(d, ref, rtol=1e-5, atol=1e-8)  # their points are float32
    assert amgpd_auc(d) == pytest.approx(authors.compute_auc(ref)[0], abs=1e-4)
    assert amgpd_rate(d) == pytest.approx(authors.compute_auc(ref)[1], abs=1e-9)


def test_many_points_per_group_stay_in_bounded_memory():
    """Grouped primitives of many points (a user's file, not ES6D's 1-4): the (N, G, K, K) point
    pairs are not all held at once (here 100 x 200 x 200 pairs, 96 MB of differences at once)."""
    import tracemalloc

    pts = np.random.default_rng(12).normal(0, 0.03, (200, 3))
    prims = GroupedPrimitives.from_groups({1: [pts]})
    n = 100
    R_gt = random_rotations(n, seed=13)
    R_pred = np.einsum("nij,njk->nik", R_gt, _small(n))
    idx = np.zeros(n, int)
    tracemalloc.start()
    try:
        d = amgpd_distance(R_pred, R_gt, idx, prims)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 48e6, f"peak {peak / 1e6:.0f} MB"
    one_by_one = np.concatenate([amgpd_distance(R_pred[i:i + 1], R_gt[i:i + 1], idx[:1], prims) for i in range(n)])
    np.testing.assert_allclose(d, one_by_one, rtol=1e-12)


def test_grouped_primitives_in_millimetres_are_refused(tmp_path):
    """BOP models are in millimetres, ES6D's primitives in metres: a file in millimetres would fail
    every distance (AR_G 0, exit 0); it is refused naming the file and the largest radius."""
    p = tmp_path / "gp_mm.json"
    p.write_text(json.dumps([{"obj_id": 0, "groups": [[[0, 0, 35.0]], [[12.0, -40.0, 3.0]]]}]))
    with pytest.raises(InputError, match=r"gp_mm.json: entry #0: a point 41\.\d+ from the object origin.*metres"):
        load_grouped_primitives(p)
    p.write_text(json.dumps([{"obj_id": 0, "groups": [[[0, 0, 0.035]], [[0.012, -0.04, 0.003]]]}]))
    assert load_grouped_primitives(p).obj_ids.tolist() == [1]
