"""The harmonic embedding (SPEC §9): P1, P2, P4, P6 for every group, torch parity and gradients."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sarr_viz import harmonic as H
from sarr_viz.errors import SymmetryError
from sarr_viz.grids import so3_grid
from sarr_viz.groups import group_distance, rotation_angle
from sarr_viz.symmetry import ALL_CLASSES, resolve_group

from .conftest import REPO, random_rotations

NAMED = [f"C{n}" for n in range(2, 13)] + [f"D{n}" for n in range(2, 13)] + ["T", "O", "I", "Cinf", "Dinf", "SO3"]
_FRAMES = Rotation.random(3, random_state=11).as_rotvec()
FRAMED = [f"{g}@{','.join(f'{v:.6f}' for v in f)}" for g in NAMED for f in _FRAMES]
CLASSES = sorted(ALL_CLASSES)
ALL_CASES = ["C1", "C1@0.3,-0.2,1.1", *NAMED, *FRAMED, *CLASSES]
EXPECTED_DIM = {"C": lambda n: 9 if n == 1 else 2 * n + 4, "D": lambda n: 2 * n + 1}
FIXED_DIM = {"T": 7, "O": 9, "I": 13, "Cinf": 3, "Dinf": 5, "SO3": 0}


def _special_poses(group) -> np.ndarray:
    """Identity, the group's own elements, gimbal-lock and 90-degree poses, and their products."""
    euler = np.radians([[0, 90, 0], [0, -90, 0], [90, 0, 0], [90, 90, 90], [180, 0, 180], [0, 180, 0], [45, 90, -30]])
    E = Rotation.from_euler("XYZ", euler).as_matrix()
    G = group.sample(8)[:24]
    return np.concatenate([np.eye(3)[None], G, E, np.einsum("aij,bjk->abik", E, G[:6]).reshape(-1, 3, 3)])


