"""The six rotation representations, default and canonic: round trips, invariance, losses, gradients."""

from __future__ import annotations

import functools
import math
import warnings

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from sarr_viz import sarr
from sarr_viz import symmetry as S
from sarr_viz.errors import InputError
from sarr_viz.representations import (
    REPRESENTATIONS,
    all_representations,
    get_representation,
    matrix_to_quaternion_xyzw,
    quaternion_xyzw_to_matrix,
)
from sarr_viz.sarr import matrix_to_canonical_euler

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
    q = matrix_to_quaternion_xyzw(R)
    ref = Rotation.from_matrix(R).as_quat(canonical=True)
    assert np.abs(q - ref).max() < 1e-9
    assert (q[:, 3] >= 0).all()
    assert np.abs(quaternion_xyzw_to_matrix(q) - R).max() < 1e-9
    qt = matrix_to_quaternion_xyzw(torch.tensor(R))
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


# --------------------------------------------------------------------------------------
# Any group (SPEC §9): matrix|min, 6d|min and harmonic

from sarr_viz.mapping import GroupClass, resolve_object_class  # noqa: E402
from sarr_viz.representations import every_representation, group_representations  # noqa: E402

MIN = [get_representation("matrix|min"), get_representation("6d|min")]
# Finite groups (every element), continuous axes (closed form), kappa classes and a tilted frame.
GROUPS = ["group:T", "group:O", "group:I", "group:D6", "group:C5", "group:Cinf", "group:Dinf", "tless:V", "itodd:IX",
          "group:O@0.3,-1.1,2.0", "group:Dinf@axis=1,1,0"]


@functools.cache
def _group(spec):
    return resolve_object_class(spec).group()


def test_group_registry_and_names():
    assert [r.label for r in group_representations()] == ["matrix|min", "6d|min", "harmonic"]
    assert len(every_representation()) == 14 and len(REPRESENTATIONS) == 14
    assert get_representation("6d|min") is get_representation("6d", "min")
    assert get_representation("harmonic").form == "invariant" and get_representation("harmonic").label == "harmonic"
    assert get_representation("matrix|min").needs_symmetry and not get_representation("matrix|min").needs_kappa
    assert get_representation("matrix|min").symmetric and not get_representation("trig|C").symmetric
    with pytest.raises(InputError, match="the min-over-symmetries form exists for matrix and 6d"):
        get_representation("trig|min")
    with pytest.raises(InputError, match="harmonic is invariant by construction"):
        get_representation("harmonic", "default")
    with pytest.raises(InputError, match="bind it to the classes"):
        _ = get_representation("harmonic").size


@pytest.mark.parametrize("rep", MIN, ids=lambda r: r.label)
@pytest.mark.parametrize("spec", GROUPS)
def test_min_loss_is_invariant_under_the_group(rep, spec):
    """min_g loss(pred, encode(R_gt @ g)) does not change when R_gt -> R_gt @ g (each sample its own g)."""
    R = random_rotations(120, seed=20)
    pred = np.random.default_rng(3).normal(size=(120, rep.size))
    els = _group(spec).sample(n_continuous=7)
    g = els[np.random.default_rng(4).integers(0, len(els), 120)]
    base = rep.loss(pred, rep.encode(R), reduction="none", kappa=spec)
    moved = rep.loss(pred, rep.encode(R @ g), reduction="none", kappa=spec)
    assert np.abs(moved - base).max() < 1e-12
    # ... while the plain loss does change: the minimum is what removes the ambiguity.
    plain = get_representation(rep.name)
    assert np.abs(plain.loss(pred, rep.encode(R @ g), reduction="none") - plain.loss(pred, rep.encode(R), reduction="none")).max() > 0.1


@pytest.mark.parametrize("rep", MIN, ids=lambda r: r.label)
def test_min_loss_is_the_plain_loss_for_the_trivial_group(rep):
    R = random_rotations(80, seed=21)
    pred = np.random.default_rng(5).normal(size=(80, rep.size))
    target = rep.encode(R)
    plain = get_representation(rep.name).loss(pred, target, reduction="none")
    for trivial in ("tless:I", "1,1,1", "group:C1"):
        assert np.abs(rep.loss(pred, target, reduction="none", kappa=trivial) - plain).max() < 1e-12
    pt = torch.tensor(pred)
    assert float(rep.loss(pt, torch.tensor(target), kappa="tless:I")) == pytest.approx(float(get_representation(rep.name).loss(pt, torch.tensor(target))), rel=1e-12)


