"""numpy / torch parity of the one backend (``sarr_viz._backend``) and of the public maps
written on it: the same numbers from either kind, and the caller's kind back (issue 22, item 1)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sarr_viz import _backend as B
from sarr_viz import groups, harmonic, sarr
from sarr_viz import representations as rep
from sarr_viz import symmetry as S

from .conftest import random_rotations

torch = pytest.importorskip("torch")

RNG = np.random.default_rng(12)
X = RNG.normal(size=(7, 4, 3))
M = RNG.normal(size=(7, 3, 3))

# name -> function of numpy-or-torch arrays
OPS = {
    "einsum": lambda a, m: B.einsum("nij,njk->nik", m, m),
    "const_like": lambda a, m: B.const_like(np.eye(3), m) * m,
    "complex_of": lambda a, m: B.complex_of(a, 2 * a).imag,
    "take_rows": lambda a, m: B.take_rows(a, np.array([3, 0, 0])),
    "take_along": lambda a, m: B.take_along(a, B.const_like(np.array([0, 3, 1, 2, 2, 1, 0]), a[..., 0, 0]).astype(np.int64)
                                            if not B.is_tensor(a) else torch.tensor([0, 3, 1, 2, 2, 1, 0]), -2),
    "amax": lambda a, m: B.amax(a, -1),
    "clamp_min": lambda a, m: B.clamp_min(a, 0.1),
    "sqrt_floor": lambda a, m: B.sqrt_floor(a * a),
    "grad_floor": lambda a, m: B.grad_floor(a),
    "cosine_similarity": lambda a, m: B.cosine_similarity(a, 2 * a + 1),
    "zeros_like_shape": lambda a, m: B.zeros_like_shape((2, 5), a) + 1,
    "project_so3": lambda a, m: B.project_so3(m),
    "arccos_clipped": lambda a, m: B.arccos_clipped(a / 2),
}


@pytest.mark.parametrize("name", sorted(OPS))
def test_backend_op_gives_the_same_numbers_for_numpy_and_torch(name):
    f = OPS[name]
    out_np = f(X, M)
    out_t = f(torch.tensor(X), torch.tensor(M))
    assert isinstance(out_np, np.ndarray) and isinstance(out_t, torch.Tensor)
    np.testing.assert_allclose(out_t.numpy(), out_np, rtol=1e-12, atol=1e-12)


def test_backend_scalars_and_numpy_views():
    assert isinstance(B.as_scalar(np.float64(2.0)), float)
    t = torch.tensor(2.0, requires_grad=True)
    assert B.as_scalar(t) is t  # kept in the graph
    np.testing.assert_array_equal(B.to_numpy(torch.tensor(X, requires_grad=True)), X)
    with pytest.raises(ValueError, match=r"\(\.\.\., 3, 3\) rotation matrices, got shape \(4, 3\)"):
        B.check_rotations(np.zeros((4, 3)))


R = random_rotations(64, 77)
_REV = np.arange(63, -1, -1)  # another pose per row (works as an index of either kind)
_O = S.resolve_group("O")
_CINF = S.resolve_group("Cinf")
PUBLIC = {
    "sarr.forward": lambda R: sarr.forward(R, "V"),
    "sarr.canonicalize": lambda R: sarr.canonicalize(R, "II"),
    "sarr.inverse": lambda R: sarr.inverse(sarr.forward(R, "itodd:IX"), "itodd:IX"),
    "groups.group_distance O": lambda R: groups.group_distance(R, R[_REV], _O),
    "groups.group_distance Cinf": lambda R: groups.group_distance(R, R[_REV], _CINF),
    "harmonic.encode D5": lambda R: harmonic.encode(R, "D5"),
    "harmonic.real_sph_harm": lambda R: harmonic.real_sph_harm(4, R[..., 0]),
    "matrix_to_quaternion_xyzw": rep.matrix_to_quaternion_xyzw,
    "rotation_angle": groups.rotation_angle,
    "rotation_angle of relative rotations": lambda R: groups.rotation_angle(R @ R[_REV]),
}
for _name in ("euler", "trig", "matrix", "6d", "quaternion", "sarr", "trig|C", "matrix|min", "6d|min"):
    _r = rep.get_representation(_name)
    PUBLIC[f"{_name} decode(encode)"] = (lambda r: lambda R: r.decode(r.encode(R, "II") * 1.3, "II"))(_r)
    PUBLIC[f"{_name} loss"] = (lambda r: lambda R: r.loss(r.encode(R, "II"), r.encode(R[_REV], "II"), "none", "II"))(_r)


@pytest.mark.parametrize("name", sorted(PUBLIC))
def test_public_map_gives_the_same_numbers_for_numpy_and_torch(name):
    out_np = PUBLIC[name](R)
    out_t = PUBLIC[name](torch.tensor(R))
    assert isinstance(out_np, np.ndarray) and isinstance(out_t, torch.Tensor)
    np.testing.assert_allclose(out_t.numpy(), out_np, rtol=1e-9, atol=1e-9)


def test_rotation_angle_is_one_formula_for_numpy_and_torch():
    """``sarr_viz.rotation_angle`` (the one angle formula, which ``d_G`` also uses): a tensor in
    gives a tensor out (float32 kept, on its device), agreeing with numpy and scipy; the shape
    check names the shape."""
    from scipy.spatial.transform import Rotation

    import sarr_viz

    assert sarr_viz.rotation_angle is groups.rotation_angle
    Rs = random_rotations(20000, 9)
    ref = Rotation.from_matrix(Rs).magnitude()
    got = sarr_viz.rotation_angle(Rs)
    assert got.dtype == np.float64 and np.abs(got - ref).max() < 1e-11
    t32 = sarr_viz.rotation_angle(torch.tensor(Rs, dtype=torch.float32))
    assert t32.dtype == torch.float32 and np.abs(t32.numpy() - ref).max() < 1e-3
    assert sarr_viz.rotation_angle(torch.eye(3, dtype=torch.int64)).dtype == torch.float64
    np.testing.assert_allclose(sarr_viz.rotation_angle(np.eye(3).tolist()), 0.0, atol=0.0)
    with pytest.raises(ValueError, match=r"\(\.\.\., 3, 3\) rotations, got shape \(4, 3\)"):
        sarr_viz.rotation_angle(torch.zeros(4, 3))


def test_rotation_angle_is_exact_near_0_and_pi():
    """The atan2 form keeps every digit at both ends, where arccos of the trace (near 0) and the
    former ``2 asin(|R - I| / sqrt 8)`` (near pi) lose half of them."""
    from scipy.spatial.transform import Rotation

    axes = random_rotations(200, 4)[:, :, 0]
    for theta in (1e-7, 1e-3, math.pi - 1e-3, math.pi - 1e-6, math.pi):
        Rs = Rotation.from_rotvec(axes * theta).as_matrix()
        np.testing.assert_allclose(groups.rotation_angle(Rs), theta, rtol=2e-9 if theta < 1 else 0, atol=4e-15 if theta < 1 else 2e-15)
