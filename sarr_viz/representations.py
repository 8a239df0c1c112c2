"""The six rotation representations of the paper's comparison, each default and canonic.

A :class:`Representation` turns rotations into regression targets and network outputs back
into rotations, and gives the loss the paper trains it with (SPEC §7, appendix C.3)::

    rep = get_representation("trig", "canonic")        # or get_representation("trig|C")
    target = rep.encode(R, kappa)                      # (B, 3, 3) -> (B, rep.size)
    loss = rep.loss(net(x), target)                    # cosine distance, 'sum' reduction
    R_hat = rep.decode(net(x), kappa)                  # (B, rep.size) -> (B, 3, 3)

numpy arrays and torch tensors are both accepted and returned as given (torch: batched,
differentiable, device and dtype kept).  ``kappa`` is one symmetry (a kappa tuple, a class
name, a :class:`~sarr_viz.symmetry.SymmetryClass`) for the whole batch, or one per sample
(a list of those, or a ``(B, 3)`` array of kappa with ``inf`` entries) when a batch mixes
classes; default forms ignore it.

Targets (``R`` maps model to camera; Euler angles intrinsic XYZ, SPEC §1):

=============  ====  ===================================================================
name           size  target (flattened, last axis)
=============  ====  ===================================================================
``euler``      3     ``(alpha, beta, gamma)`` radians; default: the branch of
                     :func:`~sarr_viz.sarr.matrix_to_euler` (alpha, gamma in (-pi, pi],
                     beta in [-pi/2, pi/2]); canonic: the canonic Euler angles, each in
                     ``[0, 2pi/kappa_i)`` (0 on a continuous axis).  L1 loss.
``matrix``     9     ``R`` row-major.
``6d``         6     the first two **columns** of ``R`` (Zhou et al. 2019), column after
                     column: ``[R00, R10, R20, R01, R11, R21]``.
``quaternion`` 4     unit quaternion, scalar last ``(x, y, z, w)`` as scipy, single cover:
                     ``w >= 0`` (where ``w == 0``, the first non-zero of x, y, z positive).
``trig``       6     ``[sin a, sin b, sin g, cos a, cos b, cos g]`` of the Euler angles
                     above (the SARR layout with kappa ``1,1,1``).
``sarr``       6     ``forward(R, kappa)`` flattened: ``[s_a, s_b, s_g, c_a, c_b, c_g]``
                     (:data:`sarr_viz.sarr.COMPONENTS` order).  Canonic by construction,
                     so it has only the ``canonic`` form.
=============  ====  ===================================================================

The canonic form ``|C`` of the first five encodes ``canonicalize(R, kappa)`` (the Euler
based ones use the canonic Euler angles themselves), so ``decode(encode(R))`` equals ``R``
for default forms and ``canonicalize(R, kappa)`` for canonic forms and SARR.

Decoding normalises first, as the paper does (SPEC §7): trig and SARR column by column
(each ``(sin, cos)`` pair), the matrix column by column followed by the nearest rotation
(SVD, so the result is a rotation), the quaternion as a whole, 6d by Gram-Schmidt; Euler
angles are used as they are.  One refinement for SARR: where ``nu`` is active (kappa with
``1 < kappa_x < inf`` such as ITODD ``2,2,2``) the beta/gamma columns are *not* unit length
by construction (``(sin(l b) nu_x, cos(l b))``), so those columns are scaled by the
network's overall scale, measured on the unit-length alpha column, instead of by their own
norm (which would bias ``cos``).  For every T-LESS class all columns are unit length and
this is exactly the paper's column-wise normalisation.

Losses (appendix C.3): cosine distance ``1 - cos(pred, target)`` between the flattened
vectors, L1 for Euler angles; reduction ``'sum'`` over the batch by default.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from . import sarr
from ._backend import EPS as _EPS
from ._backend import cat as _cat
from ._backend import cross as _cross
from ._backend import floating as _float
from ._backend import is_tensor as _is_torch
from ._backend import namespace
from ._backend import norm as _norm
from ._backend import rows_at_max as _rows_at_max
from ._backend import stack as _stack
from ._backend import swap_last as _swap
from ._backend import unit as _unit
from ._backend import where as _where
from .errors import InputError
from .sarr import _check_rot, matrix_to_canonical_euler
from .symmetry import Kappa, SymmetryClass, parse_kappa

__all__ = [
    "NAMES",
    "FORMS",
    "Representation",
    "REPRESENTATIONS",
    "get_representation",
    "all_representations",
    "matrix_to_quaternion",
    "quaternion_to_matrix",
    "sixd_to_matrix",
]

Name = Literal["euler", "matrix", "6d", "quaternion", "trig", "sarr"]
Form = Literal["default", "canonic"]
Reduction = Literal["sum", "mean", "none"]
NAMES: tuple[str, ...] = ("euler", "matrix", "6d", "quaternion", "trig", "sarr")
FORMS: tuple[str, ...] = ("default", "canonic")
_SIZES = {"euler": 3, "matrix": 9, "6d": 6, "quaternion": 4, "trig": 6, "sarr": 6}
_ALIASES = {"rotation_matrix": "matrix", "rotmat": "matrix", "mat": "matrix", "quat": "quaternion",
            "trigonometric": "trig", "sixd": "6d", "euler_angles": "euler"}


# --------------------------------------------------------------------------------------
# numpy / torch: the shared backend (sarr_viz._backend)


def _check_last(x: Any, size: int, what: str) -> None:
    shape = tuple(x.shape)
    if len(shape) < 1 or shape[-1] != size:
        raise ValueError(f"expected (..., {size}) {what}, got shape {shape}")


# --------------------------------------------------------------------------------------
# Conversions


def matrix_to_quaternion(R: Any) -> Any:
    """Unit quaternions ``(x, y, z, w)`` (scalar last) on the single cover ``w >= 0``.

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


