"""Conversions between rotation matrices and the plain rotation formats (numpy or torch).

Unit quaternions in ``(x, y, z, w)`` order (scalar last, named by it) and the 6d
representation's Gram-Schmidt; :mod:`sarr_viz.representations` builds the training targets on
them.
"""

from __future__ import annotations

from typing import Any

from ._backend import check_rotations as _check_rot
from ._backend import cross as _cross
from ._backend import floating as _float
from ._backend import rows_at_max as _rows_at_max
from ._backend import stack as _stack
from ._backend import unit as _unit
from ._backend import where as _where

__all__ = ["matrix_to_quaternion_xyzw", "quaternion_xyzw_to_matrix", "sixd_to_matrix"]


def _check_last(x: Any, size: int, what: str) -> None:
    shape = tuple(x.shape)
    if len(shape) < 1 or shape[-1] != size:
        raise ValueError(f"expected (..., {size}) {what}, got shape {shape}")


def matrix_to_quaternion_xyzw(R: Any) -> Any:
    """Unit quaternions ``(x, y, z, w)`` (scalar last) on the single cover ``w >= 0``.

    Named by its order (as scipy's ``scalar_first`` names it): pytorch3d's
    ``matrix_to_quaternion`` is scalar first ``(w, x, y, z)``; this one is scalar last, as
    scipy's default and roma's ``rotmat_to_unitquat``.

    Args:
        R: ``(..., 3, 3)`` rotations, numpy or torch.

    Returns:
        ``(..., 4)``; where ``w == 0`` the first non-zero of ``x, y, z`` is positive (as
        scipy's ``as_quat(canonical=True)``).  Numerically stable: the largest of the four
        pivots is used.
    """
    _check_rot(R)
    R = _float(R)
    r00, r01, r02 = R[..., 0, 0], R[..., 0, 1], R[..., 0, 2]
    r10, r11, r12 = R[..., 1, 0], R[..., 1, 1], R[..., 1, 2]
    r20, r21, r22 = R[..., 2, 0], R[..., 2, 1], R[..., 2, 2]
    # Each row: 4 q_i q (up to a factor) for pivot i in (x, y, z, w).
    cands = _stack(
        [
            _stack([1 + r00 - r11 - r22, r01 + r10, r02 + r20, r21 - r12], -1),
            _stack([r01 + r10, 1 - r00 + r11 - r22, r12 + r21, r02 - r20], -1),
            _stack([r02 + r20, r12 + r21, 1 - r00 - r11 + r22, r10 - r01], -1),
            _stack([r21 - r12, r02 - r20, r10 - r01, 1 + r00 + r11 + r22], -1),
        ],
        -2,
    )
    diag = _stack([cands[..., i, i] for i in range(4)], -1)
    q = _unit(_rows_at_max(cands, diag))
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    flip = (w < 0) | ((w == 0) & ((x < 0) | ((x == 0) & ((y < 0) | ((y == 0) & (z < 0))))))
    return _where(flip[..., None], -q, q)


def quaternion_xyzw_to_matrix(q: Any) -> Any:
    """Rotations from ``(..., 4)`` quaternions ``(x, y, z, w)`` (normalised first) -> ``(..., 3, 3)``."""
    _check_last(q, 4, "quaternions (x, y, z, w)")
    q = _unit(_float(q))
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    rows = [
        _stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        _stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        _stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ]
    return _stack(rows, -2)


def sixd_to_matrix(v: Any) -> Any:
    """Gram-Schmidt: ``(..., 6)`` = two 3-vectors (first and second column) -> ``(..., 3, 3)``."""
    _check_last(v, 6, "6d vectors")
    v = _float(v)
    a1, a2 = v[..., 0:3], v[..., 3:6]
    b1 = _unit(a1)
    b2 = _unit(a2 - (b1 * a2).sum(-1)[..., None] * b1)
    b3 = _cross(b1, b2)
    return _stack([b1, b2, b3], -1)  # columns
