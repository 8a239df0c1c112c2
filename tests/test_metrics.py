"""sarr_viz.metrics: errors, recalls, grouping and matching on hand-made cases with known answers."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sarr_viz.metrics import (
    MISSING_ERROR_DEG,
    THRESHOLDS_DEG,
    assign_min_cost,
    average_recall,
    best_per_group,
    group_keys,
    recalls,
    rotation_error_deg,
    visual_error_deg,
)

from .conftest import random_rotations


def rot(axis: str, deg: float) -> np.ndarray:
    return Rotation.from_euler(axis, deg, degrees=True).as_matrix()


# ---------------------------------------------------------------- rotational error


def test_rotation_error_equals_relative_angle_on_random_pairs():
    A, B = random_rotations(2000, seed=1), random_rotations(2000, seed=2)
    expected = np.degrees(Rotation.from_matrix(A @ np.swapaxes(B, -1, -2)).magnitude())
    np.testing.assert_allclose(rotation_error_deg(A, B), expected, atol=1e-9)
    np.testing.assert_allclose(rotation_error_deg(B, A), expected, atol=1e-9)


@pytest.mark.parametrize("deg", [1e-6, 1e-3, 0.5, 2.0, 40.0, 90.0, 179.9, 180.0])
def test_rotation_error_is_exact_near_zero_and_180(deg):
    R = random_rotations(1, seed=3)[0]
    e = rotation_error_deg(R @ rot("y", deg), R)
    # The arccos-of-trace form loses everything below ~1e-6 deg; the stable form does not.
    assert e == pytest.approx(deg, rel=1e-6, abs=1e-9)


def test_rotation_error_broadcasts_and_checks_shapes():
    R = random_rotations(5, seed=4)
    e = rotation_error_deg(R[:, None], R[None])
    assert e.shape == (5, 5)
    np.testing.assert_allclose(np.diag(e), 0.0, atol=1e-6)
    with pytest.raises(ValueError, match=r"\(4, 3\)"):
        rotation_error_deg(np.zeros((4, 3)), np.eye(3))


def test_nan_rotations_count_180_deg():
    R = random_rotations(4, seed=5)
    P = R.copy()
    P[1] = np.nan
    P[3, 0, 0] = np.inf
    e = rotation_error_deg(P, R)
    assert e[1] == MISSING_ERROR_DEG and e[3] == MISSING_ERROR_DEG
    np.testing.assert_allclose(e[[0, 2]], 0.0, atol=1e-6)
    G = R.copy()
    G[2] = np.nan  # a broken ground truth scores 180 too, it never passes a threshold
    assert rotation_error_deg(R, G)[2] == 180.0
    assert visual_error_deg(P, R, "tless:II")[1] == 180.0


def test_visual_error_forgives_symmetric_poses_only():
    R = random_rotations(300, seed=6)
    flip = R @ rot("z", 180.0)
    assert np.all(rotation_error_deg(flip, R) > 179.9)
    np.testing.assert_allclose(visual_error_deg(flip, R, "tless:II"), 0.0, atol=1e-5)
    np.testing.assert_allclose(visual_error_deg(R @ rot("z", 73.0), R, "tless:IV"), 0.0, atol=1e-5)
    # Class I has no symmetry: d_G is e.
    other = random_rotations(300, seed=7)
    np.testing.assert_allclose(visual_error_deg(other, R, "tless:I"), rotation_error_deg(other, R), atol=1e-6)
    # A 2-fold object 30 deg off the flipped pose is 30 deg off visually.
    np.testing.assert_allclose(visual_error_deg(flip @ rot("x", 30.0), R, "1,1,2"), 30.0, atol=1e-6)


# ---------------------------------------------------------------- recalls and AR


def test_recalls_exact_at_thresholds_strictly_below():
    e = np.array([1.0, 2.0, 4.9, 5.0, 9.0, 14.99, 30.0, 180.0])
    r = recalls(e)
    # e < 2: {1}; < 5: {1, 2, 4.9}; < 10: +{5, 9}; < 15: +{14.99}; < 25: same; < 40: +{30}
    np.testing.assert_array_equal(r, np.array([1, 3, 5, 6, 6, 7]) / 8)
    assert average_recall(e) == pytest.approx(100 * 28 / 48)


def test_recall_counts_nan_as_miss_and_custom_thresholds():
    e = np.array([0.5, np.nan, 3.0, 7.0])
    np.testing.assert_array_equal(recalls(e, (1.0, 5.0, 10.0)), [0.25, 0.5, 0.75])
    assert math.isnan(average_recall(np.zeros(0)))
    assert THRESHOLDS_DEG == (2.0, 5.0, 10.0, 15.0, 25.0, 40.0)


def test_average_recall_agrees_with_a_direct_count():
    rng = np.random.default_rng(8)
    e = rng.uniform(0, 60, 5000)
    direct = 100 * np.mean([(e < t).mean() for t in THRESHOLDS_DEG])
    assert average_recall(e) == pytest.approx(direct, abs=1e-12)


# ---------------------------------------------------------------- grouping


def test_group_keys_numbers_gt_groups_and_drops_unknown_predictions():
    gt = np.array([[1, 5, 2], [1, 5, 2], [1, 6, 2], [2, 5, 2]])
    pred = np.array([[2, 5, 2], [9, 9, 9], [1, 5, 2], [1, 6, 3]])
    g, p, n = group_keys(gt, pred)
    assert n == 3
    assert g[0] == g[1] and len({g[0], g[2], g[3]}) == 3
    assert p.tolist() == [g[3], -1, g[0], -1]


def test_group_keys_with_huge_ids_falls_back_to_rowwise():
    gt = np.array([[0, 0, 1], [2**40, 2**40, 1], [0, 0, 1]])
    pred = np.array([[2**40, 2**40, 1], [2**40, 0, 1]])
    g, p, n = group_keys(gt, pred)
    assert n == 2 and g[0] == g[2] != g[1]
    assert p.tolist() == [g[1], -1]


def test_best_per_group_first_or_highest_priority():
    group = np.array([1, 0, 1, 0, -1, 1])
    assert best_per_group(group, 3).tolist() == [1, 0, -1]
    prio = np.array([0.2, 0.5, 0.9, 0.5, 1.0, 0.9])
    # group 0: rows 1 and 3 tie -> first (1); group 1: rows 2 and 5 tie at 0.9 -> 2; row 4 ignored.
    assert best_per_group(group, 3, prio).tolist() == [1, 2, -1]
    prio_nan = np.array([np.nan, 0.1, 0.0, 0.1, 1.0, np.nan])
    assert best_per_group(group, 3, prio_nan).tolist() == [1, 2, -1]


# ---------------------------------------------------------------- matching


def _cost_from_matrix(C: np.ndarray):
    calls = []

    def cost(gi, pi):
        calls.append(len(gi))
        return C[gi, pi]

    return cost, calls


def test_matching_swaps_instances_listed_in_the_other_order():
    # Two instances of one object; the predictions are listed B-first.
    gt_R = np.stack([np.eye(3), rot("x", 90.0)])
    pred_R = np.stack([rot("x", 90.0) @ rot("z", 1.0), rot("y", 3.0)])

    def cost(gi, pi):
        return rotation_error_deg(pred_R[pi], gt_R[gi])

    m = assign_min_cost(np.array([0, 0]), np.array([0, 0]), 1, cost)
    assert m.tolist() == [1, 0]
    np.testing.assert_allclose(rotation_error_deg(pred_R[m], gt_R), [3.0, 1.0], atol=1e-9)


def test_matching_leaves_instances_unmatched_when_predictions_are_missing():
    C = np.array([[5.0, 1.0], [2.0, 9.0], [4.0, 4.0], [0.0, 0.0]])  # gt x pred
    cost, _ = _cost_from_matrix(C)
    # group 0: gts 0, 1, 2 with preds 0, 1  -> one gt unmatched; group 1: gt 3 with no prediction.
    m = assign_min_cost(np.array([0, 0, 0, 1]), np.array([0, 0]), 2, cost)
    assert m.tolist() == [1, 0, -1, -1]


def test_single_instance_takes_its_cheapest_prediction_first_on_ties():
    C = np.array([[7.0, 3.0, 3.0, 8.0]])
    cost, calls = _cost_from_matrix(C)
    m = assign_min_cost(np.array([0]), np.array([0, 0, 0, 0]), 1, cost)
    assert m.tolist() == [1]
    assert calls == [4]


def test_matching_is_optimal_against_brute_force():
    rng = np.random.default_rng(9)
    n_gt_per = rng.integers(1, 4, size=40)
    n_pr_per = rng.integers(0, 5, size=40)
    gt_group = np.repeat(np.arange(40), n_gt_per)
    pred_group = np.repeat(np.arange(40), n_pr_per)
    rng.shuffle(gt_group)
    rng.shuffle(pred_group)
    C = rng.uniform(0, 180, (len(gt_group), len(pred_group)))
    cost, calls = _cost_from_matrix(C)
    m = assign_min_cost(gt_group, pred_group, 40, cost)
    assert len(calls) <= 2  # every needed pair evaluated in at most two vectorised calls
    for g in range(40):
        gi = np.flatnonzero(gt_group == g)
        pi = np.flatnonzero(pred_group == g)
        k = min(len(gi), len(pi))
        assert (m[gi] >= 0).sum() == k
        assert set(m[gi][m[gi] >= 0]) <= set(pi.tolist())
        assert len(set(m[gi][m[gi] >= 0])) == k  # one-to-one
        got = sum(C[a, b] for a, b in zip(gi, m[gi]) if b >= 0)
        best = math.inf
        if len(gi) <= len(pi):
            for perm in itertools.permutations(pi, len(gi)):
                best = min(best, sum(C[a, b] for a, b in zip(gi, perm)))
        else:
            for sub in itertools.permutations(gi, len(pi)):
                best = min(best, sum(C[a, b] for a, b in zip(sub, pi)))
        if k == 0:
            best = 0.0
        assert got == pytest.approx(best)
    # The costs returned with the matching are the matrix entries of the matched pairs.
    m2, c2 = assign_min_cost(gt_group, pred_group, 40, _cost_from_matrix(C)[0], return_cost=True)
    assert np.array_equal(m2, m)
    assert np.array_equal(c2, np.where(m >= 0, C[np.arange(len(m)), np.maximum(m, 0)], 180.0))


def test_nan_predictions_lose_the_matching_to_finite_ones():
    gt_R = random_rotations(2, seed=10)
    pred_R = np.stack([np.full((3, 3), np.nan), gt_R[1], gt_R[0]])

    def cost(gi, pi):
        return rotation_error_deg(pred_R[pi], gt_R[gi])

    m = assign_min_cost(np.array([0, 0]), np.array([0, 0, 0]), 1, cost)
    assert m.tolist() == [2, 1]


def test_assignment_from_cost_blocks_is_the_pairwise_one():
    """Large keys are assigned from one cost matrix each (issue 24.7): the same matches and
    costs as from the pairs, with no array over all pairs of all keys."""
    rng = np.random.default_rng(5)
    gt_group = np.repeat(np.arange(4), [80, 70, 1, 3])  # two large keys, a single, a small one
    pred_group = np.concatenate([np.repeat(np.arange(4), [90, 60, 4, 3]), [-1]])
    rng.shuffle(pred_group)
    G = random_rotations(len(gt_group), seed=6)
    P = random_rotations(len(pred_group), seed=7)

    def pair(gi, pi):
        return rotation_error_deg(P[pi], G[gi])

    def block(gi, pi):
        return rotation_error_deg(P[pi][None], G[gi][:, None])

    ref, ref_cost = assign_min_cost(gt_group, pred_group, 4, pair, return_cost=True)
    got, got_cost = assign_min_cost(gt_group, pred_group, 4, pair, return_cost=True, block_cost=block)
    assert np.array_equal(got, ref) and np.array_equal(got_cost, ref_cost)
    assert (got[gt_group == 1] >= 0).sum() == 60  # 70 instances, 60 predictions


def test_rotation_error_is_the_one_angle_formula_exact_near_0_and_180():
    """``e`` is ``groups.rotation_angle`` of ``R_pred R_gt^T``: scipy's magnitude to 1e-12 deg for
    random pairs and for pairs 1e-7 deg from 0 and from 180 deg (the former ``2 asin(|A - B| / sqrt 8)``
    was off by up to 2e-8 deg there)."""
    from sarr_viz.groups import rotation_angle

    A = Rotation.random(5000, random_state=3)
    axes = Rotation.random(5000, random_state=4).as_matrix()[:, :, 0]
    for step in (None, 1e-7, 180.0 - 1e-7):
        turn = Rotation.random(5000, random_state=5) if step is None else Rotation.from_rotvec(axes * np.radians(step))
        B = turn.inv() * A  # R_pred R_gt^T = turn
        ref = np.degrees((A * B.inv()).magnitude())
        e = rotation_error_deg(A.as_matrix(), B.as_matrix())
        assert np.abs(e - ref).max() < 1e-12, step
        np.testing.assert_allclose(e, np.degrees(rotation_angle(A.as_matrix() @ np.swapaxes(B.as_matrix(), 1, 2))), atol=1e-12)
