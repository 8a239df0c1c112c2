"""Rotation grids: T1, T2, T, SO(3) Euler grids, random SO(3), custom ranges."""

from __future__ import annotations

import numpy as np
import pytest

from sarr_viz.errors import InputError
from sarr_viz.grids import check_step, euler_grid, make_grid, random_so3, so3_grid, tless_grid
from sarr_viz.sarr import euler_to_matrix


def test_tless_spaces_match_spec():
    t1, t2, t = tless_grid("T1"), tless_grid("T2"), tless_grid("T")
    assert len(t1) == len(t2) == 648 and len(t) == 1296
    a1 = np.unique(np.round(t1.euler_deg[:, 0], 9))
    assert np.allclose(a1, np.arange(5, 86, 10))
    assert np.allclose(np.unique(np.round(t2.euler_deg[:, 0], 9)), np.arange(275, 356, 10))
    assert np.allclose(t.euler[:, 1], 0)
    assert np.allclose(np.unique(np.round(t.euler_deg[:, 2], 9)), np.arange(0, 356, 5))
    assert np.allclose(np.concatenate([t1.euler, t2.euler]), t.euler)


def test_matrices_follow_the_euler_convention():
    g = tless_grid("T")
    assert np.allclose(g.matrices, euler_to_matrix(g.euler))
    R = g.matrices
    assert np.allclose(np.einsum("nji,njk->nik", R, R), np.eye(3), atol=1e-12)


def test_so3_grid_sizes_and_singular_poses():
    g = so3_grid(10)
    assert len(g) == 36**3 == 46656
    b = g.euler_deg[:, 1]
    assert np.isclose(b, 90).any() and np.isclose(b, -90).any()
    assert np.isclose(g.euler_deg[:, 0], 90).any()
    assert len(so3_grid(30)) == 12**3
    with pytest.raises(InputError):
        so3_grid(7)


def _brute_force_pairs(R, radius_deg):
    """Every pair of distinct rotations within radius_deg, by the angle of R_i^T R_j (an oracle)."""
    from sarr_viz.symmetry import rotation_angle

    i, j = np.triu_indices(len(R), k=1)
    ang = np.degrees(rotation_angle(np.einsum("nji,njk->nik", R[i], R[j])))
    keep = (ang <= radius_deg + 1e-7) & (ang > 1e-6)
    return {(int(a), int(b)) for a, b in zip(i[keep], j[keep])}


@pytest.mark.parametrize("space,step", [("T1", None), ("T", None), ("so3", 30)])
def test_neighbours_are_every_close_pair_on_the_whole_grid(space, step):
    g = make_grid(space, step)
    pairs = g.neighbours()
    assert pairs.dtype == np.int64 and np.all(pairs[:, 0] < pairs[:, 1])
    reps = np.flatnonzero(g.distinct == np.arange(len(g)))
    expect = {(int(reps[a]), int(reps[b])) for a, b in _brute_force_pairs(g.matrices[reps], g.step_deg)}
    assert {tuple(p) for p in pairs.tolist()} == expect


def test_neighbours_wrap_gamma_and_cross_the_t1_t2_seam():
    for name in ("T1", "T"):
        g = tless_grid(name)
        E = g.euler_deg
        d = E[g.neighbours()[:, 1]] - E[g.neighbours()[:, 0]]
        assert g.step_deg == pytest.approx(10.0)
        assert np.any(np.isclose(d[:, 2], 355))  # gamma wraps 355 -> 0
        assert not np.any(np.isclose(np.abs(d[:, 0]), 80))  # 85 and 5 are 80 deg apart
        assert np.any(np.isclose(np.abs(d[:, 0]), 350)) == (name == "T")  # the seam 5 <-> 355


def test_so3_grid_duplicates_are_one_rotation():
    g = so3_grid(30)
    rep = g.distinct
    assert np.all(rep <= np.arange(len(g))) and np.all(rep[rep] == rep)
    assert np.allclose(g.matrices, g.matrices[rep], atol=1e-8)
    # (a, b, g) and (a + 180, 180 - b, g + 180) are one rotation: about half the grid repeats.
    assert len(np.unique(rep)) < 0.5 * len(g)
    assert np.all(np.isin(g.neighbours(), np.unique(rep)))


def test_random_so3_is_reproducible_and_uniform():
    a, b = random_so3(4000, seed=1), random_so3(4000, seed=1)
    assert np.array_equal(a.matrices, b.matrices)
    assert not np.array_equal(a.matrices, random_so3(4000, seed=2).matrices)
    # Haar measure: the rotation angle has density (1 - cos w) / pi, mean pi/2 + 2/pi
    from sarr_viz.symmetry import rotation_angle

    w = rotation_angle(a.matrices)
    assert abs(w.mean() - (np.pi / 2 + 2 / np.pi)) < 0.03
    nb = a.neighbours(k=6)  # no step: each pose's 6 nearest
    assert np.bincount(nb.ravel(), minlength=len(a)).min() >= 6
    with pytest.raises(InputError):
        random_so3(0)


def test_custom_grid_ranges_and_make_grid():
    g = euler_grid(alpha=(0, 90, 30), beta=(-30, 31, 30), gamma=(0, 360, 90))
    assert len(g) == 3 * 3 * 4
    assert g.periodic == (False, False, True)
    with pytest.raises(InputError, match="alpha"):
        euler_grid(alpha=(10, 10, 5))
    assert len(make_grid("T")) == 1296 and len(make_grid("so3", step=30)) == 1728
    assert len(make_grid("random", n=10)) == 10
    with pytest.raises(InputError, match="unknown rotation space"):
        make_grid("T3")
    c = make_grid("euler:0:90:30,-30:31:30,0:360:90")
    assert np.allclose(c.euler, g.euler) and c.periodic == (False, False, True)
    with pytest.raises(InputError, match="beta"):
        make_grid("euler:0:90:30,x:1:1,0:360:90")


def test_check_runs_on_a_custom_space():
    from sarr_viz.analysis import check

    r = check("III", "euler:5:90:10,-20:21:10,0:360:5")
    assert len(r.grid) == 9 * 5 * 72 and r.holds["P1"] and r.holds["P2"] and r.holds["P4"]


@pytest.mark.parametrize("space,step", [("T", 0), ("T1", 0.25), ("T", 7), ("so3", 0), ("so3", 0.5), ("so3", 1), ("so3", 7),
                                        ("so3", 180), ("so3", float("nan")), ("T2", float("inf")), ("so3", -10)])
def test_bad_steps_are_refused_in_one_place(space, step):
    # No silent fallback to the default for 0, no unbounded grid for tiny steps (issue 13.14).
    with pytest.raises(InputError, match=f"grid step {step:g} deg.*\\[") as err:
        make_grid(space, step=step)
    assert "\n" not in str(err.value)


def test_good_steps_and_their_sizes():
    assert len(make_grid("so3", step=2)) == 180**3  # the finest SO(3) grid accepted
    assert len(make_grid("T", step=0.5)) == 18 * 720
    assert len(make_grid("T1", step=90)) == 9 * 4
    assert check_step("random", 0) == 0.0  # spaces without a step are not judged
    assert check_step("so3", None) is None
    with pytest.raises(InputError, match="over the 6,000,000"):
        make_grid("euler:0:360:0.1,0:180:0.1,0:360:10")
    with pytest.raises(InputError, match="got 0"):
        random_so3(0)
