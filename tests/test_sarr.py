"""SARR and canonicalization, judged by the properties of SPEC §4 on many rotations."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sarr_viz import grids, sarr
from sarr_viz import symmetry as S

from .conftest import random_rotations

# Classes and spaces where SPEC §3 says P1/P2 hold on all of SO(3).
SO3_CLASSES = [c.name for c in S.TLESS_CLASSES.values()] + [c.name for c in S.ITODD_CLASSES.values()] + [
    "CUBOID", "CUB_XY", "CYLINDER", "TORUS", "SPHERE"]
FAILING = ["CUB_XZ", "CUB_YZ", "CUBE"]


def _angle_deg(A, B):
    return np.degrees(S.rotation_angle(np.einsum("...ji,...jk->...ik", A, B)))


def _p1_deg(R, sym):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.degrees(S.visual_distance(R, sarr.canonicalize(R, sym), sym))


quaternions = st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4).filter(
    lambda q: sum(x * x for x in q) > 1e-3)


def _quat_to_matrix(q):
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(np.asarray(q) / np.linalg.norm(q)).as_matrix()


# ---------------------------------------------------------------- Euler helpers

def test_euler_matches_scipy_and_round_trips():
    from scipy.spatial.transform import Rotation

    R = random_rotations(5000, seed=11)
    ang = sarr.matrix_to_euler(R)
    assert np.allclose(ang, Rotation.from_matrix(R).as_euler("XYZ"), atol=1e-10)
    assert np.allclose(sarr.euler_to_matrix(ang), R, atol=1e-12)
    assert np.allclose(sarr.euler_to_matrix(ang), Rotation.from_euler("XYZ", ang).as_matrix(), atol=1e-12)


@pytest.mark.parametrize("gimbal", ["alpha", "gamma"])
def test_euler_at_gimbal_lock_reconstructs(gimbal):
    a = np.radians(np.arange(0, 360, 15.0))
    for beta in (math.pi / 2, -math.pi / 2):
        E = np.stack([a, np.full_like(a, beta), a[::-1]], -1)
        R = sarr.euler_to_matrix(E)
        back = sarr.matrix_to_euler(R, gimbal=gimbal)
        assert np.allclose(sarr.euler_to_matrix(back), R, atol=1e-12)
        assert np.all(back[:, 2 if gimbal == "alpha" else 0] == 0)


def test_shapes_are_batched_and_bad_shapes_raise():
    R = random_rotations(24, seed=3).reshape(2, 3, 4, 3, 3)
    assert sarr.forward(R, "II").shape == (2, 3, 4, 2, 3)
    assert sarr.canonicalize(R, "II").shape == R.shape
    assert sarr.inverse(sarr.forward(R, "II"), "II").shape == R.shape
    with pytest.raises(ValueError, match=r"\(5, 3\)"):
        sarr.forward(np.zeros((5, 3)), "II")
    with pytest.raises(ValueError, match=r"\(5, 3, 2\)"):
        sarr.inverse(np.zeros((5, 3, 2)), "II")


# ---------------------------------------------------------------- P1 / P2 / P3 on SO(3)

@pytest.mark.parametrize("sym", SO3_CLASSES)
@pytest.mark.parametrize("seed", [0, 1])
def test_p1_p2_p3_on_random_so3(sym, seed):
    R = random_rotations(4000, seed=seed)
    Rc = sarr.canonicalize(R, sym)
    # P1: the canonic pose looks the same.
    assert _p1_deg(R, sym).max() < 1e-4
    # P2: SARR (and so the canonic pose) is invariant under every group element.
    S0 = sarr.forward(R, sym)
    for g in S.symmetry_group(sym).sample(8)[:30]:
        assert np.abs(sarr.forward(R @ g, sym) - S0).max() < 1e-9
        assert _angle_deg(sarr.canonicalize(R @ g, sym), Rc).max() < 1e-6
    # P3: idempotence.
    assert _angle_deg(sarr.canonicalize(Rc, sym), Rc).max() < 1e-6
    # canonicalize == inverse(forward) where nu is not near its singular set.
    E = sarr.matrix_to_euler(R)
    ok = (np.abs(np.cos(E[:, 0])) > 1e-3) & (np.abs(np.cos(E[:, 1])) > 1e-3)
    assert _angle_deg(sarr.inverse(S0, sym)[ok], Rc[ok]).max() < 1e-4


@settings(max_examples=150, deadline=None)
@given(q=quaternions, sym=st.sampled_from(SO3_CLASSES))
def test_p1_p2_hypothesis(q, sym):
    R = _quat_to_matrix(q)
    assert _p1_deg(R, sym) < 1e-4
    S0 = sarr.forward(R, sym)
    # Next to gimbal lock the Euler angles carry about 1e-16 / cos(beta) of rounding.
    tol = 1e-9 + 1e-15 / max(float(np.hypot(R[0, 0], R[0, 1])), 1e-9)
    for g in S.symmetry_group(sym).sample(6)[:24]:
        assert np.abs(sarr.forward(R @ g, sym) - S0).max() < tol


@pytest.mark.parametrize("sym", FAILING)
def test_known_failures_are_reported_and_measured(sym):
    R = random_rotations(3000, seed=5)
    sarr._WARNED.discard(S.parse_kappa(sym))
    with pytest.warns(RuntimeWarning, match="does not hold on SO\\(3\\)"):
        sarr.canonicalize(R, sym)
    assert S.known_failure(S.parse_kappa(sym))
    # The failure is real, and large: some pose more than 30 degrees off its canonic pose.
    assert _p1_deg(R, sym).max() > 30.0


@pytest.mark.parametrize("sym", ["CUB_XZ", "CUB_YZ"])
def test_frame_change_fixes_cub_xz_and_yz(sym):
    R = random_rotations(3000, seed=6)
    Rc = sarr.canonicalize(R, sym, frame_change=True)
    assert np.degrees(S.visual_distance(R, Rc, sym)).max() < 1e-4
    for g in S.symmetry_group(sym).elements:
        assert _angle_deg(sarr.canonicalize(R @ g, sym, frame_change=True), Rc).max() < 1e-6


# ---------------------------------------------------------------- grids, boundaries, singular sets

@pytest.mark.parametrize("sym", SO3_CLASSES)
def test_p1_p3_on_grids_including_boundaries_and_singular_poses(sym):
    for grid in (grids.tless_grid("T"), grids.so3_grid(15.0)):
        R = grid.matrices
        assert _p1_deg(R, sym).max() < 1e-4, grid.name
        Rc = sarr.canonicalize(R, sym)
        assert _angle_deg(sarr.canonicalize(Rc, sym), Rc).max() < 1e-6, grid.name


def test_so3_grid_contains_the_singular_poses():
    E = grids.so3_grid(15.0).euler_deg
    assert np.any(np.isclose(E[:, 0], 90)) and np.any(np.isclose(E[:, 1], 90)) and np.any(np.isclose(E[:, 1], -90))


@pytest.mark.parametrize("sym", ["II", "III", "itodd:VIII"])
def test_boundary_poses_snap_to_the_lower_end(sym):
    # gamma exactly on the symmetry boundary (180 deg for class II) and a hair below it.
    k = S.parse_kappa(sym)[2]
    P = 2 * math.pi / k
    g = np.array([P, P - 1e-13, P + 1e-13, 2 * P, 0.0])
    E = np.stack([np.full_like(g, 0.3), np.full_like(g, 0.1), g], -1)
    Ec = sarr.canonicalize_euler(E, sym)
    assert np.allclose(Ec[:, 2], 0.0, atol=1e-12)
    R = sarr.euler_to_matrix(E)
    Rc = sarr.canonicalize(R, sym)
    assert _angle_deg(Rc, Rc[[-1]]).max() < 1e-6


@pytest.mark.parametrize("sym", ["itodd:II", "CUBOID", "itodd:IX", "CUB_XY"])
def test_p1_on_nu_singular_set_and_gimbal_lock(sym):
    # alpha = 90 deg makes nu_alpha = 0; beta = +-90 deg is gimbal lock.
    a = np.radians([90.0, 270.0, -90.0, 90.0 + 1e-12, 37.0])
    b = np.radians([0.0, 90.0, -90.0, 45.0, 90.0])
    E = np.array(np.meshgrid(a, b, np.radians(np.arange(0, 360, 30.0)), indexing="ij")).reshape(3, -1).T
    R = sarr.euler_to_matrix(E)
    assert _p1_deg(R, sym).max() < 1e-4
    assert np.isfinite(sarr.forward(R, sym)).all()
    Rc = sarr.canonicalize(R, sym)
    assert _angle_deg(sarr.canonicalize(Rc, sym), Rc).max() < 1e-6


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("sym", ["II", "itodd:II", "V", "itodd:IX"])
def test_p5_finite_for_float32_float64_and_off_so3_inputs(dtype, sym):
    rng = np.random.default_rng(7)
    R = np.concatenate([random_rotations(500, 8), grids.so3_grid(30.0).matrices])
    R_off = (R + rng.normal(scale=1e-4, size=R.shape)).astype(dtype)
    out = sarr.forward(R_off, sym)
    Rc = sarr.canonicalize(R_off, sym)
    assert out.dtype == dtype and Rc.dtype == dtype
    assert np.isfinite(out).all() and np.isfinite(Rc).all()
    assert np.isfinite(sarr.inverse(out, sym)).all()
    tol = 0.1 if dtype == np.float32 else 0.05
    assert _p1_deg(sarr.project_to_so3(R_off.astype(np.float64)), sym).max() < tol


def test_erratum_4_raw_nu_is_invariant_clamped_nu_is_not():
    """SPEC §3 erratum 4: nu from the raw Euler angle (our choice) vs the clamped alpha|C."""
    sym = "itodd:II"  # kappa 2,2,2
    R = random_rotations(2000, seed=9)
    Rx_pi = np.diag([1.0, -1.0, -1.0])
    raw = np.abs(sarr.forward(R @ Rx_pi, sym) - sarr.forward(R, sym)).max()

    def clamped(Rm):
        E = sarr.matrix_to_euler(Rm)
        a, b, g = E[:, 0], E[:, 1], E[:, 2]
        ac, bc = np.mod(a, np.pi), np.mod(b, np.pi)
        nu_a, nu_b = np.cos(ac), np.cos(bc)
        return np.stack([np.sin(2 * a), np.sin(2 * b) * nu_a, np.sin(2 * g) * nu_a * nu_b], -1)

    broken = np.abs(clamped(R @ Rx_pi) - clamped(R)).max()
    assert raw < 1e-9
    assert broken > 0.5


def test_class_v_fold_resolves_the_paper_counterexample():
    # V(180, 0, 180) looks like V(0, 180, 0) (section 3.7); with the fold both get one SARR.
    E = np.radians([[180.0, 0.0, 180.0], [0.0, 180.0, 0.0]])
    R = sarr.euler_to_matrix(E)
    out = sarr.forward(R, "V")
    assert np.abs(out[0] - out[1]).max() < 1e-9
    assert S.visual_distance(R[0], R[1], "V") < 1e-9


# ---------------------------------------------------------------- where the canonic angles jump

@pytest.mark.parametrize("sym", ["II", "III", "IV", "V", "itodd:II", "itodd:IX", "itodd:VII", "CUB_XY"])
def test_symmetry_boundaries_are_where_the_canonic_angles_jump(sym):
    """The one boundary rule (plot and explorer) against canonicalize_euler scanned along each axis."""
    lo, hi = (0.0, -180.0, 0.0), (360.0, 180.0, 360.0)
    found = {}
    for axis in range(3):
        t = np.radians(np.arange(lo[axis] + 0.25, hi[axis], 0.5))  # never on a boundary itself
        E = np.tile([0.3, 0.1, 0.2], (len(t), 1))  # alpha in [0, pi): no class-V fold while beta varies
        E[:, axis] = t
        c = np.degrees(sarr.canonicalize_euler(E, sym)[:, axis])
        d = np.abs(np.diff(c)) % 360.0
        jumps = np.flatnonzero(np.minimum(d, 360.0 - d) > 1.0)  # a full turn's wrap 360 -> 0 is no jump
        found[axis] = np.degrees(t[jumps]) + 0.25  # within 0.25 deg of the jump
    listed = sarr.symmetry_boundaries(sym, lo, hi, closed=False)
    for axis in range(3):
        assert len(listed[axis]) == len(found[axis]) and np.allclose(listed[axis], found[axis], atol=0.25), axis
    # A closed range adds the boundaries on its ends; a narrower one keeps what lies inside.
    closed = sarr.symmetry_boundaries(sym, lo, hi)
    assert closed[2] == (sorted({0.0, 360.0} | set(listed[2])) if listed[2] else [])
    a0, a1 = (10.0, -20.0, 100.0), (300.0, 20.0, 200.0)
    inner = sarr.symmetry_boundaries(sym, a0, a1)
    assert inner == {a: [v for v in listed[a] if a0[a] <= v <= a1[a]] for a in range(3)}


# ---------------------------------------------------------------- edge bands at the tolerances

def _boundary_angles(k: float) -> list[float]:
    """Where one Euler angle's canonic interval ends, and where the snapping threshold sits."""
    vals = [0.0, math.pi / 2, math.pi, -math.pi / 2, 2 * math.pi]
    if math.isfinite(k) and k > 1:
        P = 2 * math.pi / k
        vals += [j * P for j in range(-1, int(k) + 1)]
    return vals