def quaternion_to_matrix(q: Any) -> Any:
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


def _trig(angles: Any) -> Any:
    if _is_torch(angles):
        import torch

        return torch.cat([torch.sin(angles), torch.cos(angles)], dim=-1)
    return np.concatenate([np.sin(angles), np.cos(angles)], axis=-1)


# --------------------------------------------------------------------------------------
# Kappa per batch or per sample


def _is_number(v: Any) -> bool:
    if isinstance(v, (bool, np.bool_)):
        return False
    if isinstance(v, (int, float, np.integer, np.floating)):
        return True
    return isinstance(v, str) and v.strip().lower() in ("inf", "infinity")


def _kappa_groups(kappa: Any, batch_shape: tuple[int, ...]) -> list[tuple[Kappa, Any]]:
    """``[(kappa, index)]``: one group with index None, or per-sample groups of a 1-d batch."""
    if kappa is None:
        raise InputError("this representation needs the symmetry (kappa) of each sample; got kappa=None")
    if isinstance(kappa, (str, SymmetryClass)):
        return [(parse_kappa(kappa), None)]
    if _is_torch(kappa):
        kappa = kappa.detach().cpu().numpy()
    if isinstance(kappa, np.ndarray) and kappa.dtype != object:
        if kappa.shape == (3,):
            return [(parse_kappa(tuple(float(k) for k in kappa)), None)]
        if kappa.ndim != 2 or kappa.shape[1] != 3:
            raise ValueError(f"expected kappa of shape (3,) or (B, 3), got shape {kappa.shape}")
        per = [tuple(float(k) for k in row) for row in kappa]
    else:
        seq = list(kappa)
        if len(seq) == 3 and all(_is_number(v) for v in seq):
            return [(parse_kappa(seq), None)]
        per = seq
    if len(batch_shape) != 1 or len(per) != batch_shape[0]:
        raise ValueError(
            f"per-sample kappa needs a 1-d batch of the same length: {len(per)} kappa for batch shape {batch_shape}"
        )
    cache: dict[Any, Kappa] = {}
    parsed = []
    for k in per:
        key = k if isinstance(k, (str, tuple, SymmetryClass)) else tuple(k)
        if key not in cache:
            cache[key] = parse_kappa(k)
        parsed.append(cache[key])
    groups: dict[Kappa, list[int]] = {}
    for i, k in enumerate(parsed):
        groups.setdefault(k, []).append(i)
    if len(groups) == 1:
        return [(next(iter(groups)), None)]
    return [(k, np.asarray(idx)) for k, idx in groups.items()]


