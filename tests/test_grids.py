"""Rotation grids: T1, T2, T, SO(3) Euler grids, random SO(3), custom ranges."""

from __future__ import annotations

import numpy as np
import pytest

from sarr_viz.errors import InputError
from sarr_viz.grids import euler_grid, make_grid, random_so3, so3_grid, tless_grid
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


def test_neighbours_wrap_on_periodic_axes():
    g = tless_grid("T1")
    pairs = g.neighbours()
    d = g.euler_deg[pairs[:, 1]] - g.euler_deg[pairs[:, 0]]
    # gamma wraps 355 -> 0; alpha does not wrap (85 -> 5 is not a neighbour)
    assert np.any(np.isclose(d[:, 2], -355))
    assert not np.any(np.isclose(d[:, 0], -80))
    # every pair differs along one axis by one step
    step = np.abs(np.where(np.isclose(d, -355), 5, d))
    assert np.all((np.isclose(step, 0) | np.isclose(step, 5) | np.isclose(step, 10)).all(axis=1))
    s = so3_grid(30)
    assert len(s.neighbours()) == 3 * len(s)  # three axes, all periodic


def test_random_so3_is_reproducible_and_uniform():
    a, b = random_so3(4000, seed=1), random_so3(4000, seed=1)
    assert np.array_equal(a.matrices, b.matrices)
    assert not np.array_equal(a.matrices, random_so3(4000, seed=2).matrices)
    # Haar measure: the rotation angle has density (1 - cos w) / pi, mean pi/2 + 2/pi
    from sarr_viz.symmetry import rotation_angle

    w = rotation_angle(a.matrices)
    assert abs(w.mean() - (np.pi / 2 + 2 / np.pi)) < 0.03
    assert len(a.neighbours()) == 0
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