_SNAP = sarr._SNAP_TOL[False]
_LOCK = sarr._GIMBAL_TOL[False]
_OFFSETS = [1e-10, -1e-10, 1e-8, -1e-8, 1e-6, -1e-6]


def _edge_values(k: float, axis: int) -> list[float]:
    """Boundaries (offset 0 too) and thresholds (offsets only), each +-1e-10, 1e-8, 1e-6 rad."""
    exact = _boundary_angles(k)
    thresholds = [v - _SNAP for v in exact]  # the snapping threshold below each boundary's upper end
    if axis == 0:
        thresholds += [math.pi - _SNAP, 2 * math.pi - _SNAP]  # the class-V fold's ends
    if axis == 1:  # gimbal lock, its threshold and where the fold changes its rule next to it
        for s in (1.0, -1.0):
            exact.append(s * math.pi / 2)
            thresholds += [s * (math.pi / 2 - t) for t in (_LOCK, sarr._FOLD_NEAR_LOCK[False])]
            thresholds += [s * (math.pi / 2 + t) for t in (_LOCK, sarr._FOLD_NEAR_LOCK[False])]
    return [v + o for v in exact for o in [0.0, *_OFFSETS]] + [v + o for v in thresholds for o in _OFFSETS]


# One class per distinct kappa where P1/P2 hold on SO(3).
_EDGE_CLASSES = list({S.parse_kappa(c): c for c in SO3_CLASSES}.values())