def _per_group(fn: Any, x: Any, kappa: Any, batch_ndim_tail: int) -> Any:
    """Apply ``fn(x_group, kappa)`` per kappa group and reassemble in batch order."""
    batch_shape = tuple(x.shape[: x.ndim - batch_ndim_tail])
    groups = _kappa_groups(kappa, batch_shape)
    if len(groups) == 1:
        return fn(x, groups[0][0])
    parts = []
    order = []
    for k, idx in groups:
        if _is_torch(x):
            import torch

            ti = torch.as_tensor(idx, device=x.device)
            parts.append(fn(x.index_select(0, ti), k))
        else:
            parts.append(fn(x[idx], k))
        order.append(idx)
    allidx = np.concatenate(order)
    inv = np.empty_like(allidx)
    inv[allidx] = np.arange(len(allidx))
    out = _cat(parts, 0)
    if _is_torch(out):
        import torch

        return out.index_select(0, torch.as_tensor(inv, device=out.device))
    return out[inv]


# --------------------------------------------------------------------------------------
# The representations


@dataclass(frozen=True)
class Representation:
    """One rotation representation in one form.

    Attributes:
        name: ``"euler"``, ``"matrix"``, ``"6d"``, ``"quaternion"``, ``"trig"`` or ``"sarr"``.
        form: ``"default"`` or ``"canonic"`` (SARR: ``"canonic"`` only).
        size: number of network outputs (the target's last axis).
        loss_kind: ``"cosine"`` (cosine distance) or ``"l1"`` (Euler angles).
    """

    name: str
    form: str

    @property
    def size(self) -> int:
        return _SIZES[self.name]

    @property
    def loss_kind(self) -> Literal["cosine", "l1"]:
        return "l1" if self.name == "euler" else "cosine"

    @property
    def needs_kappa(self) -> bool:
        """Whether :meth:`encode` / :meth:`decode` need the sample's symmetry."""
        return self.form == "canonic"

    @property
    def label(self) -> str:
        """Display name as in the paper's tables: ``"SARR"``, ``"trig|C"``, ``"6d"``."""
        if self.name == "sarr":
            return "SARR"
        return f"{self.name}|C" if self.form == "canonic" else self.name

    def __str__(self) -> str:
        return self.label

    # -- encode --------------------------------------------------------------------------
    def encode(self, R: Any, kappa: Any = None) -> Any:
        """Regression targets of rotations.

        Args:
            R: ``(..., 3, 3)`` rotations (numpy or torch; differentiable in torch).
            kappa: the symmetry, one for all or one per sample of a ``(B, 3, 3)`` batch
                (ignored by default forms).

        Returns:
            ``(..., size)`` targets, same type (and float dtype) as ``R``.
        """
        _check_rot(R)
        R = _float(R)
        if self.name == "sarr":
            return _per_group(lambda x, k: sarr.forward(x, k).reshape(*x.shape[:-2], 6), R, kappa, 2)
        if self.form == "canonic":
            if self.name in ("euler", "trig"):
                return _per_group(lambda x, k: self._from_angles(matrix_to_canonical_euler(x, k)), R, kappa, 2)
            return _per_group(lambda x, k: self._from_matrix(sarr.canonicalize(x, k)), R, kappa, 2)
        if self.name in ("euler", "trig"):
            return self._from_angles(sarr.matrix_to_euler(R))
        return self._from_matrix(R)

    def _from_angles(self, angles: Any) -> Any:
        return angles if self.name == "euler" else _trig(angles)

    def _from_matrix(self, R: Any) -> Any:
        lead = tuple(R.shape[:-2])
        if self.name == "matrix":
            return R.reshape(*lead, 9)
        if self.name == "6d":
            return _swap(R[..., :, :2]).reshape(*lead, 6)
        if self.name == "quaternion":
            return matrix_to_quaternion(R)
        raise AssertionError(self.name)

    # -- normalise / decode --------------------------------------------------------------
    def normalize(self, output: Any, kappa: Any = None) -> Any:
        """The paper's post-processing of raw network outputs, before decoding.

        Trig: each ``(sin, cos)`` pair to unit length; matrix: each column to unit length;
        quaternion: the whole vector; SARR: see the module notes; Euler, 6d: unchanged
        (6d is normalised by its Gram-Schmidt decoding).  Returns ``(..., size)``.
        """
        _check_last(output, self.size, f"{self.label} outputs")
        out = _float(output)
        if self.name == "quaternion":
            return _unit(out)
        if self.name == "matrix":
            lead = tuple(out.shape[:-1])
            return _unit(out.reshape(*lead, 3, 3), axis=-2).reshape(*lead, 9)
        if self.name == "trig":
            lead = tuple(out.shape[:-1])
            return _unit(out.reshape(*lead, 2, 3), axis=-2).reshape(*lead, 6)
        if self.name == "sarr":
            return _per_group(_normalize_sarr, out, kappa, 1)
        return out

    def decode(self, output: Any, kappa: Any = None) -> Any:
        """Rotations from network outputs (normalised first, see :meth:`normalize`).

        Args:
            output: ``(..., size)`` raw outputs or targets.
            kappa: the symmetry (canonic forms need it only to be consistent; SARR needs it).

        Returns:
            ``(..., 3, 3)`` rotations: for default forms the encoded rotation, for canonic
            forms and SARR its canonic rotation.
        """
        out = self.normalize(output, kappa)
        lead = tuple(out.shape[:-1])
        if self.name == "euler":
            return sarr.euler_to_matrix(out)
        if self.name == "trig":
            pairs = out.reshape(*lead, 2, 3)
            return sarr.euler_to_matrix(namespace(pairs).atan2(pairs[..., 0, :], pairs[..., 1, :]))
        if self.name == "matrix":
            return sarr.project_to_so3(out.reshape(*lead, 3, 3))
        if self.name == "6d":
            return sixd_to_matrix(out)
        if self.name == "quaternion":
            return quaternion_to_matrix(out)
        if self.name == "sarr":
            return _per_group(lambda x, k: sarr.inverse(x.reshape(*x.shape[:-1], 2, 3), k), out, kappa, 1)
        raise AssertionError(self.name)

    # -- loss ----------------------------------------------------------------------------
    def loss(self, pred: Any, target: Any, reduction: Reduction = "sum") -> Any:
        """The training loss between ``(..., size)`` predictions and targets.

        Cosine distance ``1 - cos(pred, target)`` per sample (L1 summed over the three
        angles for Euler), then ``reduction`` over the samples: ``"sum"`` (the paper),
        ``"mean"`` or ``"none"`` (per sample, shape ``(...)``).  torch in, a differentiable
        torch scalar out (finite gradients also for a zero prediction); numpy in, a float.
        """
        _check_last(pred, self.size, f"{self.label} predictions")
        if tuple(pred.shape) != tuple(target.shape):
            raise ValueError(f"prediction shape {tuple(pred.shape)} does not match target shape {tuple(target.shape)}")
        if _is_torch(pred):
            import torch

            target = torch.as_tensor(target, dtype=pred.dtype, device=pred.device)
            if self.loss_kind == "l1":
                per = (pred - target).abs().sum(-1)
            else:
                per = 1.0 - torch.nn.functional.cosine_similarity(pred, target, dim=-1, eps=1e-8)
        else:
            p, t = np.asarray(pred, np.float64), np.asarray(target, np.float64)
            if self.loss_kind == "l1":
                per = np.abs(p - t).sum(-1)
            else:
                denom = np.maximum(np.linalg.norm(p, axis=-1) * np.linalg.norm(t, axis=-1), 1e-8)
                per = 1.0 - (p * t).sum(-1) / denom
        if reduction == "none":
            return per
        if reduction == "sum":
            return per.sum() if _is_torch(per) else float(np.sum(per))
        if reduction == "mean":
            return per.mean() if _is_torch(per) else float(np.mean(per))
        raise ValueError(f"unknown reduction {reduction!r}; choose sum, mean or none")


