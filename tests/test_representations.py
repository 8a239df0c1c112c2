"""The six rotation representations, default and canonic: round trips, invariance, losses, gradients."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from sarr_viz import sarr
from sarr_viz import symmetry as S
from sarr_viz.errors import InputError
from sarr_viz.sarr import matrix_to_canonical_euler
from sarr_viz.representations import (
    REPRESENTATIONS,
    all_representations,
    get_representation,
    matrix_to_quaternion,
    quaternion_to_matrix,
)

from .conftest import random_rotations

ALL = all_representations()
IDS = [r.label for r in ALL]
# Classes where SPEC §3 says SARR holds on SO(3) (P1, P2): T-LESS, ITODD (nu active for 2,2,2 and 2,2,inf).
CLASSES = ["tless:I", "tless:II", "tless:III", "tless:IV", "tless:V", "itodd:II", "itodd:VI", "itodd:IX", "CUB_XY"]


def _as(R: np.ndarray, kind: str):
    return {
        "np64": lambda: R.astype(np.float64),
        "np32": lambda: R.astype(np.float32),
        "t64": lambda: torch.tensor(R, dtype=torch.float64),
        "t32": lambda: torch.tensor(R, dtype=torch.float32),
    }[kind]()


def _np(x) -> np.ndarray:
    return x.detach().cpu().numpy().astype(np.float64) if isinstance(x, torch.Tensor) else np.asarray(x, np.float64)


def _angle_deg(A, B) -> np.ndarray:
    return np.degrees(S.rotation_angle(np.einsum("...ji,...jk->...ik", _np(A), _np(B))))


def test_registry():
    assert len(ALL) == 11 and len(REPRESENTATIONS) == 14
    assert {r.size for r in ALL if r.name == "euler"} == {3}
    sizes = {r.name: r.size for r in ALL}
    assert sizes == {"euler": 3, "matrix": 9, "6d": 6, "quaternion": 4, "trig": 6, "sarr": 6}
    assert get_representation("trig|C") is get_representation("trig", "canonic")
    assert get_representation("Quaternion").form == "default"
    assert get_representation("sarr").label == "SARR"
    assert get_representation("rotation_matrix", "C").label == "matrix|C"
    assert get_representation("euler").loss_kind == "l1" and get_representation("6d").loss_kind == "cosine"
    with pytest.raises(InputError, match="canonic by construction"):
        get_representation("sarr", "default")
    with pytest.raises(InputError, match="unknown representation 'axis_angle'"):
        get_representation("axis_angle")
    with pytest.raises(InputError, match="form"):
        get_representation("trig", "weird")


@pytest.mark.parametrize("kind", ["np64", "np32", "t64", "t32"])
@pytest.mark.parametrize("rep", ALL, ids=IDS)
def test_round_trip(rep, kind):
    """decode(encode(R)) is R (default forms) or canonicalize(R) (canonic forms, SARR), for many classes and seeds."""
    tol = 1e-5 if kind.endswith("64") else 5e-2  # degrees
    for seed in (0, 1):
        R = random_rotations(300, seed=seed)
        for cls in CLASSES if rep.needs_kappa else [None]:
            x = _as(R, kind)
            target = rep.encode(x, cls)
            assert type(target) is type(x) and target.dtype == x.dtype
            assert tuple(target.shape) == (300, rep.size)
            back = rep.decode(target, cls)
            assert tuple(back.shape) == (300, 3, 3) and back.dtype == x.dtype
            ref = R if cls is None else sarr.canonicalize(R, cls)
            err = _angle_deg(back, ref)
            assert err.max() < tol, (rep.label, cls, seed, err.max())
            # A valid rotation comes back.
            B = _np(back)
            assert np.allclose(B @ np.swapaxes(B, -1, -2), np.eye(3), atol=1e-4 if kind.endswith("32") else 1e-9)


@pytest.mark.parametrize("rep", [r for r in ALL if r.loss_kind == "cosine"], ids=lambda r: r.label)
def test_decode_ignores_output_scale(rep):
    """Cosine-trained outputs are right up to scale: decode(c * target) == decode(target), nu columns included."""
    R = random_rotations(200, seed=4)
    for cls in ["tless:II", "itodd:II", "itodd:IX"] if rep.needs_kappa else [None]:
        target = rep.encode(R, cls)
        ref = rep.decode(target, cls)
        for c in (0.05, 3.0, 40.0):
            assert _angle_deg(rep.decode(c * target, cls), ref).max() < 1e-6, (rep.label, cls, c)


@pytest.mark.parametrize("rep", [r for r in ALL if r.needs_kappa], ids=lambda r: r.label)
def test_canonic_targets_are_symmetry_invariant(rep):
    """The point of |C and SARR: visually identical poses R and R @ g get one target."""
    R = random_rotations(200, seed=7)
    for cls in ["tless:II", "tless:III", "tless:IV", "tless:V", "itodd:II", "itodd:IX"]:
        base = rep.encode(R, cls)
        for g in S.symmetry_group(cls).sample(n_continuous=5)[1:4]:
            other = rep.encode(R @ g, cls)
            assert np.abs(other - base).max() < 1e-6, (rep.label, cls)


@pytest.mark.parametrize("rep", [r for r in ALL if not r.needs_kappa], ids=lambda r: r.label)
def test_default_targets_see_the_symmetry(rep):
    """The default forms give visually identical poses different targets (the ambiguity |C removes)."""
    R = random_rotations(100, seed=8)
    Rz = sarr.euler_to_matrix(np.array([0.0, 0.0, np.pi]))
    diff = np.abs(rep.encode(R @ Rz) - rep.encode(R)).max(axis=-1)
    assert (diff > 0.1).mean() > 0.9


@pytest.mark.parametrize("rep", ALL, ids=IDS)
def test_numpy_torch_parity(rep):
    R = random_rotations(100, seed=2)
    cls = "tless:II"
    t_np = rep.encode(R, cls)
    t_t = rep.encode(torch.tensor(R), cls)
    assert np.abs(t_np - _np(t_t)).max() < 1e-12
    rng = np.random.default_rng(0)
    out = t_np + 0.05 * rng.standard_normal(t_np.shape)
    d_np = rep.decode(out, cls)
    d_t = rep.decode(torch.tensor(out), cls)
    assert np.abs(d_np - _np(d_t)).max() < 1e-9
    assert rep.loss(out, t_np) == pytest.approx(float(rep.loss(torch.tensor(out), torch.tensor(t_np))), rel=1e-10)


@pytest.mark.parametrize("rep", [r for r in ALL if r.needs_kappa], ids=lambda r: r.label)
def test_per_sample_kappa(rep):
    """A batch mixing classes (dataset scope) encodes and decodes each sample with its own kappa."""
    R = random_rotations(50, seed=9)
    classes = [S.TLESS_CLASSES[n] for n in ("I", "II", "III", "IV", "V")] * 10
    rng = np.random.default_rng(1)
    rng.shuffle(classes)
    mixed = rep.encode(R, classes)
    expect = np.stack([rep.encode(R[i : i + 1], c)[0] for i, c in enumerate(classes)])
    assert np.abs(mixed - expect).max() < 1e-12
    kappa = torch.tensor([c.kappa for c in classes])  # (B, 3) with inf entries, as a loader batch holds it
    back = rep.decode(torch.tensor(mixed), kappa)
    ref = np.stack([sarr.canonicalize(R[i], c) for i, c in enumerate(classes)])
    assert _angle_deg(back, ref).max() < 1e-5
    with pytest.raises(ValueError, match="per-sample symmetries"):
        rep.encode(R, classes[:10])
    with pytest.raises(InputError, match="kappa"):
        rep.encode(R, None)


def test_kappa_spellings_agree():
    rep = get_representation("sarr")
    R = random_rotations(20, seed=3)
    ref = rep.encode(R, (1, 1, math.inf))
    for k in ("1,1,inf", "IV", "tless:IV", S.TLESS_CLASSES["IV"], np.array([1.0, 1.0, np.inf]), [1, 1, "inf"]):
        assert np.array_equal(rep.encode(R, k), ref)


def test_quaternion_matches_scipy_single_cover():
    R = random_rotations(500, seed=5)
    # Add 180-degree turns, where w == 0 and the sign rule falls to x, y, z.
    extra = Rotation.from_rotvec(np.pi * np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [0, -1.0, 0], [1.0, -1.0, 0]]
                                                  / np.linalg.norm([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [0, -1.0, 0], [1.0, -1.0, 0]], axis=1, keepdims=True))).as_matrix()
    R = np.concatenate([R, extra, np.eye(3)[None]])
    q = matrix_to_quaternion(R)
    ref = Rotation.from_matrix(R).as_quat(canonical=True)
    assert np.abs(q - ref).max() < 1e-9
    assert (q[:, 3] >= 0).all()
    assert np.abs(quaternion_to_matrix(q) - R).max() < 1e-9
    qt = matrix_to_quaternion(torch.tensor(R))
    assert np.abs(_np(qt) - ref).max() < 1e-9


def test_6d_is_first_two_columns():
    R = random_rotations(10, seed=6)
    t = get_representation("6d").encode(R)
    assert np.array_equal(t[:, :3], R[:, :, 0]) and np.array_equal(t[:, 3:], R[:, :, 1])
    trig = get_representation("trig").encode(R)
    ang = sarr.matrix_to_euler(R)
    assert np.allclose(trig, np.concatenate([np.sin(ang), np.cos(ang)], -1))


def test_canonic_euler_ranges_and_gimbal_lock():
    """Euler|C targets are the canonic angles in [0, 2pi/kappa); decoding equals canonicalize at gimbal lock too."""
    R = random_rotations(300, seed=10)
    for cls in ["tless:II", "tless:III", "tless:IV", "itodd:II"]:
        kappa = S.parse_kappa(cls)
        ang = matrix_to_canonical_euler(R, cls)
        for i, k in enumerate(kappa):
            hi = 0.0 if math.isinf(k) else 2 * math.pi / k
            assert (ang[:, i] >= 0).all() and (ang[:, i] <= hi + 1e-12).all()
    lock = sarr.euler_to_matrix(np.array([[0.3, np.pi / 2, 0.7], [1.2, -np.pi / 2, -2.0], [0.0, np.pi / 2, 0.0]]))
    for rep in [r for r in ALL if r.needs_kappa]:
        for cls in ["tless:II", "tless:IV", "itodd:II"]:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                back = rep.decode(rep.encode(lock, cls), cls)
                ref = sarr.canonicalize(lock, cls)
            assert np.isfinite(back).all()
            assert S.visual_distance(back, ref, cls).max() < 1e-5, (rep.label, cls)


@pytest.mark.parametrize("rep", ALL, ids=IDS)
def test_loss_values_and_gradients(rep):
    R = torch.tensor(random_rotations(16, seed=12), dtype=torch.float32)
    target = rep.encode(R, "tless:II")
    # Zero at the target; sum reduction adds the per-sample losses.
    assert float(rep.loss(target, target)) == pytest.approx(0.0, abs=1e-5)
    per = rep.loss(target + 0.3, target, reduction="none")
    assert per.shape == (16,) and (per > 0).all()
    assert float(rep.loss(target + 0.3, target)) == pytest.approx(float(per.sum()), rel=1e-6)
    assert float(rep.loss(target + 0.3, target, reduction="mean")) == pytest.approx(float(per.mean()), rel=1e-6)
    if rep.loss_kind == "cosine":
        assert float(rep.loss(-target, target, reduction="mean")) == pytest.approx(2.0, abs=1e-5)
        assert float(rep.loss(5.0 * target, target)) == pytest.approx(0.0, abs=1e-4)  # magnitude is free
    else:
        assert float(rep.loss(target + 0.3, target, reduction="mean")) == pytest.approx(0.9, abs=1e-5)
    # Finite gradients for random, exact and all-zero predictions.
    for start in (torch.randn(16, rep.size), target.clone(), torch.zeros(16, rep.size)):
        pred = start.clone().requires_grad_(True)
        rep.loss(pred, target).backward()
        assert torch.isfinite(pred.grad).all(), rep.label
    # Targets are differentiable functions of R where the representation is smooth.
    if rep.name in ("matrix", "6d", "trig", "sarr", "quaternion"):
        Rg = R.clone().double().requires_grad_(True)
        rep.encode(Rg, "tless:II").sum().backward()
        assert torch.isfinite(Rg.grad).all()


def test_bad_shapes():
    rep = get_representation("6d")
    with pytest.raises(ValueError, match=r"\(\.\.\., 3, 3\)"):
        rep.encode(np.zeros((4, 3)))
    with pytest.raises(ValueError, match=r"\(\.\.\., 6\)"):
        rep.decode(np.zeros((4, 5)))
    with pytest.raises(ValueError, match="does not match"):
        rep.loss(np.zeros((4, 6)), np.zeros((3, 6)))