@pytest.mark.parametrize("rep", MIN, ids=lambda r: r.label)
@pytest.mark.parametrize("spec", ["group:O", "group:I", "group:Cinf", "group:Dinf", "itodd:IX", "group:Dinf@axis=1,1,0"])
def test_min_loss_is_the_minimum_over_the_elements(rep, spec):
    """Against a brute-force minimum over the group's elements (continuous: 1440 turns per coset,
    which the closed form must match to the sampling's resolution, and never exceed)."""
    R = random_rotations(60, seed=22)
    pred = np.random.default_rng(6).normal(size=(60, rep.size))
    plain = get_representation(rep.name)
    dense = _group(spec).sample(n_continuous=1440)
    every = plain.encode(np.einsum("nij,gjk->gnik", R, dense))  # (G, 60, size): all at once
    brute = plain.loss(np.broadcast_to(pred, every.shape), every, reduction="none").min(axis=0)
    closed = rep.loss(pred, rep.encode(R), reduction="none", kappa=spec)
    assert (closed <= brute + 1e-12).all()
    assert np.abs(closed - brute).max() < (1e-12 if _group(spec).is_finite else 1e-5)


@pytest.mark.parametrize("rep", MIN, ids=lambda r: r.label)
def test_min_loss_torch_gradients_and_dense_groups(rep):
    R = torch.tensor(random_rotations(24, seed=23))
    target = rep.encode(R)
    syms = ["group:O", "group:Cinf", "group:T", "tless:II"] * 6
    ref = rep.loss(target.numpy(), target.numpy(), reduction="none", kappa=syms)
    assert np.abs(ref).max() < 1e-12  # zero at the target
    for start in (torch.randn(24, rep.size, dtype=torch.float64), torch.zeros(24, rep.size, dtype=torch.float64), target.clone()):
        pred = start.clone().requires_grad_(True)
        loss = rep.loss(pred, target, kappa=syms)
        loss.backward()
        assert torch.isfinite(pred.grad).all() and torch.isfinite(loss)
        assert float(loss.detach()) == pytest.approx(rep.loss(start.numpy(), target.numpy(), kappa=syms), rel=1e-10, abs=1e-5)
    # A sphere: every pose is right, the loss is 0 (and keeps the graph).
    pred = torch.randn(4, rep.size, requires_grad=True)
    loss = rep.loss(pred, target[:4].float(), kappa="group:SO3")
    loss.backward()
    assert float(loss.detach()) == 0.0 and (pred.grad == 0).all()


HARMONIC_CLASSES = ["tless:I", "tless:II", "tless:IV", "tless:V", "group:T", "group:O", "group:I", "group:D6", "group:Dinf",
                    "group:T@0.1,0.2,0.3", "group:SO3"]


def test_harmonic_bound_to_classes_lays_blocks_side_by_side():
    from sarr_viz import harmonic
    from sarr_viz.groups import group_distance

    rep = get_representation("harmonic").bind(HARMONIC_CLASSES)
    assert [name for name, _ in rep.blocks] == [resolve_object_class(c).name for c in HARMONIC_CLASSES]
    assert rep.size == sum(harmonic.dim(_group(c)) for c in HARMONIC_CLASSES)
    assert rep.bind(HARMONIC_CLASSES) == rep and get_representation("6d|min").bind(HARMONIC_CLASSES).size == 6
    R = random_rotations(len(HARMONIC_CLASSES) * 5, seed=24)
    syms = HARMONIC_CLASSES * 5
    target = rep.encode(R, syms)
    start = 0
    for k, c in enumerate(HARMONIC_CLASSES):
        g = _group(c)
        d = harmonic.dim(g)
        rows = np.arange(k, len(R), len(HARMONIC_CLASSES))
        block = target[rows, start : start + d]
        # The class's own block, judged by its properties rather than by encoding again: unit
        # length (empty for SO3), the same for every pose R @ g of the class, and decoding to
        # a pose equivalent to R.
        if d:
            np.testing.assert_allclose(np.linalg.norm(block, axis=1), 1.0, atol=1e-9)
            for el in g.sample(4):
                turned = rep.encode(R[rows] @ el, [c] * len(rows))[:, start : start + d]
                assert np.abs(turned - block).max() < 1e-9
            assert np.degrees(group_distance(harmonic.decode(block, g), R[rows], g)).max() < 1e-4
        assert np.abs(np.delete(target[rows], np.s_[start : start + d], axis=1)).max() == 0  # other blocks empty
        start += d
    with pytest.raises(InputError, match="not one of the harmonic blocks"):
        rep.encode(R[:2], ["group:O", "tless:III"])
    with pytest.raises(InputError, match="bind the representation"):
        get_representation("harmonic").encode(R[:2], ["group:O", "group:T"])