def _normalize_sarr(out: Any, kappa: Kappa) -> Any:
    lead = tuple(out.shape[:-1])
    S = out.reshape(*lead, 2, 3)
    norms = _norm(S, axis=-2)  # (..., 1, 3)
    nu_x = 1 < kappa[0] < math.inf
    nu_y = 1 < kappa[1] < math.inf
    unit = [True, not nu_x, not (nu_x or nu_y)]
    if all(unit):
        return _unit(S, axis=-2).reshape(*lead, 6)
    # The network's overall scale, read off the unit-length columns.
    scale = sum(norms[..., i : i + 1] for i in range(3) if unit[i]) / sum(unit)
    divisors = _cat([norms[..., i : i + 1] if unit[i] else scale for i in range(3)], -1)
    if _is_torch(divisors):
        divisors = divisors.clamp_min(_EPS)
    else:
        divisors = np.maximum(divisors, _EPS)
    return (S / divisors).reshape(*lead, 6)


# --------------------------------------------------------------------------------------
# Registry


REPRESENTATIONS: dict[tuple[str, str], Representation] = {
    (n, f): Representation(n, f) for n in NAMES for f in FORMS if not (n == "sarr" and f == "default")
}


def all_representations() -> list[Representation]:
    """The 11 representations of the comparison: five default, five canonic, SARR."""
    return [REPRESENTATIONS[(n, "default")] for n in NAMES if n != "sarr"] + [
        REPRESENTATIONS[(n, "canonic")] for n in NAMES
    ]