@st.composite
def _edge_pose(draw):
    sym = draw(st.sampled_from(_EDGE_CLASSES))
    kappa = S.parse_kappa(sym)
    angles = []
    for axis in range(3):
        if draw(st.integers(0, 3)) > 0:  # an edge value three times in four
            angles.append(draw(st.sampled_from(_edge_values(kappa[axis], axis))))
        else:
            angles.append(draw(st.floats(-math.pi, 2 * math.pi, allow_nan=False)))
    return sym, np.array(angles)


@settings(max_examples=2000, deadline=None, derandomize=True)
@given(case=_edge_pose())
def test_p1_p2_p3_on_the_tolerance_bands(case):
    """Issue 13.2: within 1e-10..1e-6 rad of every boundary, snapping and gimbal threshold,
    R and R @ g get the same SARR (no flipped signs) and the canonic pose stays equivalent."""
    sym, E = case
    R = sarr.euler_to_matrix(E)
    S0 = sarr.forward(R, sym)
    assert np.isfinite(S0).all()
    for g in S.symmetry_group(sym).sample(6)[:24]:
        # Next to gimbal lock the Euler angles themselves carry 1e-16 / cos(beta) of rounding.
        assert np.abs(sarr.forward(R @ g, sym) - S0).max() < 1e-6, (sym, np.degrees(E), g.round(3))
    assert _p1_deg(R, sym) < 1e-4
    Rc = sarr.canonicalize(R, sym)
    assert _angle_deg(sarr.canonicalize(Rc, sym), Rc) < 1e-4
    assert np.abs(sarr.forward(Rc, sym) - S0).max() < 1e-6


