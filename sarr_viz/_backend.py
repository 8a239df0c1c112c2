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
    "check_rotations",
    "einsum",
    "const_like",
    "complex_of",
    "take_rows",
    "amax",
    "clamp_min",
    "sqrt_floor",
    "cosine_similarity",
    "zeros_like_shape",
    "to_numpy",
    "as_scalar",
    "take_along",
    "grad_floor",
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

    einsum = staticmethod(np.einsum)

    @staticmethod
    def const(value: Any, like: Any) -> Any:
        return value

    @staticmethod
    def complex(re: Any, im: Any) -> Any:
        return re + 1j * im

    @staticmethod
    def take_rows(x: Any, idx: Any) -> Any:
        return x[idx]

    @staticmethod
    def amax(x: np.ndarray, axis: int = -1) -> np.ndarray:
        return x.max(axis)

    sqrt_floor = staticmethod(np.sqrt)

    @staticmethod
    def cosine_similarity(a: np.ndarray, b: np.ndarray, eps: float) -> np.ndarray:
        denom = np.maximum(np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1), eps)
        return (a * b).sum(-1) / denom

    @staticmethod
    def zeros(shape: tuple[int, ...], like: Any) -> np.ndarray:
        return np.zeros(shape, dtype=like.dtype)

    @staticmethod
    def to_numpy(x: Any) -> np.ndarray:
        return np.asarray(x)

    @staticmethod
    def as_scalar(x: Any) -> Any:
        return float(x)

    @staticmethod
    def take_along(P: np.ndarray, idx: np.ndarray, axis: int) -> np.ndarray:
        tail = P.ndim + axis  # idx covers the leading axes
        sel = idx.reshape(idx.shape + (1,) * (P.ndim - tail))
        return np.take_along_axis(P, sel, axis=axis).squeeze(axis)

    @staticmethod
    def grad_floor(x: np.ndarray) -> np.ndarray:
        return np.maximum(x, 0.0)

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

    def einsum(self, spec: str, *ops: Any) -> Any:
        return self.t.einsum(spec, *ops)

    def const(self, value: Any, like: Any) -> Any:
        return self.t.as_tensor(value, dtype=like.dtype, device=like.device)

    def complex(self, re: Any, im: Any) -> Any:
        return self.t.complex(re, im)

    def take_rows(self, x: Any, idx: Any) -> Any:
        return x.index_select(0, self.t.as_tensor(idx, device=x.device))

    @staticmethod
    def amax(x: Any, axis: int = -1) -> Any:
        return x.amax(axis)

    def sqrt_floor(self, x: Any) -> Any:
        return self.t.sqrt(x.clamp_min(1e-30))

    def cosine_similarity(self, a: Any, b: Any, eps: float) -> Any:
        return self.t.nn.functional.cosine_similarity(a, b, dim=-1, eps=eps)

    def zeros(self, shape: tuple[int, ...], like: Any) -> Any:
        return self.t.zeros(shape, dtype=like.dtype, device=like.device)

    @staticmethod
    def to_numpy(x: Any) -> np.ndarray:
        return x.detach().cpu().numpy()

    @staticmethod
    def as_scalar(x: Any) -> Any:
        return x

    @staticmethod
    def take_along(P: Any, idx: Any, axis: int) -> Any:
        tail = P.ndim + axis
        sel = idx.reshape(idx.shape + (1,) * (P.ndim - tail))
        shape = list(P.shape)
        shape[axis] = 1
        return P.gather(axis, sel.expand(*shape)).squeeze(axis)

    def grad_floor(self, x: Any) -> Any:
        return x.clamp_min(1e-30 if x.dtype == self.t.float64 else 1e-20)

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


def check_rotations(R: Any) -> None:
    """``ValueError`` naming the shape unless ``R`` is ``(..., 3, 3)`` (the one shape check)."""
    shape = tuple(R.shape)
    if len(shape) < 2 or shape[-2:] != (3, 3):
        raise ValueError(f"expected (..., 3, 3) rotation matrices, got shape {shape}")