def _pairs_1deg(R: np.ndarray, seed: int) -> np.ndarray:
    axes = np.random.default_rng(seed).normal(size=(len(R), 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    return Rotation.from_rotvec(axes * math.radians(1.0)).as_matrix() @ R


def _max_band(spec: str) -> int:
    return max(H.embedding_info(spec).bands, default=0)


# --------------------------------------------------------------------------------------
# The harmonics and the ring term against their definitions


def test_real_sph_harm_matches_scipy():
    from scipy.special import sph_harm_y

    P = random_rotations(300, seed=1)[:, :, 0]
    P[:2] = [[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]  # the poles
    theta, phi = np.arccos(np.clip(P[:, 2], -1, 1)), np.arctan2(P[:, 1], P[:, 0]) % (2 * np.pi)
    for deg in [*range(0, 13), 17, 23]:
        ref = []
        for m in range(-deg, deg + 1):
            c = sph_harm_y(deg, abs(m), theta, phi) * (-1) ** abs(m)
            ref.append(c.real if m == 0 else math.sqrt(2.0) * (c.imag if m < 0 else c.real))
        np.testing.assert_allclose(H.real_sph_harm(deg, P), np.stack(ref, -1), atol=1e-12, err_msg=f"band {deg}")


@pytest.mark.parametrize("spec", ["C3", "C4@0.2,0.4,-0.1", "D5", "D6@1,2,3", "T@0.5,0.1,-0.7", "O", "I@-1,0.4,0.2", "Cinf", "Dinf"])
def test_encode_is_the_point_sum_of_spec_9(spec):
    """``h_G = concat_c s_c sum_p w_p Y_l(R p)``: the ring's closed form included (for even n its
    ring sum carries an extra axis-only part, removed in the embedding)."""
    R = random_rotations(200, seed=2)
    info = H.embedding_info(spec)
    h = H.encode(R, spec)
    for comp, sl, P, w in zip(info.components, info.slices, info.points, info.weights):
        direct = np.einsum("bkm,k->bm", H.real_sph_harm(comp.band, np.einsum("bij,kj->bki", R, P)), w)
        block = h[:, sl] / comp.scale
        if comp.ring is not None and comp.band % 2 == 0:
            # The ring's band-n sum minus its zonal (axis-only, m = 0 about the axis) part, which
            # is orthogonal to the sectoral part the embedding keeps.
            zonal = H.real_sph_harm(comp.band, R @ comp.ring[:, 2])
            direct = direct - ((direct * zonal).sum(1) / (zonal * zonal).sum(1))[:, None] * zonal
        # The closed form equals the point sum up to one positive factor per component.
        ratio = np.linalg.norm(direct, axis=1) / np.linalg.norm(block, axis=1)
        np.testing.assert_allclose(ratio, ratio[0], rtol=1e-9)
        np.testing.assert_allclose(block * ratio[:, None], direct, atol=1e-9)


# --------------------------------------------------------------------------------------
# P1, P2, P4, P6 for every group


@pytest.mark.parametrize("spec", ALL_CASES)
def test_properties(spec):
    group = resolve_group(spec, prefer="group")
    d = H.dim(group)
    R = np.concatenate([random_rotations(600, seed=3), _special_poses(group)])
    h = H.encode(R, group)
    assert h.shape == (len(R), d)
    if d == 0:  # SO3: every rotation is equivalent
        assert np.allclose(H.decode(h, group), np.eye(3))
        return
    np.testing.assert_allclose(np.linalg.norm(h, axis=1), 1.0, atol=1e-12)
    # P1: the decoded pose looks the same (the grid's own poses and symmetric poses included).
    Rd = H.decode(h, group)
    err = np.degrees(group_distance(Rd, R, group))
    assert err.max() < 1e-4, f"{spec}: P1 off by {err.max():.3g} deg"
    # P2: invariant under every element (a dense sample of a continuous group).
    for g in group.sample(36):
        assert np.abs(H.encode(R @ g, group) - h).max() < 1e-9
    # P4: the Lipschitz constant w.r.t. d_G is finite and at most the largest band (|h| = 1).
    lip = np.nanmax(H.distance_ratios(R, _pairs_1deg(R, 4), group))
    assert 0.0 < lip <= _max_band(spec) + 1e-6
    # P6: positive injectivity margin on 1-deg pairs, random pairs and grid pairs.
    grid = so3_grid(60.0).matrices
    i, j = np.triu_indices(len(grid), 1)
    far = random_rotations(3000, seed=5)
    margins = [
        np.nanmin(H.distance_ratios(R, _pairs_1deg(R, 4), group)),
        np.nanmin(H.distance_ratios(far, random_rotations(3000, seed=6), group)),
        np.nanmin(H.distance_ratios(grid[i], grid[j], group)),
    ]
    assert min(margins) > 0.1, f"{spec}: injectivity margins {margins}"


def test_dims_and_names():
    for spec in ["C1", *NAMED, *CLASSES]:
        g = resolve_group(spec, prefer="group")
        want = FIXED_DIM[g.kind] if g.kind in FIXED_DIM else EXPECTED_DIM[g.kind](g.n)
        assert H.dim(spec) == want, spec
        names = H.component_names(spec)
        assert len(names) == want and len(set(names)) == want
    assert H.component_names("O") == [f"l4 m{m}" for m in range(-4, 5)]
    assert H.component_names("C1")[:4] == ["l1#1 m-1", "l1#1 m0", "l1#1 m1", "l1#2 m-1"]
    assert H.dim("SO3") == 0 and H.encode(np.eye(3), "SO3").shape == (0,)


def test_point_sets_are_fixed_by_the_group():
    """Each component's weighted point set is mapped onto itself by every element (P2 exactly);
    for even bands ``p`` and ``-p`` are the same point (``Y_l(-p) = Y_l(p)``)."""
    for spec in ["T@0.5,0.1,-0.7", "O", "I@1,2,3", "C5@0.3,0.3,0.3", "C6", "D4", "D7@1,0,1", "Cinf@0.1,0.2,0.3", "Dinf"]:
        group = resolve_group(spec, prefer="group")
        info = H.embedding_info(spec)
        for band, P, w in zip(info.bands, info.points, info.weights):
            if band % 2 == 0:
                P, w = np.concatenate([P, -P]), np.concatenate([w, w])
            for g in group.sample(12):
                dist = np.linalg.norm((P @ g.T)[:, None] - P[None], axis=-1)
                assert dist.min(1).max() < 1e-9, spec
                np.testing.assert_allclose(w[dist.argmin(1)], w)


@pytest.mark.slow
@pytest.mark.parametrize("spec", ["C1", *NAMED, *[f for f in FRAMED if f.startswith(("C7", "D5", "T", "O", "I"))], *CLASSES])
def test_round_trip_100k(spec):
    """100k rotations for a few groups (one of each kind), 5k for the other 60-odd."""
    n = 100_000 if spec in ("C1", "C7", "D12", "O", "I", "Dinf") else 5_000
    R = random_rotations(n, seed=7)
    err = np.degrees(group_distance(H.decode(H.encode(R, spec), spec), R, resolve_group(spec, prefer="group")))
    assert err.max() < 1e-4


# --------------------------------------------------------------------------------------
# Decoding


def test_decode_returns_the_member_nearest_the_identity():
    for spec in ["D6@0.4,0.1,0.2", "O", "C4", "Dinf"]:
        group = resolve_group(spec, prefer="group")
        R = random_rotations(300, seed=8)
        Rd = H.decode(H.encode(R, group), group)
        to_identity = group_distance(np.broadcast_to(np.eye(3), Rd.shape), Rd, group)
        np.testing.assert_allclose(rotation_angle(Rd), to_identity, atol=1e-9)
        np.testing.assert_allclose(Rd @ Rd.transpose(0, 2, 1), np.broadcast_to(np.eye(3), Rd.shape), atol=1e-12)
        assert np.all(np.linalg.det(Rd) > 0)


def test_decode_off_the_image():
    """Scale does not matter; small noise moves the pose by about noise / margin; NaN stays NaN."""
    for spec in ["I", "C6", "D3", "C1"]:
        group = resolve_group(spec, prefer="group")
        R = random_rotations(500, seed=9)
        h = H.encode(R, group)
        np.testing.assert_allclose(H.decode(3.0 * h, group), H.decode(h, group), atol=1e-9)
        noise = np.random.default_rng(0).normal(size=h.shape) * 0.01
        err = group_distance(H.decode(h + noise, group), R, group)
        assert np.degrees(err).max() < 10.0
        bad = h.copy()
        bad[0, 0] = np.nan
        out = H.decode(bad, group)
        assert np.isnan(out[0]).all() and np.isfinite(out[1:]).all()


def test_shapes_and_errors():
    R = random_rotations(6, seed=1).reshape(2, 3, 3, 3)
    assert H.encode(R, "D6").shape == (2, 3, 13)
    assert H.decode(H.encode(R, "D6"), "D6").shape == (2, 3, 3, 3)
    assert H.encode(R.astype(np.float32), "O").dtype == np.float32
    with pytest.raises(ValueError, match=r"\(\.\.\., 3, 3\)"):
        H.encode(np.zeros((4, 3)), "O")
    with pytest.raises(ValueError, match=r"\(\.\.\., 9\) embeddings"):
        H.decode(np.zeros((4, 7)), "O")
    with pytest.raises(SymmetryError):
        H.encode(np.eye(3), "Q7")
    # prefer="group": a bare I is the icosahedral group here, and kappa/class specs work too.
    assert H.dim("I") == 13 and H.dim("tless:I") == 9 and H.dim("1,1,inf") == 3 and H.dim("CUBE") == 9


def test_import_does_not_import_torch():
    code = "import sys, sarr_viz.harmonic as h, numpy as np; h.decode(h.encode(np.eye(3), 'O'), 'O'); print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# --------------------------------------------------------------------------------------
# torch


TORCH_CASES = ["C1", "C2", "C7@0.3,-1.2,2.0", "C12", "D2", "D5@1,2,3", "T", "O@2,1,0", "I", "Cinf@0.2,0.3,0.4", "Dinf", "itodd:VII", "tless:V"]


@pytest.mark.parametrize("spec", TORCH_CASES)
def test_torch_parity_and_gradients(spec):
    torch = pytest.importorskip("torch")
    group = resolve_group(spec, prefer="group")
    R = np.concatenate([random_rotations(200, seed=10), _special_poses(group)])
    ref = H.encode(R, group)
    t64 = H.encode(torch.tensor(R, dtype=torch.float64), group)
    assert t64.dtype == torch.float64
    np.testing.assert_allclose(t64.numpy(), ref, atol=1e-10)
    t32 = H.encode(torch.tensor(R, dtype=torch.float32), group)
    assert t32.dtype == torch.float32
    np.testing.assert_allclose(t32.numpy(), ref, atol=2e-5)
    # Finite gradients everywhere, at the identity and symmetric poses too.
    Rt = torch.tensor(R, dtype=torch.float64, requires_grad=True)
    weights = torch.randn(ref.shape[1], dtype=torch.float64, generator=torch.Generator().manual_seed(0))
    (H.encode(Rt, group) * weights).sum().backward()
    assert Rt.grad is not None and torch.isfinite(Rt.grad).all()
    # Decoding a tensor gives a tensor (through numpy, not differentiable).
    out = H.decode(t32.detach(), group)
    assert isinstance(out, torch.Tensor) and out.dtype == torch.float32
    assert np.degrees(group_distance(out.double().numpy(), R, group)).max() < 1e-2


@pytest.mark.parametrize("spec", ["C1", "C3", "D4@0.1,0.2,0.3", "T", "O", "I", "Cinf", "Dinf", "itodd:IV"])
def test_torch_gradcheck(spec):
    torch = pytest.importorskip("torch")
    R = np.concatenate([np.eye(3)[None], resolve_group(spec, prefer="group").sample(2)[:2], random_rotations(3, seed=12)])
    Rt = torch.tensor(R, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda x: H.encode(x, spec), (Rt,), eps=1e-6, atol=1e-6)


# --------------------------------------------------------------------------------------
# C1 with three columns (harmonic.C1_COLUMNS = 3, the default: the whole matrix, 9 numbers)
# and with two (C1_COLUMNS = 2: the 6d representation, the default before issue 23)


@pytest.fixture
def c1_three_columns(monkeypatch):
    monkeypatch.setattr(H, "C1_COLUMNS", 3)
    yield
    # (the plans are cached per C1_COLUMNS value, so the default's plans stay valid)


@pytest.mark.parametrize("spec", ["C1", "C1@0.3,-0.2,1.1", "tless:I", "itodd:I"])
def test_c1_three_columns_properties(spec, c1_three_columns):
    """P1, P2, P4, P6 hold with three columns too; the embedding is R F / sqrt(3), 9 numbers."""
    group = resolve_group(spec, prefer="group")
    assert H.dim(spec) == 9 and H.embedding_info(spec).bands == (1, 1, 1)
    R = random_rotations(200, seed=13)
    h = H.encode(R, spec).reshape(-1, 3, 3)[:, :, [2, 0, 1]]  # block k = Y_1 of column k of R F
    np.testing.assert_allclose(np.swapaxes(h, 1, 2) * math.sqrt(3.0), R @ group.frame, atol=1e-12)
    test_properties(spec)


@pytest.mark.parametrize("spec", ["C1", "C1@0.3,-0.2,1.1", "tless:I"])
def test_c1_two_columns_properties(spec, monkeypatch):
    """The two-column form (6 numbers: the first two columns of R F / sqrt(2)) still holds P1,
    P2, P4, P6, and its plans do not leak into the default's."""
    group = resolve_group(spec, prefer="group")
    monkeypatch.setattr(H, "C1_COLUMNS", 2)
    assert H.dim(spec) == 6 and H.embedding_info(spec).bands == (1, 1)
    R = random_rotations(200, seed=17)
    h = H.encode(R, spec).reshape(-1, 2, 3)[:, :, [2, 0, 1]]
    np.testing.assert_allclose(np.swapaxes(h, 1, 2) * math.sqrt(2.0), (R @ group.frame)[:, :, :2], atol=1e-12)
    test_properties(spec)
    monkeypatch.setattr(H, "C1_COLUMNS", 3)
    assert H.dim(spec) == 9


def test_c1_three_columns_decode_is_the_nearest_point(c1_three_columns):
    """Off the image, decode returns argmin_R |h(R) - y| (the orthogonal Procrustes solution,
    scipy as the oracle), also where two columns' Gram-Schmidt start would be far off."""
    from scipy.linalg import orthogonal_procrustes

    F = resolve_group("C1@0.3,-0.2,1.1", prefer="group").frame
    R = random_rotations(300, seed=14)
    y = H.encode(R, "C1@0.3,-0.2,1.1") + np.random.default_rng(1).normal(size=(300, 9)) * 0.3
    Rd = H.decode(y, "C1@0.3,-0.2,1.1")
    M = y.reshape(-1, 3, 3)[:, :, [2, 0, 1]].transpose(0, 2, 1)  # the noisy R F (columns)
    best = np.stack([orthogonal_procrustes(F.T, m.T)[0].T for m in M])  # argmin |Q F - M| over orthogonal Q
    proper = np.linalg.det(best) > 0  # where the oracle is a rotation (not a reflection), it is the answer
    assert proper.sum() > 200
    np.testing.assert_allclose(Rd[proper], best[proper], atol=1e-7)
    # Everywhere: no rotation of a dense random set comes closer to y than the decoded one.
    cand = random_rotations(20_000, seed=16)
    got = (H.encode(Rd, "C1@0.3,-0.2,1.1") * y).sum(1)
    assert np.all(got >= (H.encode(cand, "C1@0.3,-0.2,1.1") @ y.T).max(0) - 1e-12)


def test_c1_three_columns_torch_and_bad_values(c1_three_columns, monkeypatch):
    torch = pytest.importorskip("torch")
    R = random_rotations(50, seed=15)
    t = H.encode(torch.tensor(R, dtype=torch.float64, requires_grad=True), "tless:I")
    np.testing.assert_allclose(t.detach().numpy(), H.encode(R, "tless:I"), atol=1e-12)
    assert torch.autograd.gradcheck(lambda x: H.encode(x, "C1"), (torch.tensor(R[:3], requires_grad=True),), eps=1e-6, atol=1e-6)
    monkeypatch.setattr(H, "C1_COLUMNS", 4)
    with pytest.raises(ValueError, match="C1_COLUMNS must be 2 or 3, got 4"):
        H.encode(R, "C1")