@pytest.mark.parametrize("sym", ["V", "itodd:V"])
def test_class_v_fold_next_to_gimbal_lock_is_consistent(sym):
    """The fold's alpha test is ill-conditioned next to gimbal lock (alpha carries 1e-16 / cos
    beta of rounding): there R and R @ Ry(pi) must still get one SARR."""
    Ry_pi = S.axis_rotation(1, math.pi)
    a = [0.0, math.pi, -math.pi, 0.7, 4.0] + [t + o for t in (math.pi - _SNAP, 2 * math.pi - _SNAP) for o in (1e-10, -1e-10)]
    # Locked (cos beta < 1e-9), just either side of the lock threshold, and unlocked; not on
    # the threshold itself, where a 1e-16 rounding of cos(beta) decides (for every class).
    lock, near = _LOCK, sarr._FOLD_NEAR_LOCK[False]
    b = np.array([math.pi / 2 - d for d in (1e-10, lock - 1e-10, lock + 1e-10, 3e-9, 1e-8, 1e-7, 1e-6, near - 1e-10, near + 1e-10)])
    b = np.concatenate([b, -b, math.pi - b, b - math.pi])
    g = np.radians(np.arange(0.0, 360.0, 30.0))
    E = np.array(np.meshgrid(a, b, g, indexing="ij")).reshape(3, -1).T
    R = sarr.euler_to_matrix(E)
    # And a pose whose cos(beta) rounds to either side of the lock threshold (found by
    # hypothesis): the fold must take the extraction's lock decision, not cos of the angle.
    R = np.concatenate([R, _quat_to_matrix([1.0, 0.0, 1.0, 1e-9])[None]])
    diff = np.abs(sarr.forward(R @ Ry_pi, sym) - sarr.forward(R, sym)).reshape(len(R), 6).max(axis=1)
    assert diff.max() < 1e-6, R[np.argmax(diff)]
    assert _p1_deg(R, sym).max() < 1e-4
    Ec = sarr.matrix_to_canonical_euler(R, sym)
    assert np.allclose(sarr.euler_to_matrix(Ec), sarr.canonicalize(R, sym), atol=1e-12)


