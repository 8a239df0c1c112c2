"""Finite torch gradients of every differentiable public map at the poses where formulas
branch or divide: the identity, half-turns, gimbal lock and exact rotations (issue 22, item 2).

``sarr.inverse`` once took ``arccos`` of a cosine of exactly 1 (the identity) or -1 (a
half-turn) and ``project_to_so3`` used torch's SVD backward, which divides by
``s_i^2 - s_j^2`` and is NaN for any exact rotation (all singular values 1).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sarr_viz import _backend, groups, harmonic, sarr
from sarr_viz import representations as rep
from sarr_viz import symmetry as S

from .conftest import random_rotations

torch = pytest.importorskip("torch")


def _half_turns() -> np.ndarray:
    axes = np.array([[1.0, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [1, -2, 3]])
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    return np.stack([2 * np.outer(u, u) - np.eye(3) for u in axes])


POSES = {
    "identity": np.eye(3)[None],
    "half-turns": _half_turns(),
    "gimbal lock": sarr.euler_to_matrix(np.array([[0.3, math.pi / 2, 0.2], [0.1, -math.pi / 2, -0.4], [0.0, math.pi / 2, 0.0]])),
    "exact rotations": random_rotations(16, 31),
}


def _grad(f, x: np.ndarray):
    """The gradient of a fixed random linear function of ``f(x)`` with respect to ``x``."""
    X = torch.tensor(x, dtype=torch.float64, requires_grad=True)
    Y = f(X)
    w = torch.randn(Y.shape, dtype=Y.dtype, generator=torch.Generator().manual_seed(5))
    (g,) = torch.autograd.grad((Y * w).sum(), X)
    return g


_O = S.resolve_group("O")
_C4 = S.resolve_group("C4")

# name -> (map, input from the rotations R)
MAPS = {
    "sarr.forward": (lambda R: sarr.forward(R, "II"), lambda R: R),
    "sarr.forward class V": (lambda R: sarr.forward(R, "V"), lambda R: R),
    "sarr.canonicalize": (lambda R: sarr.canonicalize(R, "IV"), lambda R: R),
    "sarr.matrix_to_euler": (sarr.matrix_to_euler, lambda R: R),
    "sarr.euler_to_matrix": (sarr.euler_to_matrix, lambda R: sarr.matrix_to_euler(R)),
    "sarr.forward_from_euler": (lambda E: sarr.forward_from_euler(E, "II"), lambda R: sarr.matrix_to_euler(R)),
    "sarr.project_to_so3": (sarr.project_to_so3, lambda R: R),
    "sarr.inverse II": (lambda X: sarr.inverse(X, "II"), lambda R: sarr.forward(R, "II")),
    "sarr.inverse V": (lambda X: sarr.inverse(X, "V"), lambda R: sarr.forward(R, "V")),
    "sarr.inverse_to_euler": (lambda X: sarr.inverse_to_euler(X, (2, 2, 4)), lambda R: sarr.forward(R, (2, 2, 4))),
    "groups.rotation_angle": (groups.rotation_angle, lambda R: R),
    "groups.group_distance O": (lambda R: groups.group_distance(R, torch.eye(3, dtype=R.dtype), _O), lambda R: R),
    "groups.group_distance C4": (lambda R: groups.group_distance(R, torch.eye(3, dtype=R.dtype), _C4), lambda R: R),
    "harmonic.encode O": (lambda R: harmonic.encode(R, "O"), lambda R: R),
    "harmonic.encode D6": (lambda R: harmonic.encode(R, "D6"), lambda R: R),
    "harmonic.encode Dinf": (lambda R: harmonic.encode(R, "Dinf"), lambda R: R),
    "representations.matrix_to_quaternion_xyzw": (rep.matrix_to_quaternion_xyzw, lambda R: R),
    "representations.quaternion_xyzw_to_matrix": (rep.quaternion_xyzw_to_matrix, lambda R: rep.matrix_to_quaternion_xyzw(R)),
    "representations.sixd_to_matrix": (rep.sixd_to_matrix, lambda R: np.concatenate([R[..., :, 0], R[..., :, 1]], -1)),
}
for _name in ("euler", "trig", "matrix", "6d", "quaternion", "sarr", "matrix|C", "6d|min"):
    _r = rep.get_representation(_name)
    MAPS[f"{_name}.encode"] = ((lambda r: lambda R: r.encode(R, "II"))(_r), lambda R: R)
    MAPS[f"{_name}.decode"] = ((lambda r: lambda X: r.decode(X, "II"))(_r), (lambda r: lambda R: r.encode(R, "II"))(_r))
    MAPS[f"{_name}.loss"] = (
        (lambda r: lambda X: r.loss(X, torch.as_tensor(r.encode(np.eye(3), "II")).expand_as(X), kappa="II"))(_r),
        (lambda r: lambda R: r.encode(R, "II"))(_r),
    )


@pytest.mark.parametrize("pose", sorted(POSES))
@pytest.mark.parametrize("name", sorted(MAPS))
def test_gradients_are_finite_where_formulas_branch(name, pose):
    f, make_input = MAPS[name]
    g = _grad(f, np.asarray(make_input(POSES[pose]), dtype=np.float64))
    assert torch.isfinite(g).all(), f"{name} at {pose}: non-finite gradient"


@pytest.mark.parametrize("pose", ["identity", "half-turns", "gimbal lock", "exact rotations"])
def test_project_to_so3_gradcheck_at_exact_rotations(pose):
    """The damped backward is the true derivative of the projection where it is smooth: at
    exact rotations (repeated singular values) and off SO(3), det > 0 and det < 0."""
    R = torch.tensor(POSES[pose][:4], dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(sarr.project_to_so3, (R,))
    noise = torch.tensor(np.random.default_rng(2).normal(0.0, 0.1, R.shape))
    for M in (R.detach() + noise, -R.detach() + noise):
        assert torch.autograd.gradcheck(sarr.project_to_so3, (M.clone().requires_grad_(True),))


def test_project_to_so3_backward_matches_torch_svd_off_degenerate_points():
    """Where torch's own SVD backward is defined (distinct singular values) the two agree."""
    M = torch.tensor(np.random.default_rng(4).normal(size=(32, 3, 3)), requires_grad=True)
    W = torch.randn(32, 3, 3, dtype=torch.float64, generator=torch.Generator().manual_seed(1))
    (ours,) = torch.autograd.grad((sarr.project_to_so3(M) * W).sum(), M)
    U, _, Vh = torch.linalg.svd(M)
    D = torch.ones(32, 3, dtype=M.dtype)
    D[:, 2] = torch.sign(torch.det(U @ Vh)).detach()
    (ref,) = torch.autograd.grad((((U * D[:, None, :]) @ Vh) * W).sum(), M)
    assert torch.allclose(ours, ref, atol=1e-8)


