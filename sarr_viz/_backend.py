"""The one numpy/torch shim: one implementation of the core maths serves numpy and torch.

``namespace(x)`` picks the numpy or torch flavour from the input; the SARR maths and the
representations are written once against its few operations.  The module-level helpers
(:func:`stack`, :func:`cat`, :func:`norm`, :func:`unit`, ...) dispatch on their first
argument, for code that mixes both.  torch is imported only when a tensor arrives.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

__all__ = [
    "namespace",
    "is_tensor",
    "is_single_precision",
    "floating",
    "stack",
    "cat",
    "norm",
    "unit",
    "cross",
    "swap_last",
    "where",
    "rows_at_max",
    "arccos_clipped",
    "project_so3",
    "EPS",
]

EPS = 1e-12  # the floor of a norm that is divided by


class _Numpy:
    name = "numpy"
    pi = math.pi

    @staticmethod
    def asarray(x: Any, like: Any = None) -> np.ndarray:
        # Maths in float64 whatever the input; the caller casts back.
        return np.asarray(x, dtype=np.float64)

    @staticmethod
    def floating(x: Any) -> np.ndarray:
        """float32 stays float32, anything else becomes float64 (no cast back needed)."""
        a = np.asarray(x)
        return a if a.dtype in (np.float32, np.float64) else a.astype(np.float64)

    @staticmethod
    def out(x: np.ndarray, like: Any) -> np.ndarray:
        like_dtype = np.asarray(like).dtype
        dtype = like_dtype if like_dtype in (np.float32, np.float64, np.float16) else np.float64
        return x.astype(dtype, copy=False)

    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)
    arccos = staticmethod(np.arccos)
    atan2 = staticmethod(np.arctan2)
    sqrt = staticmethod(np.sqrt)
    abs = staticmethod(np.abs)
    sign = staticmethod(np.sign)
    floor = staticmethod(np.floor)
    remainder = staticmethod(np.remainder)
    where = staticmethod(np.where)
    cross = staticmethod(np.cross)

    @staticmethod
    def clip(x: np.ndarray, lo: float, hi: float) -> np.ndarray:
        return np.clip(x, lo, hi)

    @staticmethod
    def clamp_min(x: np.ndarray, lo: float) -> np.ndarray:
        return np.maximum(x, lo)

    @staticmethod
    def stack(xs: Sequence[Any], axis: int) -> np.ndarray:
        return np.stack(xs, axis=axis)

    @staticmethod
    def cat(xs: Sequence[Any], axis: int) -> np.ndarray:
        return np.concatenate(xs, axis=axis)

    @staticmethod
    def norm(x: np.ndarray, axis: int = -1) -> np.ndarray:
        return np.linalg.norm(x, axis=axis, keepdims=True)

    @staticmethod
    def swap_last(x: np.ndarray) -> np.ndarray:
        return np.swapaxes(x, -1, -2)

    @staticmethod
    def rows_at_max(M: np.ndarray, score: np.ndarray) -> np.ndarray:
        best = np.argmax(score, axis=-1)
        return np.take_along_axis(M, best[..., None, None], axis=-2)[..., 0, :]

    @staticmethod
    def arccos_clipped(x: np.ndarray) -> np.ndarray:
        return np.arccos(np.clip(x, -1.0, 1.0))

    @staticmethod
    def project_so3(R: Any) -> np.ndarray:
        a = np.asarray(R)
        U, _, Vh = np.linalg.svd(np.asarray(a, dtype=np.float64))
        d = np.sign(np.linalg.det(U @ Vh))
        U = U.copy()
        U[..., :, 2] *= d[..., None]
        return (U @ Vh).astype(a.dtype if a.dtype == np.float32 else np.float64)


class _Torch:
    name = "torch"
    pi = math.pi

    def __init__(self) -> None:
        import torch

        self.t = torch
        self._procrustes: Any = None

    def asarray(self, x: Any, like: Any = None) -> Any:
        return self.floating(x)

    def floating(self, x: Any) -> Any:
        """A floating tensor keeps its dtype (and device); integers become float64."""
        return x if self.t.is_floating_point(x) else x.to(self.t.float64)

    @staticmethod
    def out(x: Any, like: Any) -> Any:
        return x

    def sin(self, x: Any) -> Any:
        return self.t.sin(x)

    def cos(self, x: Any) -> Any:
        return self.t.cos(x)

    def arccos(self, x: Any) -> Any:
        return self.t.arccos(x)

    def atan2(self, y: Any, x: Any) -> Any:
        return self.t.atan2(y, x)

    def sqrt(self, x: Any) -> Any:
        return self.t.sqrt(x)

    def abs(self, x: Any) -> Any:
        return self.t.abs(x)

    def sign(self, x: Any) -> Any:
        return self.t.sign(x)

    def floor(self, x: Any) -> Any:
        return self.t.floor(x)

    def remainder(self, x: Any, p: float) -> Any:
        return self.t.remainder(x, p)

    def where(self, c: Any, a: Any, b: Any) -> Any:
        t = self.t
        # Python scalars take the dtype of the tensor branch (or the default float dtype).
        ref = a if isinstance(a, t.Tensor) else b if isinstance(b, t.Tensor) else None
        dtype = ref.dtype if ref is not None else t.get_default_dtype()
        if not isinstance(a, t.Tensor):
            a = t.as_tensor(a, dtype=dtype, device=c.device)
        if not isinstance(b, t.Tensor):
            b = t.as_tensor(b, dtype=dtype, device=c.device)
        return t.where(c, a, b)

    def clip(self, x: Any, lo: float, hi: float) -> Any:
        return self.t.clamp(x, lo, hi)

    def clamp_min(self, x: Any, lo: float) -> Any:
        return x.clamp_min(lo)

    def stack(self, xs: Sequence[Any], axis: int) -> Any:
        return self.t.stack(list(xs), dim=axis)

    def cat(self, xs: Sequence[Any], axis: int) -> Any:
        return self.t.cat(list(xs), dim=axis)

    def norm(self, x: Any, axis: int = -1) -> Any:
        return x.norm(dim=axis, keepdim=True)

    def cross(self, a: Any, b: Any) -> Any:
        return self.t.linalg.cross(a, b, dim=-1)

    @staticmethod
    def swap_last(x: Any) -> Any:
        return x.transpose(-1, -2)

    def rows_at_max(self, M: Any, score: Any) -> Any:
        best = score.argmax(dim=-1)
        return self.t.gather(M, -2, best[..., None, None].expand(*best.shape, 1, M.shape[-1])).squeeze(-2)

    def arccos_clipped(self, x: Any) -> Any:
        t = self.t
        # Double-where: arccos only sees |x| < 1 (its derivative is infinite at +-1), so the
        # gradient is finite everywhere, 0 where the input is clipped; values as arccos(clip(x)).
        inside = x.abs() < 1.0
        safe = t.where(inside, x, t.zeros_like(x))
        ends = t.where(x > 0, t.zeros_like(x), t.full_like(x, math.pi))
        return t.where(inside, t.arccos(safe), ends)

    def project_so3(self, R: Any) -> Any:
        if self._procrustes is None:
            self._procrustes = _procrustes_function(self.t)
        return self._procrustes.apply(R)


def _procrustes_function(torch: Any) -> Any:
    """The torch autograd function of :func:`project_so3` (built once, when torch is first used).

    Forward: ``U diag(1, 1, d) V^T`` with ``d = sign det(U V^T)``.  Backward: with the signed
    singular values ``s' = (s1, s2, d s3)`` the result is the orthogonal polar factor of
    ``M = U' diag(s') V^T`` (``U' = U diag(1, 1, d)``), whose differential is
    ``U' Omega V^T`` with ``Omega_ij = (X_ij - X_ji) / (s'_i + s'_j)``, ``X = U'^T dM V``.  Its
    adjoint for an upstream gradient ``G`` is ``U' A V^T``, ``A_ij = (H_ij - H_ji) / (s'_i + s'_j)``,
    ``H = U'^T G V``: finite for repeated singular values (an exact rotation, all ``s = 1``),
    where torch's SVD backward divides by ``s_i^2 - s_j^2 = 0``.  Sums ``|s'_i + s'_j|`` below
    ``1e-12`` (float64; 1e-6 single precision) are damped to that floor with their sign, as
    roma's ``special_procrustes`` regularises; there the projection is not unique anyway.
    """

    class SpecialProcrustes(torch.autograd.Function):
        @staticmethod
        def forward(ctx: Any, M: Any) -> Any:
            U, S, Vh = torch.linalg.svd(M)
            d = torch.sign(torch.det(U @ Vh))
            D = torch.ones(M.shape[:-1], dtype=M.dtype, device=M.device)
            D[..., 2] = d
            Ud = U * D[..., None, :]
            ctx.save_for_backward(Ud, S * D, Vh)
            return Ud @ Vh

        @staticmethod
        def backward(ctx: Any, G: Any) -> Any:
            Ud, Sd, Vh = ctx.saved_tensors
            floor = 1e-12 if Sd.dtype == torch.float64 else 1e-6
            den = Sd[..., :, None] + Sd[..., None, :]
            den = torch.where(den.abs() < floor, torch.where(den < 0, -floor, floor), den)
            H = Ud.transpose(-1, -2) @ G @ Vh.transpose(-1, -2)
            A = (H - H.transpose(-1, -2)) / den
            return Ud @ A @ Vh

    return SpecialProcrustes


_NP = _Numpy()
_TORCH: _Torch | None = None


def is_tensor(x: Any) -> bool:
    """Whether ``x`` is a torch tensor (without importing torch)."""
    mod = type(x).__module__
    return mod.startswith("torch")


def namespace(x: Any) -> Any:
    """The numpy or torch flavour for ``x``."""
    global _TORCH
    if is_tensor(x):
        if _TORCH is None:
            _TORCH = _Torch()
        return _TORCH
    return _NP


def is_single_precision(xp: Any, like: Any) -> bool:
    if xp is _NP:
        return np.asarray(like).dtype in (np.float32, np.float16)
    t = xp.t
    return like.dtype in (t.float32, t.float16, t.bfloat16)


# --------------------------------------------------------------------------------------
# Dispatch on the first argument


def floating(x: Any) -> Any:
    """numpy: float32 stays float32, anything else float64; torch: a floating tensor is kept."""
    return namespace(x).floating(x)


def stack(xs: Sequence[Any], axis: int) -> Any:
    return namespace(xs[0]).stack(xs, axis)


def cat(xs: Sequence[Any], axis: int) -> Any:
    return namespace(xs[0]).cat(xs, axis)


def norm(x: Any, axis: int = -1) -> Any:
    """Euclidean norm along ``axis``, the axis kept (length 1)."""
    return namespace(x).norm(x, axis)


def unit(x: Any, axis: int = -1) -> Any:
    """``x`` scaled to unit length along ``axis`` (a norm below :data:`EPS` divides by EPS)."""
    xp = namespace(x)
    return x / xp.clamp_min(xp.norm(x, axis), EPS)


def cross(a: Any, b: Any) -> Any:
    """Cross product of ``(..., 3)`` vectors."""
    return namespace(a).cross(a, b)


def swap_last(x: Any) -> Any:
    """Swap the last two axes."""
    return namespace(x).swap_last(x)


def where(c: Any, a: Any, b: Any) -> Any:
    return namespace(c).where(c, a, b)


def arccos_clipped(x: Any) -> Any:
    """``arccos(clip(x, -1, 1))`` with finite torch gradients (0 where ``|x| >= 1``, where the
    derivative of arccos is infinite); the values are exactly those of the clipped arccos."""
    return namespace(x).arccos_clipped(x)


def project_so3(R: Any) -> Any:
    """Nearest rotation (SVD, det +1) to each ``(..., 3, 3)`` matrix.

    numpy: computed in float64, float32 stays float32.  torch: the dtype and device are kept
    and the backward is the damped polar-factor formula of :mod:`sarr_viz._procrustes`, finite
    at exact rotations (torch's SVD backward is NaN there: repeated singular values).
    """
    return namespace(R).project_so3(R)


def rows_at_max(M: Any, score: Any) -> Any:
    """``(..., k, n)``, ``(..., k)`` -> ``(..., n)``: each batch's row of ``M`` with the largest score."""
    return namespace(M).rows_at_max(M, score)