# ---------------------------------------------------------------- P4 continuity on T

@pytest.mark.parametrize("cls", list(S.TLESS_CLASSES))
def test_p4_continuity_on_t(cls):
    sym = S.TLESS_CLASSES[cls]
    grid = grids.tless_grid(sym.space)
    pairs = grid.neighbours()
    R = grid.matrices
    out = sarr.forward(R, sym).reshape(len(R), 6)
    d = S.visual_distance(R[pairs[:, 0]], R[pairs[:, 1]], sym)
    diff = np.linalg.norm(out[pairs[:, 0]] - out[pairs[:, 1]], axis=1)
    ok = d > 1e-6
    L = diff[ok] / d[ok]
    finite_k = [k for k in sym.kappa if math.isfinite(k)]
    # Neighbours straddling the symmetry boundary are among the pairs (gamma 355 -> 0 wraps).
    gam = np.sort(grid.euler_deg[pairs][:, :, 2], axis=1)
    assert np.any(np.isclose(gam[:, 0], 0.0) & np.isclose(gam[:, 1], 355.0))
    assert L.max() <= 1.05 * max(finite_k)
    # Visually identical poses never get different values (those would be infinite ratios).
    assert np.all(diff[~ok] < 1e-9)


# ---------------------------------------------------------------- torch twin
# The numpy tests above run without torch; each torch test skips on its own where it is absent.


