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


class _Torch:
    name = "torch"
    pi = math.pi

    def __init__(self) -> None:
        import torch

        self.t = torch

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


def rows_at_max(M: Any, score: Any) -> Any:
    """``(..., k, n)``, ``(..., k)`` -> ``(..., n)``: each batch's row of ``M`` with the largest score."""
    return namespace(M).rows_at_max(M, score)