@pytest.mark.parametrize("kind", ["np64", "t64", "t32"])
def test_harmonic_predictions_decode_to_equivalent_poses(kind):
    """decode(encode(R @ g)) is equivalent to R for every group (d_G ~ 0), the same matrix for R and
    R @ g, a noisy prediction decodes near R, and a sphere decodes to the identity."""
    rep = get_representation("harmonic").bind(HARMONIC_CLASSES)
    n = len(HARMONIC_CLASSES) * 20
    R = random_rotations(n, seed=25)
    syms = HARMONIC_CLASSES * 20
    samples = {c: _group(c).sample(n_continuous=5) for c in HARMONIC_CLASSES}
    g = np.stack([samples[c][i % len(samples[c])] for i, c in enumerate(syms)])
    tol = 1e-5 if kind.endswith("64") else 2e-2
    back = rep.decode(rep.encode(_as(R @ g, kind), syms), syms)
    back0 = rep.decode(rep.encode(_as(R, kind), syms), syms)
    assert type(back) is type(_as(R, kind))
    for c in HARMONIC_CLASSES:
        rows = [i for i, cc in enumerate(syms) if cc == c]
        d = np.degrees(S.visual_distance(_np(back)[rows], R[rows], _group(c)))
        assert d.max() < tol, (c, d.max())
    assert np.abs(_np(back) - _np(back0)).max() < (1e-6 if kind.endswith("64") else 5e-2)  # one matrix per class
    sphere = [i for i, c in enumerate(syms) if c == "group:SO3"]
    assert np.abs(_np(back)[sphere] - np.eye(3)).max() < 1e-9
    noisy = rep.encode(R, syms) + 0.02 * np.random.default_rng(7).normal(size=(n, rep.size))
    decoded = _np(rep.decode(noisy, syms))
    for c in HARMONIC_CLASSES:
        rows = [i for i, cc in enumerate(syms) if cc == c]
        assert np.degrees(S.visual_distance(decoded[rows], R[rows], _group(c))).max() < 10.0, c


def test_harmonic_loss_per_block_and_gradients():
    rep = get_representation("harmonic").bind(HARMONIC_CLASSES)
    R = torch.tensor(random_rotations(22, seed=26))
    syms = HARMONIC_CLASSES * 2
    target = rep.encode(R, syms)
    assert float(rep.loss(target, target, kappa=syms)) == pytest.approx(0.0, abs=1e-10)
    # Only the sample's block counts: the other blocks of a prediction are free.
    noise = torch.randn_like(target) * (target == 0)
    assert float(rep.loss(target + noise, target, kappa=syms)) == pytest.approx(0.0, abs=1e-10)
    per = rep.loss(-target, target, reduction="none", kappa=syms)
    sphere = torch.tensor([c == "group:SO3" for c in syms])
    assert torch.allclose(per[~sphere], torch.full_like(per[~sphere], 2.0)) and (per[sphere] == 0).all()
    for start in (torch.randn_like(target), torch.zeros_like(target)):
        pred = start.clone().requires_grad_(True)
        rep.loss(pred, target, kappa=syms).backward()
        assert torch.isfinite(pred.grad).all()
    # Harmonic targets are invariant, as SARR's: R and R @ g get one target.
    g = np.stack([_group(c).sample(n_continuous=3)[-1] for c in syms])
    assert np.abs(_np(rep.encode(torch.tensor(_np(R) @ g), syms)) - _np(target)).max() < 1e-9


def test_sarr_and_canonic_forms_refuse_a_group_without_kappa():
    R = random_rotations(4, seed=27)
    t_group = resolve_object_class("T")
    assert isinstance(t_group, GroupClass) and t_group.kappa is None
    for label in ("sarr", "trig|C", "matrix|C"):
        with pytest.raises(InputError, match=r"class group:T \(T\) has no per-axis kappa"):
            get_representation(label).encode(R, ["tless:II", t_group, "tless:II", "tless:IV"])
    # Groups that have a kappa are SARR classes too (O is 4,4,4: SPEC §3 says its fold fails).
    assert resolve_object_class("O").kappa == (4.0, 4.0, 4.0) and resolve_object_class("D6").kappa == (2.0, 2.0, 6.0)
