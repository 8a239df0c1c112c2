"""The torch twin of :mod:`sarr_viz.sarr`: the same functions, the same names.

The implementation is shared (one code path over numpy or torch, chosen by the input's
type), so these are the very functions of :mod:`sarr_viz.sarr`; this module exists so
training code can say what it means.  Tensors stay on their device and dtype, and the
forward map is differentiable with finite gradients, gimbal lock included.
"""

from __future__ import annotations

from .sarr import (  # noqa: F401
    canonicalize,
    canonicalize_euler,
    euler_to_matrix,
    forward,
    forward_from_euler,
    inverse,
    inverse_to_euler,
    matrix_to_canonical_euler,
    matrix_to_euler,
    project_to_so3,
)

__all__ = [
    "canonicalize_euler",
    "matrix_to_canonical_euler",
    "canonicalize",
    "euler_to_matrix",
    "forward",
    "forward_from_euler",
    "inverse",
    "inverse_to_euler",
    "matrix_to_euler",
    "project_to_so3",
]