def get_representation(name: str | Representation, form: str | None = None) -> Representation:
    """Look a representation up.

    Args:
        name: ``euler``, ``matrix``, ``6d``, ``quaternion``, ``trig``, ``sarr`` (case-insensitive;
            ``rotation_matrix``, ``quat``, ``trigonometric`` also accepted), optionally with the
            canonic suffix ``|C`` (``"trig|C"``) or ``:canonic``.
        form: ``"default"`` or ``"canonic"`` (``"C"`` too); None: from the suffix, else
            default (SARR: canonic).

    Raises:
        InputError: an unknown name or form, or SARR in the default form.
    """
    if isinstance(name, Representation):
        return name
    text = str(name).strip()
    suffix_form = None
    for sep in ("|", ":"):
        if sep in text:
            text, suf = text.split(sep, 1)
            suffix_form = "canonic" if suf.strip().lower() in ("c", "canonic") else suf.strip().lower()
    key = text.strip().lower()
    key = _ALIASES.get(key, key)
    if key not in NAMES:
        raise InputError(f"unknown representation {name!r}; choose from {', '.join(NAMES)} (add |C for the canonic form)")
    f = form if form is not None else suffix_form
    if f is None:
        f = "canonic" if key == "sarr" else "default"
    f = {"c": "canonic", "|c": "canonic", "canonical": "canonic"}.get(str(f).lower(), str(f).lower())
    if f not in FORMS:
        raise InputError(f"unknown representation form {form!r}; choose default or canonic")
    if key == "sarr" and f == "default":
        raise InputError("SARR is canonic by construction: use form 'canonic' (it has no default form)")
    return REPRESENTATIONS[(key, f)]

