"""A tiny array-namespace shim so one implementation serves numpy and torch.

The SARR maths is written once against these few operations; ``namespace(x)`` picks the
numpy or torch flavour from the input.  torch is imported only when a tensor arrives.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np


class _Numpy:
    name = "numpy"
    pi = math.pi

    @staticmethod
    def asarray(x: Any, like: Any = None) -> np.ndarray:
        # Maths in float64 whatever the input; the caller casts back.
        return np.asarray(x, dtype=np.float64)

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

    @staticmethod
    def clip(x: np.ndarray, lo: float, hi: float) -> np.ndarray:
        return np.clip(x, lo, hi)

    @staticmethod
    def stack(xs: list, axis: int) -> np.ndarray:
        return np.stack(xs, axis=axis)



class _Torch:
    name = "torch"
    pi = math.pi

    def __init__(self) -> None:
        import torch

        self.t = torch

    def asarray(self, x: Any, like: Any = None) -> Any:
        t = self.t
        if not t.is_floating_point(x):
            x = x.to(t.float64)
        return x

    @staticmethod
    def out(x: Any, like: Any) -> Any:
        return x

    def sin(self, x):
        return self.t.sin(x)

    def cos(self, x):
        return self.t.cos(x)

    def arccos(self, x):
        return self.t.arccos(x)

    def atan2(self, y, x):
        return self.t.atan2(y, x)

    def sqrt(self, x):
        return self.t.sqrt(x)

    def abs(self, x):
        return self.t.abs(x)

    def sign(self, x):
        return self.t.sign(x)

    def floor(self, x):
        return self.t.floor(x)

    def remainder(self, x, p):
        return self.t.remainder(x, p)

    def where(self, c, a, b):
        t = self.t
        # Python scalars take the dtype of the tensor branch (or the default float dtype).
        ref = a if isinstance(a, t.Tensor) else b if isinstance(b, t.Tensor) else None
        dtype = ref.dtype if ref is not None else t.get_default_dtype()
        if not isinstance(a, t.Tensor):
            a = t.as_tensor(a, dtype=dtype, device=c.device)
        if not isinstance(b, t.Tensor):
            b = t.as_tensor(b, dtype=dtype, device=c.device)
        return t.where(c, a, b)

    def clip(self, x, lo, hi):
        return self.t.clamp(x, lo, hi)

    def stack(self, xs, axis):
        return self.t.stack(xs, dim=axis)



_NP = _Numpy()
_TORCH: _Torch | None = None


def is_tensor(x: Any) -> bool:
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
