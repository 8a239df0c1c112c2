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

Beyond the paper (SPEC §9), for any rotation group -- also those no kappa expresses (``T``,
``I``, tilted frames), given per sample as :class:`~sarr_viz.mapping.GroupClass` or any spec
:func:`~sarr_viz.mapping.resolve_object_class` reads:

=================  ==========  ===========================================================
``harmonic``       dim(G)      the harmonic embedding ``h_G(R)`` (:mod:`sarr_viz.harmonic`),
                               unit length, invariant: ``h_G(R @ g) = h_G(R)``.  Cosine loss on
                               the embedding; decoded by :func:`sarr_viz.harmonic.decode` to the
                               class member nearest the identity.  One network for several
                               groups: :meth:`Representation.bind` lays the groups' embeddings
                               side by side (one block per class, ``size`` the sum of their
                               dims); a sample's loss and decoding use its class's block.  A
                               group dense in SO(3) (a sphere) has dim 0: no loss, the identity.
``matrix|min``     9           ``R`` (as ``matrix``), trained with the loss minimised over the
``6d|min``         6           object's symmetries, ``min_{g in G} loss(pred, encode(R @ g))``
                               (PoseCNN's ShapeMatch idea; CosyPose, GDR-Net); decoded as the
                               default form (any member of the pose's class).
=================  ==========  ===========================================================

The min-over-symmetries loss is exact for every group, with no sampling: the cosine of a
matrix or 6d prediction against ``encode(R g)`` is ``tr(M g) / (|pred| |encode(R)|)`` with
``M = Q^T R`` (``Q`` the prediction as a 3x3 matrix, its third column 0 for 6d) and
``|encode(R g)|`` the same for every ``g``.  Finite groups take the largest ``tr(M g)`` over
all elements (one batched product); a continuous axis ``u`` with coset representatives ``h``
has the closed form ``max_phi tr(M h turn(u, phi)) = u.N.u + sqrt(a^2 + b^2)``, ``N = M h``,
``a = tr N - u.N.u``, ``b = tr(N [u]x)`` (the same maximisation as ``d_G``); a group dense in
SO(3) gives loss 0 (every pose is right).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Literal, Sequence

import numpy as np

from . import harmonic, sarr
from ._backend import EPS as _EPS
from ._backend import (
    amax,
    as_scalar,
    clamp_min,
    cosine_similarity,
    einsum,
    namespace,
    take_rows,
    to_numpy,
    zeros_like_shape,
)
from ._backend import cat as _cat
from ._backend import check_rotations as _check_rot
from ._backend import const_like as _const
from ._backend import floating as _float
from ._backend import norm as _norm
from ._backend import stack as _stack
from ._backend import swap_last as _swap
from ._backend import unit as _unit
from .conversions import _check_last, matrix_to_quaternion_xyzw, quaternion_xyzw_to_matrix, sixd_to_matrix
from .errors import InputError
from .groups import RotationGroup, axis_best_trace, axis_trace_terms
from .mapping import GroupClass, ObjectClass, resolve_object_class
from .sarr import matrix_to_canonical_euler
from .symmetry import Kappa, SymmetryClass, SymmetryError, parse_group

__all__ = [
    "NAMES",
    "FORMS",
    "Representation",
    "REPRESENTATIONS",
    "get_representation",
    "all_representations",
    "group_representations",
    "every_representation",
    "checked_representations",
    "matrix_to_quaternion_xyzw",
    "quaternion_xyzw_to_matrix",
    "sixd_to_matrix",
]

Name = Literal["euler", "matrix", "6d", "quaternion", "trig", "sarr", "harmonic"]
Form = Literal["default", "canonic", "min", "invariant"]
Reduction = Literal["sum", "mean", "none"]
NAMES: tuple[str, ...] = ("euler", "matrix", "6d", "quaternion", "trig", "sarr", "harmonic")
FORMS: tuple[str, ...] = ("default", "canonic", "min", "invariant")
_FORMS_OF: dict[str, tuple[str, ...]] = {n: ("default", "canonic") for n in ("euler", "quaternion", "trig")}
_FORMS_OF.update({"matrix": ("default", "canonic", "min"), "6d": ("default", "canonic", "min"), "sarr": ("canonic",),
                  "harmonic": ("invariant",)})
_ALIASES = {"rotation_matrix": "matrix", "rotmat": "matrix", "mat": "matrix", "quat": "quaternion",
            "trigonometric": "trig", "sixd": "6d", "euler_angles": "euler"}


# --------------------------------------------------------------------------------------
# The conversions live in sarr_viz.conversions; the trig encoding of Euler angles


def _trig(angles: Any) -> Any:
    xp = namespace(angles)
    return _cat([xp.sin(angles), xp.cos(angles)], -1)


# --------------------------------------------------------------------------------------
# The symmetry per batch or per sample


def _is_number(v: Any) -> bool:
    if isinstance(v, (bool, np.bool_)):
        return False
    if isinstance(v, (int, float, np.integer, np.floating)):
        return True
    return isinstance(v, str) and v.strip().lower() in ("inf", "infinity")


_SINGLE = (str, SymmetryClass, GroupClass, RotationGroup)


def _as_class(value: Any) -> ObjectClass:
    try:
        return resolve_object_class(value)
    except SymmetryError as exc:
        raise InputError(str(exc)) from None


def _per_sample_specs(sym: Any, batch_shape: tuple[int, ...]) -> list[Any] | None:
    """The per-sample symmetries of a 1-d batch, or None where ``sym`` is one for all."""
    if isinstance(sym, _SINGLE):
        return None
    if hasattr(sym, "shape"):  # a kappa array or tensor
        sym = to_numpy(sym)
    if isinstance(sym, np.ndarray) and sym.dtype != object:
        if sym.shape == (3,):
            return None
        if sym.ndim != 2 or sym.shape[1] != 3:
            raise ValueError(f"expected kappa of shape (3,) or (B, 3), got shape {sym.shape}")
        per: list[Any] = [tuple(float(k) for k in row) for row in sym]
    else:
        per = list(sym)
        if len(per) == 3 and all(_is_number(v) for v in per):
            return None
    if len(batch_shape) != 1 or len(per) != batch_shape[0]:
        raise ValueError(
            f"per-sample symmetries need a 1-d batch of the same length: {len(per)} for batch shape {batch_shape}"
        )
    return per


def _sample_classes(sym: Any, batch_shape: tuple[int, ...]) -> list[tuple[ObjectClass, Any]]:
    """``[(class, index)]``: one class with index None, or the classes of a 1-d batch's samples.

    ``sym`` is one symmetry (a kappa, class, group spec, :class:`~sarr_viz.mapping.GroupClass`
    or :class:`~sarr_viz.groups.RotationGroup`) or one per sample (a list of those, or a
    ``(B, 3)`` kappa array with ``inf`` entries).
    """
    if sym is None:
        raise InputError("this representation needs the symmetry of each sample (a kappa, class or group); got None")
    per = _per_sample_specs(sym, batch_shape)
    if per is None:
        single = tuple(float(k) for k in np.asarray(sym).reshape(3)) if not isinstance(sym, _SINGLE) else sym
        return [(_as_class(single), None)]
    cache: dict[Any, ObjectClass] = {}
    groups: dict[ObjectClass, list[int]] = {}
    for i, k in enumerate(per):
        key = k if isinstance(k, (str, tuple, SymmetryClass, GroupClass)) else id(k)
        c = cache.get(key)
        if c is None:
            c = cache[key] = _as_class(tuple(k) if isinstance(k, list) else k)
        groups.setdefault(c, []).append(i)
    if len(groups) == 1:
        return [(next(iter(groups)), None)]
    return [(c, np.asarray(idx)) for c, idx in groups.items()]


def _take(x: Any, idx: Any) -> Any:
    if idx is None:
        return x
    return take_rows(x, idx)


def _per_group(fn: Any, x: Any, sym: Any, batch_ndim_tail: int, *more: Any) -> Any:
    """Apply ``fn(x_part, *more_parts, cls)`` per class of the samples; reassemble in batch order."""
    batch_shape = tuple(x.shape[: x.ndim - batch_ndim_tail])
    groups = _sample_classes(sym, batch_shape)
    if len(groups) == 1:
        return fn(x, *more, groups[0][0])
    parts = [fn(_take(x, idx), *(_take(m, idx) for m in more), c) for c, idx in groups]
    allidx = np.concatenate([idx for _, idx in groups])
    inv = np.empty_like(allidx)
    inv[allidx] = np.arange(len(allidx))
    return _take(_cat(parts, 0), inv)


def _kappa_of(c: ObjectClass) -> Kappa:
    """The class's kappa, or one line saying why SARR and the ``|C`` forms cannot be used."""
    if c.kappa is None:
        raise InputError(
            f"class {c.name} ({c.group().type_name}) has no per-axis kappa: SARR and the canonic |C forms cannot "
            "express it (SPEC §9); use harmonic, matrix|min or 6d|min"
        )
    return c.kappa


# --------------------------------------------------------------------------------------
# The min-over-symmetries loss and the harmonic layout


def _best_trace(M: Any, group: RotationGroup) -> Any:
    """``max_{g in G} tr(M g)`` of ``(..., 3, 3)`` matrices -> ``(...)``, exactly.

    Finite groups: every element (one batched product).  A continuous axis ``u`` with coset
    representatives ``h``: the closed form of :func:`~sarr_viz.groups.axis_best_trace` on
    ``N = M h`` (the maximisation ``d_G`` makes, here the value alone: no angle, so the
    gradient stays finite where the turn is undetermined).
    """
    els = _const(group.elements, M)
    if group.axis is None:
        return amax(einsum("...ij,gji->...g", M, els), -1)
    N = einsum("...ij,hjk->...hik", M, els)
    return amax(axis_best_trace(*axis_trace_terms(N, group.axis)), -1)


def _min_cosine(name: str, pred: Any, target: Any, group: RotationGroup) -> Any:
    """Per-sample ``min_{g in G} (1 - cos(pred, encode(R g)))`` for ``matrix`` or ``6d``, ``R``
    read back from the target: ``(B, size)`` twice -> ``(B,)``."""
    if group.is_so3:
        return pred.sum(-1) * 0.0  # every pose is right (kept in the graph)
    lead = tuple(pred.shape[:-1])
    if name == "matrix":
        R, Q = target.reshape(*lead, 3, 3), pred.reshape(*lead, 3, 3)
    else:
        R = sixd_to_matrix(target)
        zero = pred[..., 0:3] * 0.0
        Q = _stack([pred[..., 0:3], pred[..., 3:6], zero], -1)  # the two predicted columns, then 0
    M = _swap(Q) @ R
    # |encode(R g)| = |encode(R)| for every g (its columns are unit and orthogonal).
    denom = _norm(pred, axis=-1)[..., 0] * _norm(target, axis=-1)[..., 0]
    return 1.0 - _best_trace(M, group) / clamp_min(denom, 1e-8)


def _layout(blocks: tuple[tuple[str, str], ...]) -> dict[str, tuple[slice, RotationGroup]]:
    """Class name -> (its slice of the harmonic output, its group), blocks side by side."""
    return _layout_for(blocks, harmonic.C1_COLUMNS)  # the C1 blocks' size follows the setting


@lru_cache(maxsize=64)
def _layout_for(blocks: tuple[tuple[str, str], ...], c1_columns: int) -> dict[str, tuple[slice, RotationGroup]]:
    out, start = {}, 0
    for name, spec in blocks:
        g = parse_group(spec)
        d = harmonic.dim(g)
        out[name] = (slice(start, start + d), g)
        start += d
    return out


def _plain_loss(kind: str, pred: Any, target: Any) -> Any:
    """Per-sample cosine distance (``"cosine"``) or summed absolute difference (``"l1"``)."""
    if kind == "l1":
        return namespace(pred).abs(pred - target).sum(-1)
    if pred.shape[-1] == 0:
        return pred.sum(-1) * 0.0  # kept in the graph
    return 1.0 - cosine_similarity(pred, target, 1e-8)


# --------------------------------------------------------------------------------------
# One class per representation: what its name means


class _Codec:
    """What one representation name means: its size, how a rotation (or its Euler angles) is
    encoded, the post-processing of raw outputs, the decoding, the loss kind.  A new
    representation is one subclass and one line in :data:`_CODECS` (and its forms in ``_FORMS_OF``).

    ``rep`` (the :class:`Representation`) and ``kappa`` are passed to the methods that need the
    form, the harmonic blocks or the samples' symmetries.
    """

    size: int | None = None  # None: depends on the groups (harmonic)
    loss_kind: Literal["cosine", "l1"] = "cosine"
    from_euler = False  # encoded from the (canonic) Euler angles rather than the matrix
    label: str | None = None  # the display name where it is not the name with its form suffix
    per_class_blocks = False  # bound to classes, one output block per class (harmonic)
    checked = False  # measured by ``sarr-viz check`` (sarr_viz.analysis)
    components: tuple[str, ...] = ()  # the output components' names (() where the group decides)

    def component_names(self, rep: "Representation", group: RotationGroup) -> tuple[str, ...]:
        return self.components

    def lipschitz(self, rep: "Representation", group: RotationGroup) -> float | None:
        """A bound on ``|encode(R1) - encode(R2)| / angle(R1, R2)`` that holds everywhere, or None."""
        return None

    def settings(self) -> dict[str, Any]:
        """Module settings that change what this representation computes (recorded with runs)."""
        return {}

    def from_angles(self, angles: Any) -> Any:
        raise AssertionError(type(self).__name__)

    def from_matrix(self, R: Any) -> Any:
        raise AssertionError(type(self).__name__)

    def encode(self, rep: "Representation", R: Any, kappa: Any) -> Any:
        """Targets of ``(..., 3, 3)`` float rotations: the rotation's (default, ``|min``) or its
        canonic rotation's (``|C``) angles or matrix."""
        if rep.form == "canonic":
            if self.from_euler:
                return _per_group(lambda x, c: self.from_angles(matrix_to_canonical_euler(x, _kappa_of(c))), R, kappa, 2)
            return _per_group(lambda x, c: self.from_matrix(sarr.canonicalize(x, _kappa_of(c))), R, kappa, 2)
        return self.from_angles(sarr.matrix_to_euler(R)) if self.from_euler else self.from_matrix(R)

    def normalize(self, rep: "Representation", out: Any, kappa: Any) -> Any:
        return out

    def decode(self, rep: "Representation", out: Any, kappa: Any) -> Any:
        raise AssertionError(type(self).__name__)

    def loss(self, rep: "Representation", pred: Any, target: Any, kappa: Any) -> Any:
        """Per-sample loss of the default and canonic forms."""
        return _plain_loss(self.loss_kind, pred, target)


class _Euler(_Codec):
    size, loss_kind, from_euler, components = 3, "l1", True, ("alpha", "beta", "gamma")

    def from_angles(self, angles: Any) -> Any:
        return angles

    def decode(self, rep: "Representation", out: Any, kappa: Any) -> Any:
        return sarr.euler_to_matrix(out)


class _Trig(_Codec):
    size, from_euler, components = 6, True, sarr.COMPONENTS

    def from_angles(self, angles: Any) -> Any:
        return _trig(angles)

    def normalize(self, rep: "Representation", out: Any, kappa: Any) -> Any:
        lead = tuple(out.shape[:-1])
        return _unit(out.reshape(*lead, 2, 3), axis=-2).reshape(*lead, 6)

    def decode(self, rep: "Representation", out: Any, kappa: Any) -> Any:
        pairs = out.reshape(*tuple(out.shape[:-1]), 2, 3)
        return sarr.euler_to_matrix(namespace(pairs).atan2(pairs[..., 0, :], pairs[..., 1, :]))


class _Matrix(_Codec):
    size, components = 9, tuple(f"r{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3))

    def from_matrix(self, R: Any) -> Any:
        return R.reshape(*tuple(R.shape[:-2]), 9)

    def normalize(self, rep: "Representation", out: Any, kappa: Any) -> Any:
        lead = tuple(out.shape[:-1])
        return _unit(out.reshape(*lead, 3, 3), axis=-2).reshape(*lead, 9)

    def decode(self, rep: "Representation", out: Any, kappa: Any) -> Any:
        return sarr.project_to_so3(out.reshape(*tuple(out.shape[:-1]), 3, 3))


class _SixD(_Codec):
    size, components = 6, tuple(f"r{i}{j}" for j in (1, 2) for i in (1, 2, 3))  # the first two columns

    def from_matrix(self, R: Any) -> Any:
        return _swap(R[..., :, :2]).reshape(*tuple(R.shape[:-2]), 6)

    def decode(self, rep: "Representation", out: Any, kappa: Any) -> Any:
        return sixd_to_matrix(out)


class _Quaternion(_Codec):
    size, components = 4, ("x", "y", "z", "w")

    def from_matrix(self, R: Any) -> Any:
        return matrix_to_quaternion_xyzw(R)

    def normalize(self, rep: "Representation", out: Any, kappa: Any) -> Any:
        return _unit(out)

    def decode(self, rep: "Representation", out: Any, kappa: Any) -> Any:
        return quaternion_xyzw_to_matrix(out)


class _Sarr(_Codec):
    size, label, checked, components = 6, "SARR", True, sarr.COMPONENTS

    def encode(self, rep: "Representation", R: Any, kappa: Any) -> Any:
        return _per_group(lambda x, c: sarr.forward(x, _kappa_of(c)).reshape(*x.shape[:-2], 6), R, kappa, 2)

    def normalize(self, rep: "Representation", out: Any, kappa: Any) -> Any:
        return _per_group(lambda x, c: _normalize_sarr(x, _kappa_of(c)), out, kappa, 1)

    def decode(self, rep: "Representation", out: Any, kappa: Any) -> Any:
        return _per_group(lambda x, c: sarr.inverse(x.reshape(*x.shape[:-1], 2, 3), _kappa_of(c)), out, kappa, 1)


class _Harmonic(_Codec):
    per_class_blocks = checked = True

    def component_names(self, rep: "Representation", group: RotationGroup) -> tuple[str, ...]:
        return tuple(harmonic.embedding_info(group).names)

    def lipschitz(self, rep: "Representation", group: RotationGroup) -> float | None:
        # The norm of a rotation generator on band l is l (with |h| = 1): the largest band bounds it.
        return float(max(harmonic.embedding_info(group).bands, default=0))

    def settings(self) -> dict[str, Any]:
        return {"harmonic_c1_columns": int(harmonic.C1_COLUMNS)}  # C1's size and numbers

    def loss(self, rep: "Representation", pred: Any, target: Any, kappa: Any) -> Any:
        return _per_group(lambda p, t, c: _plain_loss("cosine", p[..., rep._block(c)[0]], t[..., rep._block(c)[0]]),
                          pred, kappa, 1, target)

    def encode(self, rep: "Representation", R: Any, kappa: Any) -> Any:
        return rep._encode_harmonic(R, kappa)

    def decode(self, rep: "Representation", out: Any, kappa: Any) -> Any:
        if not rep.blocks and isinstance(kappa, RotationGroup):
            return harmonic.decode(out, kappa)  # the group as given
        return _per_group(lambda x, c: harmonic.decode(x[..., rep._block(c)[0]], rep._block(c)[1]), out, kappa, 1)


_CODECS: dict[str, _Codec] = {"euler": _Euler(), "matrix": _Matrix(), "6d": _SixD(), "quaternion": _Quaternion(),
                              "trig": _Trig(), "sarr": _Sarr(), "harmonic": _Harmonic()}


# --------------------------------------------------------------------------------------
# The representations


@dataclass(frozen=True)
class Representation:
    """One rotation representation in one form.

    Attributes:
        name: ``"euler"``, ``"matrix"``, ``"6d"``, ``"quaternion"``, ``"trig"``, ``"sarr"`` or
            ``"harmonic"``.
        form: ``"default"``, ``"canonic"`` (SARR: only that), ``"min"`` (matrix and 6d: the
            loss minimised over the symmetries) or ``"invariant"`` (harmonic: only that).
        blocks: harmonic bound to classes (:meth:`bind`): ``(class name, group spec)`` per
            block of the output, side by side; ``()`` unbound (one group per call).
        size: number of network outputs (the target's last axis).
        loss_kind: ``"cosine"`` (cosine distance) or ``"l1"`` (Euler angles).
    """

    name: str
    form: str
    blocks: tuple[tuple[str, str], ...] = ()

    @property
    def _codec(self) -> _Codec:
        return _CODECS[self.name]

    @property
    def size(self) -> int:
        size = self._codec.size
        if size is not None:
            return size
        if not self.blocks:
            raise InputError("the harmonic representation's size depends on the groups: bind it to the classes first "
                             "(rep.bind(classes)), or give the group (rep.size_for(group))")
        return sum(sl.stop - sl.start for sl, _ in _layout(self.blocks).values())

    def size_for(self, sym: Any = None, batch_shape: tuple[int, ...] = ()) -> int:
        """The size for the symmetry ``sym`` (an unbound harmonic: its group's dimension;
        per-sample symmetries of a ``batch_shape`` batch must then share one group)."""
        if self._codec.size is not None or self.blocks:
            return self.size
        return harmonic.dim(self._single_group(_sample_classes(sym, batch_shape)))

    @property
    def loss_kind(self) -> Literal["cosine", "l1"]:
        return self._codec.loss_kind

    @property
    def needs_kappa(self) -> bool:
        """Whether :meth:`encode` / :meth:`decode` need each sample's kappa (canonic forms, SARR)."""
        return self.form == "canonic"

    @property
    def needs_symmetry(self) -> bool:
        """Whether encoding, the loss or decoding need each sample's symmetry (all but default forms)."""
        return self.form != "default"

    @property
    def symmetric(self) -> bool:
        """Symmetry-aware, but predicting any member of the pose's class (harmonic: the one nearest
        the identity; ``|min``: the network's): canonicalize its output for AR_C."""
        return self.form in ("min", "invariant")

    @property
    def label(self) -> str:
        """Display name: ``"SARR"``, ``"trig|C"``, ``"6d"``, ``"matrix|min"``, ``"harmonic"``."""
        if self._codec.label is not None:
            return self._codec.label
        return {"canonic": f"{self.name}|C", "min": f"{self.name}|min"}.get(self.form, self.name)

    def __str__(self) -> str:
        return self.label

    @property
    def per_class_blocks(self) -> bool:
        """One output block per class once bound (harmonic), not one network head per class."""
        return self._codec.per_class_blocks

    def components(self, sym: Any) -> tuple[str, ...]:
        """The names of the ``encode`` output components for the symmetry ``sym`` (one class or group)."""
        return self._codec.component_names(self, self._one_group(sym))

    def lipschitz(self, sym: Any) -> float | None:
        """A bound on ``|encode(R1) - encode(R2)| / angle(R1, R2)`` (radians) for ``sym`` that holds
        everywhere (harmonic: its largest band), or None (none known, or a jump: SARR at gimbal lock)."""
        return self._codec.lipschitz(self, self._one_group(sym))

    @property
    def settings(self) -> dict[str, Any]:
        """The module settings that change this representation's numbers (harmonic:
        ``{"harmonic_c1_columns": 3}``; ``{}`` for the others): runs and checkpoints record them."""
        return self._codec.settings()

    def bind(self, classes: Sequence[Any]) -> "Representation":
        """This representation for a network trained on ``classes`` (kappa, class or group specs).

        Harmonic: one output block per distinct class, in order (a sample's loss and decoding
        use its class's block); every other representation is returned unchanged.
        """
        if not self._codec.per_class_blocks:
            return self
        blocks: dict[str, str] = {}
        for c in classes:
            oc = _as_class(c)
            blocks.setdefault(oc.name, oc.group().spec())
        return Representation(self.name, self.form, tuple(blocks.items()))

    # -- encode --------------------------------------------------------------------------
    def encode(self, R: Any, kappa: Any = None) -> Any:
        """Regression targets of rotations.

        Args:
            R: ``(..., 3, 3)`` rotations (numpy or torch; differentiable in torch).
            kappa: the symmetry -- a kappa, class, group spec or
                :class:`~sarr_viz.mapping.GroupClass` -- one for all or one per sample of a
                ``(B, 3, 3)`` batch (ignored by default and ``|min`` forms).

        Returns:
            ``(..., size)`` targets, same type (and float dtype) as ``R``.
        """
        _check_rot(R)
        return self._codec.encode(self, _float(R), kappa)

    # -- harmonic ------------------------------------------------------------------------
    @staticmethod
    def _one_group(sym: Any) -> RotationGroup:
        """The group of one symmetry; a :class:`~sarr_viz.groups.RotationGroup` as given (the order of its
        elements decides the last digits of a harmonic decode), not its class's group."""
        return sym if isinstance(sym, RotationGroup) else Representation._single_group(_sample_classes(sym, ()))

    @staticmethod
    def _single_group(classes: list[tuple[ObjectClass, Any]]) -> RotationGroup:
        if len(classes) > 1:
            raise InputError("harmonic: samples of several groups need one output block each: bind the representation "
                             "to the classes first (rep.bind(classes))")
        return classes[0][0].group()

    def _block(self, c: ObjectClass) -> tuple[slice, RotationGroup]:
        """The slice of the output and the group of a class (the whole output when unbound)."""
        if not self.blocks:
            return slice(None), c.group()
        layout = _layout(self.blocks)
        if c.name not in layout:
            raise InputError(f"class {c.name} is not one of the harmonic blocks ({', '.join(layout)}): "
                             "bind the representation to the classes it is trained on")
        return layout[c.name]

    def _encode_harmonic(self, R: Any, sym: Any) -> Any:
        lead = tuple(R.shape[:-2])
        classes = _sample_classes(sym, lead)
        if not self.blocks:
            return harmonic.encode(R, sym if isinstance(sym, RotationGroup) else self._single_group(classes))
        out = zeros_like_shape((*lead, self.size), R)
        for c, idx in classes:
            sl, g = self._block(c)
            if idx is None:
                out[..., sl] = harmonic.encode(R, g)
            else:
                out[idx, sl] = harmonic.encode(_take(R, idx), g)
        return out

    # -- normalise / decode --------------------------------------------------------------
    def normalize(self, output: Any, kappa: Any = None) -> Any:
        """The paper's post-processing of raw network outputs, before decoding.

        Trig: each ``(sin, cos)`` pair to unit length; matrix: each column to unit length;
        quaternion: the whole vector; SARR: see the module notes; Euler, 6d, harmonic:
        unchanged (6d is normalised by its Gram-Schmidt decoding, harmonic by its own).
        Returns ``(..., size)``.
        """
        _check_last(output, self.size_for(kappa, tuple(output.shape[:-1])), f"{self.label} outputs")
        return self._codec.normalize(self, _float(output), kappa)

    def decode(self, output: Any, kappa: Any = None) -> Any:
        """Rotations from network outputs (normalised first, see :meth:`normalize`).

        Args:
            output: ``(..., size)`` raw outputs or targets.
            kappa: the symmetry (canonic forms need it only to be consistent; SARR and
                harmonic need it).

        Returns:
            ``(..., 3, 3)`` rotations: for default and ``|min`` forms the encoded rotation, for
            canonic forms and SARR its canonic rotation, for harmonic the member of its class
            nearest the identity (the identity for a group dense in SO(3)).
        """
        return self._codec.decode(self, self.normalize(output, kappa), kappa)

    # -- loss ----------------------------------------------------------------------------
    def loss(self, pred: Any, target: Any, reduction: Reduction = "sum", kappa: Any = None) -> Any:
        """The training loss between ``(..., size)`` predictions and targets.

        Cosine distance ``1 - cos(pred, target)`` per sample (L1 summed over the three
        angles for Euler), then ``reduction`` over the samples: ``"sum"`` (the paper),
        ``"mean"`` or ``"none"`` (per sample, shape ``(...)``).  ``|min`` forms: the smallest
        cosine distance to ``encode(R @ g)`` over the sample's group ``G`` (``kappa``, one or
        per sample; ``R`` is read back from the target).  Harmonic: the cosine distance on
        each sample's block (0 for a group dense in SO(3)).  torch in, a differentiable torch
        scalar out (finite gradients also for a zero prediction); numpy in, a float.
        """
        _check_last(pred, self.size_for(kappa, tuple(pred.shape[:-1])), f"{self.label} predictions")
        if tuple(pred.shape) != tuple(target.shape):
            raise ValueError(f"prediction shape {tuple(pred.shape)} does not match target shape {tuple(target.shape)}")
        xp = namespace(pred)
        pred = xp.asarray(pred)  # numpy: float64; torch: kept
        target = xp.asarray(_const(target, pred))
        per: Any
        if self.form == "min":
            per = _per_group(lambda p, t, c: _min_cosine(self.name, p, t, c.group()), pred, kappa, 1, target)
        else:
            per = self._codec.loss(self, pred, target, kappa)
        if reduction == "none":
            return per
        if reduction == "sum":
            return as_scalar(per.sum())
        if reduction == "mean":
            return as_scalar(per.mean())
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
    return (S / clamp_min(divisors, _EPS)).reshape(*lead, 6)


# --------------------------------------------------------------------------------------
# Registry


REPRESENTATIONS: dict[tuple[str, str], Representation] = {(n, f): Representation(n, f) for n in NAMES for f in _FORMS_OF[n]}


def all_representations() -> list[Representation]:
    """The 11 representations of the paper's comparison: five default, five canonic, SARR."""
    paper = [n for n in NAMES if n != "harmonic"]
    return [REPRESENTATIONS[(n, "default")] for n in paper if n != "sarr"] + [REPRESENTATIONS[(n, "canonic")] for n in paper]


def group_representations() -> list[Representation]:
    """What works for every group (SPEC §9): ``matrix|min``, ``6d|min`` and ``harmonic``."""
    return [REPRESENTATIONS[("matrix", "min")], REPRESENTATIONS[("6d", "min")], REPRESENTATIONS[("harmonic", "invariant")]]


def checked_representations() -> tuple[str, ...]:
    """The names ``sarr-viz check`` measures (``sarr``, ``harmonic``): the codecs marked ``checked``."""
    return tuple(n for n in NAMES if _CODECS[n].checked)


def every_representation() -> list[Representation]:
    """All 14: the paper's 11 (:func:`all_representations`), then :func:`group_representations`."""
    return all_representations() + group_representations()


_FORM_ALIASES = {"c": "canonic", "|c": "canonic", "canonical": "canonic", "g": "min", "minsym": "min", "min_g": "min"}


def _split_suffix(text: str) -> tuple[str, str | None]:
    """``"trig|C"`` -> ``("trig", "canonic")``; ``"matrix|min"`` -> ``("matrix", "min")``."""
    for sep in ("|", ":"):
        if sep in text:
            head, suf = text.split(sep, 1)
            return head, _FORM_ALIASES.get(suf.strip().lower(), suf.strip().lower())
    return text, None


def get_representation(name: str | Representation, form: str | None = None) -> Representation:
    """Look a representation up.

    Args:
        name: ``euler``, ``matrix``, ``6d``, ``quaternion``, ``trig``, ``sarr``, ``harmonic``
            (case-insensitive; ``rotation_matrix``, ``quat``, ``trigonometric`` also accepted),
            optionally with a form suffix: ``|C`` (``"trig|C"``, or ``:canonic``) or ``|min``
            (``"6d|min"``: the min-over-symmetries loss).
        form: ``"default"``, ``"canonic"`` (``"C"`` too), ``"min"`` or ``"invariant"``; None:
            from the suffix, else default (SARR: canonic; harmonic: invariant).

    Raises:
        InputError: an unknown name or form, or a form the representation does not have.
    """
    if isinstance(name, Representation):
        return name
    text, suffix_form = _split_suffix(str(name).strip())
    key = text.strip().lower()
    key = _ALIASES.get(key, key)
    if key not in NAMES:
        raise InputError(f"unknown representation {name!r}; choose from {', '.join(NAMES)} "
                         "(add |C for the canonic form, |min for the min-over-symmetries loss of matrix and 6d)")
    f = form if form is not None else suffix_form
    if f is None:
        f = _FORMS_OF[key][0]
    f = _FORM_ALIASES.get(str(f).lower(), str(f).lower())
    if f not in FORMS:
        raise InputError(f"unknown representation form {form if form is not None else f!r}; choose default, canonic or min")
    if f not in _FORMS_OF[key]:
        if key == "sarr":
            raise InputError("SARR is canonic by construction: use form 'canonic' (it has no default form)")
        if key == "harmonic":
            raise InputError("harmonic is invariant by construction: it has one form (write just 'harmonic')")
        raise InputError(f"{key} has no {f!r} form; it has {', '.join(_FORMS_OF[key])} (the min-over-symmetries "
                         "form exists for matrix and 6d)")
    return REPRESENTATIONS[(key, f)]