@pytest.mark.parametrize("sym", ["II", "IV", "V", "itodd:II", "itodd:IX", "itodd:VII", "CUB_XY"])
def test_torch_matches_numpy_and_has_finite_gradients(sym):
    torch = pytest.importorskip("torch")
    R = np.concatenate([random_rotations(2000, 12), grids.so3_grid(30.0).matrices])
    Rt = torch.tensor(R, dtype=torch.float64, requires_grad=True)
    out_t = sarr.forward(Rt, sym)
    assert isinstance(out_t, torch.Tensor)
    assert np.abs(out_t.detach().numpy() - sarr.forward(R, sym)).max() < 1e-6
    assert np.abs(sarr.canonicalize(Rt.detach(), sym).numpy() - sarr.canonicalize(R, sym)).max() < 1e-6
    S_np = sarr.forward(R, sym)
    assert np.abs(sarr.inverse(torch.tensor(S_np), sym).numpy() - sarr.inverse(S_np, sym)).max() < 1e-6
    out_t.square().sum().backward()
    assert torch.isfinite(Rt.grad).all()


def test_torch_float32_and_cuda_when_available():
    torch = pytest.importorskip("torch")
    R64 = random_rotations(100, 13)
    R = torch.tensor(R64, dtype=torch.float32)
    S32 = sarr.forward(R, "II")
    assert S32.dtype == torch.float32 and sarr.canonicalize(R, "II").dtype == torch.float32
    # Single precision gives the float64 values to single-precision accuracy, round trip included.
    assert np.abs(S32.double().numpy() - sarr.forward(R64, "II")).max() < 1e-5
    R_c = sarr.canonicalize(R64, "II")
    assert np.abs(sarr.inverse(S32, "II").double().numpy() - R_c).max() < 1e-4
    if torch.cuda.is_available():
        Rc = sarr.canonicalize(R.cuda(), "II")
        assert Rc.is_cuda
        assert torch.allclose(Rc.cpu(), sarr.canonicalize(R, "II"), atol=1e-5)


def _away_from_the_singular_sets(sym, n=8, margin=0.1):
    """``n`` random rotations at least ``margin`` rad from gimbal lock, nu = 0, the class-V fold
    and every canonical interval's ends (where the maps branch)."""
    kappa = S.parse_kappa(sym)
    R = random_rotations(4000, seed=21)
    E = sarr.matrix_to_euler(R, gimbal=sarr.gimbal_axis(kappa))
    C = sarr.matrix_to_canonical_euler(R, sym)
    ok = (np.abs(np.cos(E[:, 1])) > margin) & (np.abs(np.cos(E[:, 0])) > margin) & (np.abs(np.sin(E[:, 0])) > margin)
    for axis, k in enumerate(kappa):
        if math.isfinite(k):
            P = 2 * math.pi / k
            ok &= (C[:, axis] > margin / k) & (C[:, axis] < P - margin / k)
    assert ok.sum() >= n
    return R[ok][:n]


@pytest.mark.parametrize("sym", ["II", "IV", "V", "itodd:II", "itodd:IX", "CUB_XY"])
def test_gradcheck_forward_inverse_canonicalize(sym):
    """torch.autograd.gradcheck (float64) of the core maps, away from where they branch."""
    torch = pytest.importorskip("torch")
    R = torch.tensor(_away_from_the_singular_sets(sym), dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda M: sarr.forward(M, sym), (R,))
    assert torch.autograd.gradcheck(lambda M: sarr.canonicalize(M, sym), (R,))
    Sv = sarr.forward(R.detach(), sym).clone().requires_grad_(True)
    assert torch.autograd.gradcheck(lambda X: sarr.inverse(X, sym), (Sv,))
    E = sarr.matrix_to_euler(R.detach()).clone().requires_grad_(True)
    assert torch.autograd.gradcheck(lambda A: sarr.forward_from_euler(A, sym), (E,))