def test_the_gradient_fix_changes_no_value():
    """The finite-gradient forms give the same numbers as before, bit for bit: inverse the
    clipped arccos, project_to_so3 the SVD projection (numpy and torch alike)."""
    R = np.concatenate([POSES[k] for k in sorted(POSES)])
    noisy = R + np.random.default_rng(3).normal(0.0, 0.05, R.shape)
    Rt = torch.tensor(noisy)
    U, _, Vh = np.linalg.svd(noisy)
    U[..., :, 2] *= np.sign(np.linalg.det(U @ Vh))[..., None]
    assert np.array_equal(sarr.project_to_so3(noisy), U @ Vh)
    Ut, _, Vht = torch.linalg.svd(Rt)
    Ut[..., :, 2] *= torch.sign(torch.det(Ut @ Vht))[..., None]
    assert torch.equal(sarr.project_to_so3(Rt), Ut @ Vht)
    x = np.concatenate([np.linspace(-1.5, 1.5, 3001), [-1.0, 1.0, np.nextafter(1.0, 0.0), np.nextafter(-1.0, 0.0)]])
    assert np.array_equal(_backend.arccos_clipped(x), np.arccos(np.clip(x, -1.0, 1.0)))
    xt = torch.tensor(x)
    assert torch.equal(_backend.arccos_clipped(xt), torch.arccos(torch.clamp(xt, -1.0, 1.0)))
