from __future__ import annotations

import math

import numpy as np
import pytest

from sarr_viz import symmetry as S
from sarr_viz.errors import SymmetryError
from sarr_viz.sarr import euler_to_matrix

from .conftest import random_rotations


@pytest.mark.parametrize(
    "text, kappa",
    [
        ("1,1,inf", (1, 1, math.inf)),
        ("2, 2, 2", (2, 2, 2)),
        ("II", (1, 1, 2)),
        ("tless:V", (1, 2, 1)),
        ("itodd:IX", (2, 2, math.inf)),
        ("itodd:ii", (2, 2, 2)),
        ("CUB_XY", (2, 2, 4)),
        ("sphere", (math.inf,) * 3),
        ((1, 1, 6), (1, 1, 6)),
        ([1, 1, math.inf], (1, 1, math.inf)),
    ],
)
def test_parse_accepted_forms(text, kappa):
    assert S.parse_kappa(text) == tuple(float(k) for k in kappa)


@pytest.mark.parametrize("bad", ["0,1,1", "-1,1,1", "1.5,1,1", "1,1", "1,1,1,1", "a,b,c", "XI", "tless:VI", "1,1,1000", (1, 0, 1), "1,1,nan", "1,1,-inf"])
def test_parse_rejects_with_the_value_and_forms(bad):
    with pytest.raises(SymmetryError) as exc:
        S.parse_kappa(bad)
    msg = str(exc.value)
    assert "\n" not in msg
    assert "kappa" in msg or "class" in msg


def test_registries_match_spec_tables():
    assert {c.short_name: c.kappa_str for c in S.TLESS_CLASSES.values()} == {
        "I": "1,1,1", "II": "1,1,2", "III": "1,1,4", "IV": "1,1,inf", "V": "1,2,1"}
    # Every T-LESS object 1..30 in exactly one class; ITODD 1..28 likewise.
    for ds, n in (("tless", 30), ("itodd", 28)):
        assert sorted(S.DATASET_OBJECTS[ds]) == list(range(1, n + 1))
    assert S.class_for_object(27, "tless").short_name == "III"
    assert S.class_for_object(23, "itodd").short_name == "III"  # the paper's alternative classification
    assert S.class_for_object(2, "itodd").short_name == "I"
    assert S.TLESS_CLASSES["V"].space == "T1"
    with pytest.raises(SymmetryError, match="known ids"):
        S.class_for_object(31, "tless")


@pytest.mark.parametrize(
    "kappa, order",
    [("1,1,1", 1), ("1,1,2", 2), ("2,2,2", 4), ("4,4,4", 24), ("2,2,4", 8), ("1,1,23", 23), ("1,2,1", 2)],
)
def test_finite_group_orders(kappa, order):
    G = S.symmetry_group(kappa)
    assert G.is_finite and len(G.elements) == order
    # Closed under products and made of rotations.
    E = G.elements
    assert np.allclose(np.einsum("gji,gjk->gik", E, E), np.eye(3), atol=1e-12)
    prods = np.einsum("aij,bjk->abik", E, E).reshape(-1, 9)
    for p in prods:
        assert np.min(np.abs(E.reshape(-1, 9) - p).max(axis=1)) < 1e-9


def test_continuous_groups():
    G = S.symmetry_group("2,2,inf")
    assert G.continuous_axis == 2 and len(G.elements) == 2 and G.order == math.inf
    assert S.symmetry_group("inf,inf,inf").is_so3
    assert S.symmetry_group("3,1,inf").is_so3  # a 3-fold x turn tilts the z axis: dense


@pytest.mark.parametrize("sym", ["1,1,2", "2,2,2", "1,1,inf", "2,2,inf", "4,4,4", "1,2,1", "inf,1,1", "1,inf,1"])
def test_visual_distance_is_zero_on_orbit_and_bounded_by_angle(sym):
    R = random_rotations(300, seed=1)
    G = S.symmetry_group(sym)
    for g in G.sample(12)[:24]:
        assert np.degrees(S.visual_distance(R, R @ g, sym)).max() < 1e-4
    R2 = random_rotations(300, seed=2)
    d = S.visual_distance(R, R2, sym)
    plain = S.rotation_angle(np.einsum("nji,njk->nik", R, R2))
    assert np.all(d <= plain + 1e-12)
    assert np.allclose(d, S.visual_distance(R2, R, sym), atol=1e-9)
    if sym != "1,1,1":
        assert np.all(d <= math.pi)


def test_visual_distance_matches_brute_force_for_continuous_axis():
    R1, R2 = random_rotations(50, 3), random_rotations(50, 4)
    phis = np.radians(np.arange(0, 360, 0.05))
    turns = euler_to_matrix(np.stack([0 * phis, 0 * phis, phis], -1))
    G = np.concatenate([turns, np.einsum("ij,pjk->pik", S.symmetry_group("2,2,inf").elements[1], turns)])
    brute = S.rotation_angle(np.einsum("nji,njk,gkl->ngil", R1, R2, G)).min(axis=1)
    assert np.allclose(S.visual_distance(R1, R2, "2,2,inf"), brute, atol=1e-3)


def test_bad_shapes_raise_value_error_with_shape():
    with pytest.raises(ValueError, match=r"\(4, 3\)"):
        S.visual_distance(np.zeros((4, 3)), np.eye(3), "II")