def einsum(spec: str, *ops: Any) -> Any:
    """``np.einsum`` or ``torch.einsum``, by the first operand (the others must be of its kind)."""
    return namespace(ops[0]).einsum(spec, *ops)


def const_like(value: Any, like: Any) -> Any:
    """A numpy constant ``value`` as an array of ``like``'s kind (torch: its dtype and device)."""
    return namespace(like).const(value, like)


def complex_of(re: Any, im: Any) -> Any:
    """The complex array ``re + i im``."""
    return namespace(re).complex(re, im)


def take_rows(x: Any, idx: Any) -> Any:
    """``x[idx]`` along the first axis for an integer index array ``idx`` (torch: ``index_select``)."""
    return namespace(x).take_rows(x, idx)


def amax(x: Any, axis: int = -1) -> Any:
    """The largest entry along ``axis`` (the axis dropped)."""
    return namespace(x).amax(x, axis)


def clamp_min(x: Any, lo: float) -> Any:
    """``max(x, lo)`` elementwise."""
    return namespace(x).clamp_min(x, lo)


def sqrt_floor(x: Any) -> Any:
    """``sqrt(x)`` of ``x >= 0``; torch floors ``x`` at 1e-30 first, so the gradient stays finite
    at 0 (numpy: the plain square root)."""
    return namespace(x).sqrt_floor(x)


def cosine_similarity(a: Any, b: Any, eps: float = 1e-8) -> Any:
    """Cosine of the angle between ``(..., n)`` vectors -> ``(...)``; torch's
    ``cosine_similarity`` for tensors, ``a.b / max(|a| |b|, eps)`` for numpy."""
    return namespace(a).cosine_similarity(a, b, eps)


def zeros_like_shape(shape: tuple[int, ...], like: Any) -> Any:
    """Zeros of ``shape`` with ``like``'s kind and dtype (torch: and device)."""
    return namespace(like).zeros(shape, like)


def to_numpy(x: Any) -> np.ndarray:
    """A numpy array of ``x`` (a tensor is detached and copied to the CPU)."""
    return namespace(x).to_numpy(x)


def as_scalar(x: Any) -> Any:
    """A 0-d result as the caller's kind expects it: numpy a Python float, torch the 0-d tensor
    (kept in the graph)."""
    return namespace(x).as_scalar(x)


def take_along(P: Any, idx: Any, axis: int) -> Any:
    """``P[..., idx, ...]`` per leading index: ``idx`` has the shape of ``P``'s axes before
    ``axis`` (negative); that axis is dropped.  E.g. ``(..., g, 3, 3), (...)`` -> ``(..., 3, 3)``."""
    return namespace(P).take_along(P, idx, axis)


def grad_floor(x: Any) -> Any:
    """``x >= 0`` floored for a square root: numpy at 0 (rounding), torch at 1e-30 (float64) or
    1e-20 (single precision), so the square root's gradient stays finite at 0."""
    return namespace(x).grad_floor(x)


def arccos_clipped(x: Any) -> Any:
    """``arccos(clip(x, -1, 1))`` with finite torch gradients (0 where ``|x| >= 1``, where the
    derivative of arccos is infinite); the values are exactly those of the clipped arccos."""
    return namespace(x).arccos_clipped(x)


def project_so3(R: Any) -> Any:
    """Nearest rotation (SVD, det +1) to each ``(..., 3, 3)`` matrix.

    numpy: computed in float64, float32 stays float32.  torch: the dtype and device are kept
    and the backward is the damped polar-factor formula of :func:`_procrustes_function` (in this
    module), finite at exact rotations (torch's SVD backward is NaN there: repeated singular values).
    """
    return namespace(R).project_so3(R)


def rows_at_max(M: Any, score: Any) -> Any:
    """``(..., k, n)``, ``(..., k)`` -> ``(..., n)``: each batch's row of ``M`` with the largest score."""
    return namespace(M).rows_at_max(M, score)
