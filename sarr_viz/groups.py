"""Rotation symmetry groups of objects: every closed subgroup of SO(3), and ``d_G`` for each.

A symmetry acts on the right (SPEC §1): poses ``R`` and ``R @ g`` look identical for ``g`` in
the object's group ``G``.  Every closed subgroup of SO(3) is one of (SPEC §9)

* finite: ``C_n`` (n turns about one axis), ``D_n`` (``C_n`` plus n half-turns about
  perpendicular axes; order 2n), ``T`` (12), ``O`` (24), ``I`` (60), each up to a frame;
* continuous: ``Cinf`` (all turns about one axis), ``Dinf`` (``Cinf`` plus the half-turns
  about perpendicular axes) and ``SO3`` (a sphere).

A :class:`RotationGroup` stores the kind, ``n`` and a *frame* ``F`` (a rotation taking the
standard axes to the model's): its elements are ``F @ g_std @ F.T``.  Without a frame a named
group is in the standard frame of scipy's ``Rotation.create_group`` (``C_n``/``D_n``: main
axis z, ``D_n``'s first 2-fold axis x; ``T``, ``O``, ``I`` as scipy builds them, with 2-fold
(``T``, ``I``) or 4-fold (``O``) axes along x, y, z).

Group specs (the one syntax, see :func:`parse_group`): ``NAME[@FRAME]`` with ``NAME`` one of
``C<n>``, ``D<n>``, ``T``, ``O``, ``I``, ``Cinf``, ``Dinf``, ``SO3`` and ``FRAME`` either a
rotation vector ``rx,ry,rz`` in radians or ``axis=x,y,z`` (the main axis); or
``group:FILE.json``.  In arguments that also take a kappa class (``--class``), a bare ``I`` is
T-LESS class I, as in SPEC §2: write ``group:I`` for the icosahedral group there.

This module sits below :mod:`sarr_viz.symmetry` (which turns kappa classes into groups): it
knows nothing of kappa classes beyond the tuple of three numbers.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Literal, Mapping, Sequence

import numpy as np
from scipy.spatial.transform import Rotation

from ._backend import (
    amax,
    const_like,
    einsum,
    grad_floor,
    is_single_precision,
    is_tensor,
    namespace,
    project_so3,
    sqrt_floor,
    take_along,
    where,
)
from .errors import InputError, SarrVizWarning, SymmetryError

__all__ = [
    "GroupKind",
    "RotationGroup",
    "GROUP_SPEC_FORMS",
    "axis_rotation",
    "axis_angle_rotation",
    "rotation_angle",
    "group_closure",
    "named_group",
    "group_from_kappa",
    "group_from_rotations",
    "group_from_bop",
    "group_from_elements",
    "validate_group_elements",
    "identify_group",
    "same_group",
    "parse_group",
    "is_group_spec",
    "group_file_path",
    "group_distance",
    "group_trace_matrix",
    "nearest_to_identity",
    "nearest_member",
]

GroupKind = Literal["C", "D", "T", "O", "I", "Cinf", "Dinf", "SO3"]
Kappa = tuple[float, float, float]

GROUP_SPEC_FORMS = (
    "a group NAME[@FRAME]: NAME one of C<n>, D<n>, T, O, I, Cinf, Dinf, SO3; FRAME a rotation vector "
    "rx,ry,rz in radians or axis=x,y,z (e.g. O, D6, T@0.1,0.2,0.3, C4@axis=1,0,0), or group:FILE.json"
)
_MAX_N = 360  # C_n / D_n up to 360-fold: beyond that a continuous axis is the better model
_ELEMENT_TOL = 1e-6
_MAX_ROTVEC = 1e6  # radians; past this, float64 keeps too few digits of the angle modulo 2 pi
_FILE_TOL = 1e-4  # how far a group file's element may be from SO(3), and products from each other


# --------------------------------------------------------------------------------------
# Rotations


def axis_rotation(axis: int, angle: float) -> np.ndarray:
    """The 3x3 turn by ``angle`` radians about object axis ``axis`` (0 = x, 1 = y, 2 = z)."""
    c, s = math.cos(angle), math.sin(angle)
    m = np.eye(3)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m[i, i] = c
    m[j, j] = c
    m[i, j] = -s
    m[j, i] = s
    return m


def axis_angle_rotation(axis: Any, angle: Any) -> np.ndarray:
    """Turns by ``angle`` radians about unit vectors ``axis``: ``(..., 3), (...) -> (..., 3, 3)``."""
    u = np.asarray(axis, dtype=np.float64)
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    return Rotation.from_rotvec(u * np.asarray(angle, dtype=np.float64)[..., None]).as_matrix()


def rotation_angle(R: Any) -> Any:
    """Rotation angle of ``(..., 3, 3)`` matrices in radians, in [0, pi]: the one angle formula.

    ``atan2(sin, cos)`` of the full angle: ``sin = |vee(R - R^T)| / 2`` (the skew part's axial
    vector) and ``cos = (tr R - 1) / 2``.  Both are read from entries of ``R`` without
    cancellation where it matters, so the angle is exact to rounding (about 1e-16 rad, as
    scipy's ``Rotation.magnitude``) at 0, at pi and between.  The half-angle forms lose digits
    near pi: ``2 asin(|R - I|_F / sqrt 8)`` up to 5e-8 rad, ``2 atan2(|R - I|_F / sqrt 8,
    sqrt(1 + tr R) / 2)`` up to 2e-8 (the rounding of ``1 + tr R`` is under a square root);
    ``arccos((tr R - 1) / 2)`` loses half the digits near 0.  ``d_G`` takes the angle of its
    chosen product with it.

    Args:
        R: ``(..., 3, 3)`` rotations (any matrix gives a value in [0, pi]: off SO(3) it reads
            the turn of the skew part and the trace, not the symmetric deviation that
            ``|R - I|_F`` would also count; nan entries give nan).  numpy (any dtype; computed and returned in float64) or a torch tensor (its
            floating dtype and device kept, integers as float64): a tensor comes back, with
            finite gradients at 0 and pi (the norm's square root is floored above 0).

    Returns:
        ``(...)`` angles in [0, pi], numpy float64 or a tensor like ``R``.

    Raises:
        ValueError: naming the shape, unless ``(..., 3, 3)``.
    """
    ns = namespace(R)
    R = ns.asarray(R)
    if tuple(R.shape[-2:]) != (3, 3):
        raise ValueError(f"expected (..., 3, 3) rotations, got shape {tuple(R.shape)}")
    sx, sy, sz = R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]
    # torch: floored above 0 inside the square root, so gradients stay finite at 0 and pi.
    sin2 = ns.sqrt(grad_floor(sx * sx + sy * sy + sz * sz))  # 2 sin(angle)
    cos2 = R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2] - 1.0  # 2 cos(angle)
    return ns.atan2(sin2, cos2)


def _project(m: np.ndarray) -> np.ndarray:
    """The nearest rotation: the one projection, :func:`sarr_viz._backend.project_so3`."""
    return project_so3(m)


def group_closure(gens: Sequence[np.ndarray], cap: int = 5000, tol: float = 1e-6) -> np.ndarray | None:
    """All products of the rotations ``gens``: ``(n, 3, 3)``, identity first, or None past ``cap``.

    Two products are the same element when no entry differs by ``tol`` or more (use a loose
    ``tol`` such as 1e-2 for the few decimals BOP files carry); each new element is projected
    back onto SO(3) so rounding does not accumulate.
    """
    elems = np.zeros((cap + 1, 3, 3))
    elems[0] = np.eye(3)
    n = 1
    frontier = [np.eye(3)]
    while frontier:
        nxt = []
        for a in frontier:
            for g in gens:
                m = a @ g
                if np.abs(elems[:n] - m).reshape(n, 9).max(axis=1).min() < tol:
                    continue
                if n > cap - 1:
                    return None
                elems[n] = _project(m)
                n += 1
                nxt.append(elems[n - 1])
        frontier = nxt
    return elems[:n].copy()


def _rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation taking unit vector ``a`` to unit vector ``b``."""
    v = np.cross(a, b)
    s, c = np.linalg.norm(v), float(np.dot(a, b))
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        perp = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
        return axis_angle_rotation(perp, math.pi)
    return axis_angle_rotation(v / s, math.atan2(s, c))


def _orthonormal_frame(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Columns ``(e1, e2, e3)``: ``e1 = a``, ``e2`` in the plane of ``a`` and ``b``."""
    e1 = a / np.linalg.norm(a)
    e2 = b - np.dot(b, e1) * e1
    e2 = e2 / np.linalg.norm(e2)
    return np.stack([e1, e2, np.cross(e1, e2)], axis=1)


# --------------------------------------------------------------------------------------
# The group type


@dataclass(frozen=True, eq=False)
class RotationGroup:
    """A closed rotation group in the model frame.

    Attributes:
        kind: ``"C"``, ``"D"``, ``"T"``, ``"O"``, ``"I"``, ``"Cinf"``, ``"Dinf"`` or ``"SO3"``.
        n: the n of ``C_n`` / ``D_n`` (None otherwise).
        frame: ``(3, 3)`` rotation taking the standard axes to the model's.
        elements: ``(m, 3, 3)`` rotations in the model frame.  Finite groups: all of them,
            identity first.  ``Cinf``/``Dinf``: coset representatives ``h`` (1 or 2) so that
            ``G = {h @ turn(axis, phi)}``.  ``SO3``: the identity.
        axis: the continuous axis (unit vector, model frame) of ``Cinf``/``Dinf``, else None.
        kappa: the kappa this group was built from (None for named, detected or BOP groups);
            see :meth:`exact_kappa` for the kappa of any group that has one.
    """

    kind: GroupKind
    n: int | None
    frame: np.ndarray
    elements: np.ndarray
    axis: np.ndarray | None = None
    kappa: Kappa | None = None

    def __repr__(self) -> str:
        return f"RotationGroup({self.spec()!r})"

    # -- size ---------------------------------------------------------------------------
    @property
    def is_finite(self) -> bool:
        return self.kind in ("C", "D", "T", "O", "I")

    @property
    def is_so3(self) -> bool:
        return self.kind == "SO3"

    @property
    def order(self) -> float:
        """Number of elements (``math.inf`` for a continuous group)."""
        return float(len(self.elements)) if self.is_finite else math.inf

    @property
    def order_text(self) -> str:
        """``|G|`` for people: ``"24"``, or ``"infinite"`` for a continuous group."""
        return str(int(self.order)) if self.is_finite else "infinite"

    @property
    def continuous_axis(self) -> int | None:
        """0, 1, 2 where the continuous axis is the model's x, y or z; None for finite groups.

        Raises:
            SymmetryError: for a continuous axis that is not a coordinate axis (use ``axis``).
        """
        if self.axis is None:
            return None
        i = int(np.argmax(np.abs(self.axis)))
        if abs(abs(float(self.axis[i])) - 1.0) > 1e-9:
            raise SymmetryError(f"group {self.spec()}: the continuous axis is not a coordinate axis")
        return i

    # -- names --------------------------------------------------------------------------
    @property
    def type_name(self) -> str:
        """``"C4"``, ``"D6"``, ``"T"``, ``"Cinf"``, ...: the kind with its n."""
        return f"{self.kind}{self.n}" if self.kind in ("C", "D") else self.kind

    @property
    def main_axis(self) -> np.ndarray:
        """The model-frame image of the standard z axis (the n-fold / continuous axis of C, D)."""
        return self.frame[:, 2].copy()

    def spec(self) -> str:
        """A spec :func:`parse_group` turns back into this group (``"D6"``, ``"T@0.1,0.2,0.3"``)."""
        rv = Rotation.from_matrix(self.frame).as_rotvec()
        if np.abs(rv).max() < 1e-12:
            return self.type_name
        return f"{self.type_name}@" + ",".join(f"{v:.12g}" for v in rv)

    def describe(self) -> str:
        """One line for humans: type, order and the rotation axes with their folds (float noise
        such as ``-0`` or ``1e-17`` in an axis cleaned)."""
        order = self.order_text
        axes = self.rotation_axes()
        shown = ", ".join(f"{_fold_text(f)}-fold [{', '.join(f'{round(float(v), 6) + 0.0:.3g}' for v in a)}]" for a, f in axes[:6])
        more = f" and {len(axes) - 6} more" if len(axes) > 6 else ""
        return f"{self.type_name} (order {order})" + (f": {shown}{more}" if axes else "")

    def to_json(self) -> dict[str, Any]:
        """``{"type", "order", "axes": [{"axis", "fold"}], "frame"}`` (order/fold ``"inf"`` if continuous)."""
        return {
            "type": self.type_name,
            "order": "inf" if not self.is_finite else int(self.order),
            "axes": [{"axis": [round(float(v), 9) + 0.0 for v in a], "fold": _fold_json(f)} for a, f in self.rotation_axes()],
            "frame": [round(float(v), 12) + 0.0 for v in Rotation.from_matrix(self.frame).as_rotvec()],
            "spec": self.spec(),
        }

    # -- structure ----------------------------------------------------------------------
    def rotation_axes(self) -> list[tuple[np.ndarray, float]]:
        """Every rotation axis (unit vector, model frame, sign chosen canonically) with its fold.

        The fold is the number of elements turning about that axis, identity included
        (``math.inf`` for a continuous axis).  Highest fold first.  Empty for ``SO3``.
        """
        if self.is_so3:
            return []
        out: list[tuple[np.ndarray, float]] = []
        if self.axis is not None:
            out.append((_canonical_sign(self.axis), math.inf))
            if self.kind == "Dinf":
                # Every perpendicular direction is a 2-fold axis; list the representative's.
                out.append((_axis_of(self.elements[1]), 2.0))
            return out
        for u, fold in _axis_folds(self.elements):
            out.append((u, float(fold)))
        out.sort(key=lambda t: -t[1])
        return out

    def fold_about(self, direction: Sequence[float]) -> float:
        """How many elements turn about ``direction`` (identity included; ``inf`` if continuous)."""
        u = np.asarray(direction, dtype=np.float64)
        u = u / np.linalg.norm(u)
        if self.is_so3:
            return math.inf
        if self.axis is not None:
            along = abs(float(np.dot(u, self.axis)))
            if abs(along - 1.0) < 1e-9:
                return math.inf
            # Dinf: every direction perpendicular to the axis is a 2-fold axis.
            return 2.0 if self.kind == "Dinf" and along < 1e-9 else 1.0
        Ru = np.einsum("gij,j->gi", self.elements, u)
        return float(np.sum(np.linalg.norm(Ru - u, axis=-1) < 1e-6))

    def kappa_subgroup(self) -> Kappa:
        """The largest kappa with ``G(kappa)`` inside this group: the fold about x, y and z.

        Every kappa subgroup's turns about x, y, z are in the group, so none is larger.
        """
        return (self.fold_about([1, 0, 0]), self.fold_about([0, 1, 0]), self.fold_about([0, 0, 1]))

    def exact_kappa(self) -> Kappa | None:
        """The kappa whose group ``G(kappa)`` is exactly this group, or None (e.g. ``T``, ``I``)."""
        if self.kappa is not None:
            return self.kappa
        k = self.kappa_subgroup()
        return k if same_group(group_from_kappa(k), self) else None

    def contains(self, R: np.ndarray, tol: float = 1e-6) -> np.ndarray:
        """Whether each of ``(..., 3, 3)`` rotations is in the group (``(...)`` booleans)."""
        R = np.asarray(R, dtype=np.float64)
        if self.is_so3:
            return np.ones(R.shape[:-2], dtype=bool)
        return group_distance(R, np.broadcast_to(np.eye(3), R.shape), self) < tol

    def sample(self, n_continuous: int = 36) -> np.ndarray:
        """Explicit elements: all for a finite group, ``n_continuous`` turns per coset otherwise.

        ``SO3`` gives ``4 n_continuous`` random rotations (seeded).
        """
        if self.is_finite:
            return self.elements
        if self.is_so3:
            return Rotation.random(n_continuous * 4, random_state=0).as_matrix()
        assert self.axis is not None
        phis = np.arange(n_continuous) * (2 * np.pi / n_continuous)
        turns = axis_angle_rotation(np.broadcast_to(self.axis, (n_continuous, 3)), phis)
        return np.einsum("hij,pjk->hpik", self.elements, turns).reshape(-1, 3, 3)

    def conjugate(self, F: np.ndarray) -> RotationGroup:
        """The same group seen in the frame ``x' = F x``: elements ``F g F^T``."""
        F = _as_rotation(F, "frame")
        els = np.einsum("ij,gjk,lk->gil", F, self.elements, F)
        axis = None if self.axis is None else F @ self.axis
        return RotationGroup(self.kind, self.n, F @ self.frame, els, axis, None)

    def to_bop(self, center: Sequence[float] = (0.0, 0.0, 0.0), n_continuous_flip: bool = True) -> dict[str, Any]:
        """BOP ``models_info`` symmetry fields (SPEC §6) for an object symmetric about ``center`` (mm).

        ``symmetries_discrete``: 16-number row-major ``[R|t]`` for every finite element but the
        identity, with ``t = c - R c`` so the turn keeps ``center`` fixed; for ``Dinf`` the
        flip.  ``symmetries_continuous``: ``{"axis", "offset"}`` for ``Cinf``/``Dinf``.
        ``SO3`` has no BOP form: it is written as three continuous axes.
        """
        c = np.asarray(center, dtype=np.float64)
        out: dict[str, Any] = {}
        if self.is_so3:
            out["symmetries_continuous"] = [{"axis": list(map(float, e)), "offset": c.tolist()} for e in np.eye(3)]
            return out
        discrete = self.elements[1:]
        if discrete.size:
            mats = []
            for R in discrete:
                T = np.eye(4)
                T[:3, :3] = R
                T[:3, 3] = c - R @ c
                mats.append([round(float(v), 9) + 0.0 for v in T.reshape(16)])
            out["symmetries_discrete"] = mats
        if self.axis is not None:
            out["symmetries_continuous"] = [
                {"axis": [round(float(v), 9) + 0.0 for v in self.axis], "offset": [round(float(v), 9) + 0.0 for v in c]}
            ]
        return out


def _fold_text(f: float) -> str:
    return "inf" if math.isinf(f) else str(int(f))


def _fold_json(f: float) -> int | str:
    return "inf" if math.isinf(f) else int(f)


def _canonical_sign(u: np.ndarray) -> np.ndarray:
    """``u`` or ``-u``: the one whose first clearly non-zero entry is positive."""
    u = np.asarray(u, dtype=np.float64)
    for v in u:
        if abs(v) > 1e-6:
            return (u if v > 0 else -u) + 0.0
    return u + 0.0


def _axis_of(R: np.ndarray) -> np.ndarray:
    rv = Rotation.from_matrix(R).as_rotvec()
    n = np.linalg.norm(rv)
    if n < 1e-9:
        return np.array([0.0, 0.0, 1.0])
    if abs(n - math.pi) < 1e-6:
        # A half-turn: the axis is the eigenvector of eigenvalue 1 (rotvec's sign is arbitrary).
        w, v = np.linalg.eigh((R + R.T) / 2.0)
        return _canonical_sign(v[:, int(np.argmax(w))])
    return _canonical_sign(rv / n)


def _axis_folds(elements: np.ndarray, tol: float = 1e-6) -> list[tuple[np.ndarray, int]]:
    """Distinct rotation axes of a finite set with the number of elements about each (+ identity).

    Axes closer than about ``3 tol`` radians are one axis (``tol``: the element tolerance, so
    elements known to a few decimals, e.g. from BOP files, still share their axes).
    """
    axes: list[np.ndarray] = []
    counts: list[int] = []
    parallel = 1.0 - max(1e-6, 5.0 * tol * tol)
    for R in elements:
        if rotation_angle(R) < 1e-9:
            continue
        u = _axis_of(R)
        for i, a in enumerate(axes):
            if abs(float(np.dot(a, u))) > parallel:
                counts[i] += 1
                break
        else:
            axes.append(u)
            counts.append(1)
    return [(a, c + 1) for a, c in zip(axes, counts)]


def _as_rotation(F: Any, what: str) -> np.ndarray:
    F = np.asarray(F, dtype=np.float64)
    if F.shape != (3, 3):
        raise ValueError(f"{what}: expected a (3, 3) rotation, got shape {F.shape}")
    if np.abs(F @ F.T - np.eye(3)).max() > 1e-6 or np.linalg.det(F) < 0:
        raise SymmetryError(f"{what}: not a rotation matrix (orthonormal, det +1)")
    return F


def same_group(a: RotationGroup, b: RotationGroup, tol: float = 1e-6) -> bool:
    """Whether two groups are the same set of rotations."""
    if a.kind != b.kind or a.n != b.n:
        return False
    if a.is_so3:
        return True
    if a.axis is not None:
        assert b.axis is not None
        if abs(abs(float(np.dot(a.axis, b.axis))) - 1.0) > tol:
            return False
        return bool(np.all(b.contains(a.elements, tol)))
    return len(a.elements) == len(b.elements) and bool(np.all(b.contains(a.elements, tol)))


# --------------------------------------------------------------------------------------
# Constructors


@lru_cache(maxsize=64)
def _standard_elements(kind: str, n: int | None) -> np.ndarray:
    if kind in ("C", "D", "T", "O", "I"):
        els = Rotation.create_group(kind if kind in ("T", "O", "I") else f"{kind}{n}").as_matrix()
        # Identity first, the rest in scipy's order.
        angles = rotation_angle(els)
        first = int(np.argmin(angles))
        order = [first] + [i for i in range(len(els)) if i != first]
        out = els[order]
        out[0] = np.eye(3)
        return out
    if kind == "Cinf":
        return np.eye(3)[None]
    if kind == "Dinf":
        return np.stack([np.eye(3), axis_rotation(0, math.pi)])
    return np.eye(3)[None]  # SO3


def named_group(name: str, frame: Any = None, axis: Any = None) -> RotationGroup:
    """A group by name (``C4``, ``D6``, ``T``, ``O``, ``I``, ``Cinf``, ``Dinf``, ``SO3``).

    Args:
        name: the group name; ``C1`` is the trivial group.
        frame: optional ``(3, 3)`` rotation or ``(3,)`` rotation vector (radians) taking the
            standard axes (scipy's ``create_group``) to the model's.
        axis: optional main axis ``(x, y, z)`` instead of a frame: the smallest rotation that
            takes z to it (for ``T``, ``O``, ``I`` that fixes the frame only up to a turn).

    Raises:
        SymmetryError: an unknown name or a bad frame, naming the value.
    """
    kind, n = _parse_name(name)
    F = _frame_from(frame, axis, name)
    std = _standard_elements(kind, n)
    els = np.einsum("ij,gjk,lk->gil", F, std, F)
    cont = F @ np.array([0.0, 0.0, 1.0]) if kind in ("Cinf", "Dinf") else None
    return RotationGroup(kind, n, F, els, cont)  # type: ignore[arg-type]


def _parse_name(name: str) -> tuple[str, int | None]:
    text = name.strip()
    low = text.lower()
    for kind in ("Cinf", "Dinf", "SO3"):
        if low == kind.lower():
            return kind, None
    if text in ("T", "O", "I"):
        return text, None
    m = re.fullmatch(r"([CD])(\d+)", text)
    if m:
        kind, n = m.group(1), int(m.group(2))
        lo = 1 if kind == "C" else 2
        if not lo <= n <= _MAX_N:
            raise SymmetryError(f"invalid group {name!r}: {kind}<n> needs {lo} <= n <= {_MAX_N}")
        return kind, n
    raise SymmetryError(f"invalid group {name!r}: expected {GROUP_SPEC_FORMS}")


def _frame_from(frame: Any, axis: Any, shown: str) -> np.ndarray:
    if frame is not None and axis is not None:
        raise SymmetryError(f"group {shown!r}: give a frame or an axis, not both")
    if axis is not None:
        u = np.asarray(axis, dtype=np.float64)
        if u.shape != (3,) or not np.all(np.isfinite(u)) or np.linalg.norm(u) < 1e-12:
            raise SymmetryError(f"group {shown!r}: axis {list(axis)!r} is not a non-zero 3-vector")
        return _rotation_between(np.array([0.0, 0.0, 1.0]), u / np.linalg.norm(u))
    if frame is None:
        return np.eye(3)
    F = np.asarray(frame, dtype=np.float64)
    if F.shape == (3,):
        if not np.all(np.isfinite(F)):
            raise SymmetryError(f"group {shown!r}: frame rotation vector {F.tolist()} is not finite")
        if np.abs(F).max() > _MAX_ROTVEC:
            raise SymmetryError(
                f"group {shown!r}: frame rotation vector {F.tolist()} is longer than {_MAX_ROTVEC:g} rad "
                "(its angle would be lost to rounding); give it modulo 2 pi"
            )
        return Rotation.from_rotvec(F).as_matrix()
    try:
        return _as_rotation(F, f"group {shown!r} frame")
    except ValueError as exc:
        raise SymmetryError(str(exc)) from None


@lru_cache(maxsize=256)
def _group_from_kappa_cached(kappa: Kappa) -> RotationGroup:
    inf_axes = [i for i, k in enumerate(kappa) if math.isinf(k)]
    gens = [axis_rotation(i, 2 * math.pi / k) for i, k in enumerate(kappa) if not math.isinf(k) and k > 1]
    if len(inf_axes) >= 2:
        return RotationGroup("SO3", None, np.eye(3), np.eye(3)[None], None, kappa)
    if len(inf_axes) == 1:
        return _kappa_continuous(kappa, inf_axes[0], gens)
    elems = group_closure(gens) if gens else np.eye(3)[None]
    if elems is None:  # pragma: no cover - per-axis turns always close (largest: 4,4,4)
        return RotationGroup("SO3", None, np.eye(3), np.eye(3)[None], None, kappa)
    found = identify_group(elems)
    return RotationGroup(found.kind, found.n, found.frame, elems, None, kappa)


def _kappa_continuous(kappa: Kappa, ax: int, gens: list[np.ndarray]) -> RotationGroup:
    e = np.eye(3)[ax]
    # Each finite generator must map the continuous axis to +-itself, else the group is dense.
    for g in gens:
        if abs(abs(float((g @ e)[ax])) - 1.0) > 1e-9:
            return RotationGroup("SO3", None, np.eye(3), np.eye(3)[None], None, kappa)
    flips = [g for g in gens if (g @ e)[ax] < 0]
    frame = _rotation_between(np.array([0.0, 0.0, 1.0]), e)
    if not flips:
        return RotationGroup("Cinf", None, frame, np.eye(3)[None], e.copy(), kappa)
    # A flip about a perpendicular axis: the generator itself represents the second coset.
    flip = flips[0]
    frame = _dinf_frame(e, _axis_of(flip))
    return RotationGroup("Dinf", None, frame, np.stack([np.eye(3), flip]), e.copy(), kappa)


def _dinf_frame(main: np.ndarray, flip_axis: np.ndarray) -> np.ndarray:
    """The frame with z on ``main`` and x on ``flip_axis`` (made perpendicular)."""
    x = flip_axis - np.dot(flip_axis, main) * main
    x = x / np.linalg.norm(x)
    return np.stack([x, np.cross(main, x), main], axis=1)


def group_from_kappa(kappa: Sequence[float]) -> RotationGroup:
    """``G(kappa)`` of SPEC §1 as a :class:`RotationGroup` (cached).

    ``1,1,2`` has 2 elements, ``2,2,2`` 4, ``4,4,4`` 24 (the cube group ``O``); ``2,2,inf`` is
    all turns about z with the flip about x as second coset representative; two infinite
    entries, or a finite turn that tilts the continuous axis, give ``SO3`` (dense).
    """
    k = tuple(float(v) for v in kappa)
    if len(k) != 3:
        raise SymmetryError(f"invalid kappa {tuple(kappa)!r}: needs 3 entries")
    return _group_from_kappa_cached((k[0], k[1], k[2]))


def group_from_rotations(rotations: Any, tol: float = 1e-6, cap: int = 5000) -> RotationGroup:
    """The group generated by ``(m, 3, 3)`` rotations (closed, then identified).

    Args:
        rotations: generators or the whole set; need not contain the identity.
        tol: entries closer than this are the same element (1e-2 for BOP's few decimals).
        cap: the most elements before the set is called not finite.

    Raises:
        SymmetryError: when the generated set is not a finite group (an angle that is not a
            rational part of a turn) within ``cap`` elements.
    """
    mats = np.asarray(rotations, dtype=np.float64).reshape(-1, 3, 3)
    gens = [_project(m) for m in mats if rotation_angle(m) > 1e-9]
    closed = group_closure(gens, cap=cap, tol=tol) if gens else np.eye(3)[None]
    if closed is None:
        raise SymmetryError(f"the {len(gens)} given rotations do not generate a finite group within {cap} elements")
    return identify_group(closed, tol=max(tol, 1e-6))


def group_from_bop(entry: Mapping[str, Any], source: str = "<models_info>") -> RotationGroup:
    """The rotation group of a BOP ``models_info`` entry (SPEC §6), offsets ignored.

    ``symmetries_discrete`` (16-number ``[R|t]``, identity not listed) are closed into a
    finite group (tolerance 1e-2: BOP files carry few decimals); ``symmetries_continuous``
    (``{"axis", "offset"}``) make it ``Cinf`` about that axis, ``Dinf`` where a discrete turn
    flips it, and ``SO3`` with two non-parallel continuous axes.  The translation parts (the
    object is symmetric about a point off the origin) do not change the rotation group.

    Raises:
        InputError: a malformed entry, naming ``source`` and the field.
    """
    discrete = _bop_rotations(_listed(entry.get("symmetries_discrete")), source)
    axes = _bop_axes(_listed(entry.get("symmetries_continuous")), source)
    if not axes:
        return group_from_rotations(discrete, tol=1e-2, cap=500) if discrete else named_group("C1")
    u = axes[0]
    if any(abs(abs(float(np.dot(u, v))) - 1.0) > 1e-3 for v in axes[1:]):
        return named_group("SO3")
    flip = None
    for R in discrete:
        Ru = R @ u
        if abs(abs(float(np.dot(Ru, u))) - 1.0) > 1e-2:
            return named_group("SO3")  # a turn that tilts the axis: dense
        if np.dot(Ru, u) < 0:
            flip = R
    if flip is None:
        return named_group("Cinf", axis=u)
    return RotationGroup("Dinf", None, _dinf_frame(u, _axis_of(flip)), np.stack([np.eye(3), _project(flip)]), u)


def _listed(items: Any) -> Any:
    """A BOP symmetry field as a list: absent or null is empty; an array (as
    ``io.models_info.read_models_info`` returns) or a tuple lists its rows (``x or []`` fails on arrays)."""
    if items is None:
        return []
    return list(items) if isinstance(items, (np.ndarray, tuple)) else items


def _bop_rotations(items: Any, source: str) -> list[np.ndarray]:
    if not isinstance(items, list):
        raise InputError(f"{source}: symmetries_discrete must be a list of 16-number matrices, got {type(items).__name__}")
    out = []
    for k, m in enumerate(items):
        try:
            arr = np.asarray(m, dtype=np.float64).reshape(4, 4)
        except (TypeError, ValueError):
            raise InputError(f"{source}: symmetries_discrete[{k}] is not 16 numbers") from None
        if not np.all(np.isfinite(arr)):
            raise InputError(f"{source}: symmetries_discrete[{k}] has a non-finite entry")
        R = arr[:3, :3]
        if np.abs(R @ R.T - np.eye(3)).max() > 2e-2 or np.linalg.det(R) < 0:
            raise InputError(f"{source}: symmetries_discrete[{k}] is not a rotation")
        out.append(_project(R))
    return out


def _bop_axes(items: Any, source: str) -> list[np.ndarray]:
    if not isinstance(items, list):
        raise InputError(f"{source}: symmetries_continuous must be a list of {{axis, offset}} objects, got {type(items).__name__}")
    out = []
    for k, s in enumerate(items):
        if not isinstance(s, Mapping) or "axis" not in s:
            raise InputError(f"{source}: symmetries_continuous[{k}] needs an 'axis'")
        try:
            u = np.asarray(s["axis"], dtype=np.float64).reshape(3)
        except (TypeError, ValueError):
            raise InputError(f"{source}: symmetries_continuous[{k}].axis is not 3 numbers") from None
        if not np.all(np.isfinite(u)) or np.linalg.norm(u) < 1e-9:
            raise InputError(f"{source}: symmetries_continuous[{k}].axis {u.tolist()} is not a finite non-zero vector")
        out.append(u / np.linalg.norm(u))
    return out


# --------------------------------------------------------------------------------------
# Identification of a closed finite set


def identify_group(elements: Any, tol: float = 1e-6) -> RotationGroup:
    """Type, order and frame of a closed finite set of rotations.

    Every finite rotation group is conjugate to ``C_n``, ``D_n``, ``T``, ``O`` or ``I``
    (SPEC §9).  The type follows from the order and the axes (one axis: cyclic; an n-fold
    axis with n half-turns: dihedral; else 12, 24, 60 elements: T, O, I); the frame is
    found by mapping two of the standard group's axes onto the set's and checking every
    element, preferring the smallest frame rotation (so an aligned set gets the identity).

    Args:
        elements: ``(m, 3, 3)`` rotations, closed under products (e.g. from
            :func:`group_closure`).
        tol: how close a conjugated standard element must be to one of the set.

    Raises:
        SymmetryError: when the set is not a rotation group.
    """
    els = np.asarray(elements, dtype=np.float64).reshape(-1, 3, 3)
    m = len(els)
    kind, n = _classify(els, tol)
    candidates = _frame_candidates(kind, n, els, tol)
    std = _standard_elements(kind, n)
    best = None
    for F in candidates:
        conj = np.einsum("ij,gjk,lk->gil", F, std, F)
        if _same_set(conj, els, max(tol, 1e-5)):
            ang = float(rotation_angle(F))
            if best is None or ang < best[0] - 1e-9:
                best = (ang, F)
    if best is None:
        raise SymmetryError(f"the {m} rotations are closed but no frame maps {kind}{n or ''} onto them: not a group")
    # Identity first.
    order = np.argsort(rotation_angle(els) > 1e-9, kind="stable")
    return RotationGroup(kind, n, best[1], els[order])  # type: ignore[arg-type]


def _classify(els: np.ndarray, tol: float = 1e-6) -> tuple[str, int | None]:
    m = len(els)
    if m == 1:
        return "C", 1
    folds = _axis_folds(els, tol)
    top = max(f for _, f in folds)
    if len(folds) == 1:
        if top != m:
            raise SymmetryError(f"the {m} rotations about one axis do not form a cyclic group")
        return "C", m
    if m == 2 * top and (top > 2 or len(folds) == 3):
        return "D", top
    for kind, order, fold in (("T", 12, 3), ("O", 24, 4), ("I", 60, 5)):
        if m == order and top == fold:
            return kind, None
    raise SymmetryError(f"the {m} rotations (largest fold {top}) are not a rotation group")


def _frame_candidates(kind: str, n: int | None, els: np.ndarray, tol: float = 1e-6) -> list[np.ndarray]:
    """Frames ``F`` that may conjugate the standard group onto ``els`` (checked by the caller)."""
    folds = _axis_folds(els, tol)
    top = max((f for _, f in folds), default=1)
    if kind == "C":
        if n == 1:
            return [np.eye(3)]
        u = folds[0][0]
        return [_rotation_between(np.array([0.0, 0.0, 1.0]), s * u) for s in (1.0, -1.0)]
    std_folds = _axis_folds(_standard_elements(kind, n))
    std_top = [a for a, f in std_folds if f == top]
    if kind == "D":
        a_s = np.array([0.0, 0.0, 1.0])
        b_s = np.array([1.0, 0.0, 0.0])
        mains = [a for a, f in folds if f == top]
        twos = [a for a, f in folds if f == 2]
    else:
        a_s = std_top[0]
        b_s = next(b for b in std_top[1:] if abs(float(np.dot(a_s, b))) < 1 - 1e-6)
        mains = twos = [a for a, f in folds if f == top]
    cos_s = float(np.dot(a_s, b_s))
    B_s = _orthonormal_frame(a_s, b_s)
    out = []
    for a in mains:
        for b in twos:
            for sa in (1.0, -1.0):
                for sb in (1.0, -1.0):
                    if abs(sa * sb * float(np.dot(a, b)) - cos_s) > max(1e-5, 3.0 * tol):
                        continue
                    out.append(_orthonormal_frame(sa * a, sb * b) @ B_s.T)
    return out


def _same_set(a: np.ndarray, b: np.ndarray, tol: float) -> bool:
    if len(a) != len(b):
        return False
    d = np.abs(a[:, None] - b[None]).reshape(len(a), len(b), 9).max(axis=-1)
    return bool(np.all(d.min(axis=1) < tol))


# --------------------------------------------------------------------------------------
# Group specs


def is_group_spec(text: str) -> bool:
    """Whether ``text`` reads as a group spec (``O``, ``D6``, ``T@...``, ``group:...``)."""
    t = text.strip()
    if t.lower().startswith("group:"):
        return True
    name = t.split("@", 1)[0].strip()
    if re.fullmatch(r"[CD]\d+", name):
        return True  # C<n>/D<n> even out of bounds: parse_group names the bound
    try:
        _parse_name(name)
    except SymmetryError:
        return False
    return True


def parse_group(spec: str | RotationGroup) -> RotationGroup:
    """Turn a group spec's text into a :class:`RotationGroup` (no file is read here).

    Accepted (the one syntax; in ``group`` arguments a bare ``I`` is the icosahedral group):

    * ``NAME``: ``C<n>``, ``D<n>``, ``T``, ``O``, ``I``, ``Cinf``, ``Dinf``, ``SO3`` in the
      standard frame;
    * ``NAME@rx,ry,rz``: with the frame given as a rotation vector in radians;
    * ``NAME@axis=x,y,z``: with the main axis given (the smallest rotation taking z to it);
    * ``group:NAME...``: the same, explicitly (needed for ``I`` where a class is also meant).

    ``group:FILE.json`` is read a layer up, by :func:`sarr_viz.symmetry.parse_group` (the one
    every command and ``sarr_viz.parse_group`` use); this pure group maths reads no files.

    Raises:
        SymmetryError: naming the value and the accepted forms; for ``group:FILE.json``, that
            files are read by :func:`sarr_viz.symmetry.parse_group`.
    """
    if isinstance(spec, RotationGroup):
        return spec
    text = str(spec).strip()
    if text.lower().startswith("group:"):
        body = text[6:].strip()
        if group_file_path(text):
            raise SymmetryError(f"group {spec!r} names a file: read it with sarr_viz.symmetry.parse_group, not sarr_viz.groups")
        text = body
    name, at, frame_text = text.partition("@")
    frame_text = frame_text.strip()
    if at and not frame_text:
        raise SymmetryError(f"invalid group {spec!r}: nothing after '@'; expected {GROUP_SPEC_FORMS}")
    if not frame_text:
        return named_group(name)
    if frame_text.lower().startswith("axis="):
        return named_group(name, axis=_three_numbers(frame_text[5:], spec))
    return named_group(name, frame=np.array(_three_numbers(frame_text, spec)))


def group_file_path(spec: str) -> str | None:
    """The file a ``group:FILE.json`` spec names (``FILE.json``), or None for every other spec."""
    text = str(spec).strip()
    if not text.lower().startswith("group:"):
        return None
    body = text[6:].strip()
    return body if body.lower().endswith(".json") or os.sep in body or "/" in body else None


def _three_numbers(text: str, spec: object) -> list[float]:
    parts = [p for p in text.replace(" ", "").split(",") if p]
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        raise SymmetryError(f"invalid group {spec!r}: frame {text!r} is not three numbers; expected {GROUP_SPEC_FORMS}") from None
    if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
        raise SymmetryError(f"invalid group {spec!r}: frame {text!r} is not three finite numbers; expected {GROUP_SPEC_FORMS}")
    return vals


def validate_group_elements(elements: Any, source: str) -> np.ndarray:
    """The rotations a group file lists, checked one by one: ``(m, 3, 3)`` float64.

    Args:
        elements: a list of ``3x3`` (or 9-number) matrices, as read from JSON.
        source: what to name in errors (the file).

    Returns:
        ``(m, 3, 3)``, each projected onto SO(3) (they are within ``1e-4`` of it).

    Raises:
        SymmetryError: an empty list, a malformed list, or an element that is not finite,
            not orthonormal (``diag(2, 1, 1)``) or a reflection (``det < 0``), naming
            ``source`` and the element's index.
    """
    try:
        mats = np.asarray(elements, dtype=np.float64)
        mats = mats.reshape(-1, 3, 3) if mats.size else mats.reshape(0, 3, 3)
    except (TypeError, ValueError):
        raise SymmetryError(f"{source}: 'elements' must be a list of 3x3 (or 9-number) rotations") from None
    if len(mats) == 0:
        raise SymmetryError(f"{source}: 'elements' is empty; list the group's rotations (at least the identity)")
    finite = np.asarray(np.isfinite(mats).reshape(len(mats), 9).all(axis=1))
    safe = np.where(finite[:, None, None], mats, np.eye(3))
    off = np.abs(safe @ np.swapaxes(safe, -1, -2) - np.eye(3)).reshape(len(mats), 9).max(axis=1)
    det = np.linalg.det(safe)
    problems = [(~finite, "has a non-finite entry"), (off > _FILE_TOL, "is not a rotation (not orthonormal)"),
                (det < 0, "is a reflection (det < 0), not a rotation")]
    for bad, why in problems:
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise SymmetryError(f"{source}: elements[{k}] {why}: {np.round(mats[k], 6).tolist()}")
    return _project(mats)  # batched


def group_from_elements(elements: Any, source: str) -> RotationGroup:
    """The group of a file's ``elements``: validated, closed and identified.

    A set that is not closed under products is closed, with a
    :class:`~sarr_viz.errors.SarrVizWarning` naming
    the group it became (``{I, Rz90}`` lists 2 rotations and closes to C4's 4).

    Raises:
        SymmetryError: see :func:`validate_group_elements`; or a set that generates no finite group.
    """
    import warnings

    mats = validate_group_elements(elements, source)
    group = group_from_rotations(mats, tol=_FILE_TOL)
    with_id = np.concatenate([np.eye(3)[None], mats])  # the identity need not be listed
    near = np.abs(with_id[:, None] - with_id[None]).reshape(len(with_id), len(with_id), 9).max(axis=-1) < _FILE_TOL
    listed = int((~np.tril(near, -1).any(axis=1)).sum())  # distinct rotations listed
    if group.is_finite and len(group.elements) > listed:
        warnings.warn(
            f"{source}: the {len(mats)} elements are not closed under products; read as their closure "
            f"{group.describe()} ({len(group.elements)} rotations)",
            SarrVizWarning,
            stacklevel=2,
        )
    return group


# --------------------------------------------------------------------------------------
# The visual distance d_G


def group_distance(R1: Any, R2: Any, group: RotationGroup) -> Any:
    """``d_G(R1, R2) = min_{g in G} angle(R1, R2 @ g)`` in radians, batched over ``...``.

    Finite groups take the element with the largest ``tr(R1^T R2 g)``; a continuous axis
    ``u`` has a closed form per coset representative ``h``: with ``N = R1^T R2 h`` the best
    turn about ``u`` is by ``phi = atan2(tr(N [u]x), tr N - u.N.u)``.  The angle of the chosen
    product ``P`` is then taken by :func:`rotation_angle` (``atan2`` of the full angle's sine
    and cosine, exact to rounding near 0 and pi).

    Args:
        R1, R2: ``(..., 3, 3)`` rotations (broadcast against each other); numpy arrays or
            torch tensors (then a tensor with finite gradients comes back).
        group: the symmetry group.

    Returns:
        ``(...)`` distances in [0, pi].  Zero everywhere for ``SO3``.
    """
    if tuple(R1.shape[-2:]) != (3, 3) or tuple(R2.shape[-2:]) != (3, 3):
        raise ValueError(f"expected (..., 3, 3) rotations, got shapes {tuple(R1.shape)} and {tuple(R2.shape)}")
    if is_tensor(R1) or is_tensor(R2):
        return _group_distance_torch(R1, R2, group)
    R1 = np.asarray(R1, dtype=np.float64)
    R2 = np.asarray(R2, dtype=np.float64)
    if group.is_so3:
        return np.zeros(np.broadcast_shapes(R1.shape, R2.shape)[:-2])
    with np.errstate(over="ignore", invalid="ignore"):  # garbage in (huge entries) gives an angle, not a warning
        M = np.einsum("...ji,...jk->...ik", R1, R2)
        return rotation_angle(_closest_product(np, M, group, group.elements))


def group_trace_matrix(R1: np.ndarray, R2: np.ndarray, group: RotationGroup) -> np.ndarray:
    """``max_{g in G} tr(R1[i]^T R2[j] g)`` for all pairs: ``(m, 3, 3), (n, 3, 3) -> (m, n)``.

    The all-pairs form of :func:`group_distance` (``d_G = arccos((t - 1) / 2)``), as matrix
    products: each trace is a Frobenius product ``<R1, R2 W>`` with ``W`` one of the group's
    elements (finite part), so an ``m x n`` block costs ``O((m + n) |G|)`` matrix work and no
    ``(m n, 3, 3)`` arrays.  A continuous axis ``u`` has the closed form per coset
    representative ``h`` (``N = R1^T R2 h``): ``u.N.u + sqrt((tr N - u.N.u)^2 + tr(N [u]x)^2)``.
    ``SO3`` gives 3 (every pair coincides).  For a ranking or an assignment; the angle near 0
    from ``arccos`` of this trace keeps only half the digits (use :func:`group_distance` there).

    Args:
        R1: ``(m, 3, 3)`` rotations (finite).
        R2: ``(n, 3, 3)`` rotations (finite).
        group: the symmetry group.

    Returns:
        ``(m, n)`` float64 traces in [-1, 3].
    """
    A = np.asarray(R1, dtype=np.float64)
    B = np.asarray(R2, dtype=np.float64)
    if A.ndim != 3 or B.ndim != 3 or A.shape[1:] != (3, 3) or B.shape[1:] != (3, 3):
        raise ValueError(f"expected (m, 3, 3) and (n, 3, 3) rotations, got shapes {A.shape} and {B.shape}")
    if group.is_so3:
        return np.full((len(A), len(B)), 3.0)
    a9 = A.reshape(len(A), 9)
    g, n = len(group.elements), len(B)
    Bh = B[None] @ group.elements[:, None]  # (g, n, 3, 3): R2 h for each element / coset representative
    if group.axis is None:
        return (a9 @ Bh.reshape(g * n, 9).T).reshape(len(A), g, n).max(axis=1)
    u = np.asarray(group.axis, dtype=np.float64)
    W = np.stack([np.eye(3), np.outer(u, u), skew(u)])  # tr N, u.N.u, tr(N [u]x) as <R1, R2 h W>
    f = (a9 @ (Bh[None] @ W[:, None, None]).reshape(3 * g * n, 9).T).reshape(len(A), 3, g, n)
    tr, uu, sk = f[:, 0], f[:, 1], f[:, 2]
    return axis_best_trace(uu, tr - uu, sk).max(axis=1)


def nearest_to_identity(R: np.ndarray, group: RotationGroup) -> np.ndarray:
    """The member ``R @ g`` of each pose's class nearest the identity: ``(..., 3, 3) -> (..., 3, 3)``.

    A fixed representative of ``{R @ g : g in G}`` (continuous axes: the best turn in closed
    form).  ``SO3`` gives the identity.
    """
    R = np.asarray(R, dtype=np.float64)
    if group.is_so3:
        return np.broadcast_to(np.eye(3), R.shape).copy()
    return _closest_product(np, R, group, group.elements)


def nearest_member(R: np.ndarray, ref: np.ndarray, group: RotationGroup) -> np.ndarray:
    """The member ``R @ g`` of each pose's class nearest ``ref``: ``(..., 3, 3), (..., 3, 3) -> (..., 3, 3)``.

    The ``g`` maximising ``tr(ref^T R g)`` (:func:`nearest_to_identity` of ``M = ref^T R``,
    continuous axes in closed form), so ``angle(ref, result) == d_G(ref, R)`` and
    ``d_G(result, R) == 0`` up to rounding.  The result is ``R @ g`` with ``g`` the rotation
    nearest ``M^T (M g)`` (SVD), not ``ref @ M g``: chained (each output the next ``ref``),
    the rounding of ``ref`` would otherwise double at every step.  ``SO3`` gives ``ref``.
    Broadcast over ``...``; rows with a non-finite entry give nan.
    """
    R = np.asarray(R, dtype=np.float64)
    ref = np.asarray(ref, dtype=np.float64)
    if R.shape[-2:] != (3, 3) or ref.shape[-2:] != (3, 3):
        raise ValueError(f"expected (..., 3, 3) rotations, got shapes {R.shape} and {ref.shape}")
    R, ref = np.broadcast_arrays(R, ref)
    out = np.full(R.shape, np.nan)
    ok = np.isfinite(R).all(axis=(-1, -2)) & np.isfinite(ref).all(axis=(-1, -2))
    if group.is_so3:
        out[ok] = ref[ok]
        return out
    M = np.swapaxes(ref[ok], -1, -2) @ R[ok]
    out[ok] = R[ok] @ project_so3(np.swapaxes(M, -1, -2) @ nearest_to_identity(M, group))
    return out


# Ties (a half-turn: tr(R g) = tr(R g^-1)) are broken by a fixed generic linear function of
# the product, so every member of a class picks the same representative whatever rounding
# decides about the trace.
_TIE_WEIGHTS = np.array([[0.31, -0.73, 0.17], [0.59, 0.11, -0.41], [-0.23, 0.67, 0.05]])


def _pick(tr: Any, P: Any) -> Any:
    """Of candidate products ``P (..., g, 3, 3)`` with traces ``tr (..., g)``: the largest trace,
    ties within rounding broken by ``_TIE_WEIGHTS``.  Returns the index ``(...)``."""
    tol = 1e-5 if is_single_precision(namespace(P), P) else 1e-9
    return _tie_pick_np(tr, einsum("...gij,ij->...g", P, const_like(_TIE_WEIGHTS, P)), tol)


def _tie_pick_np(tr: np.ndarray, sec: np.ndarray, tol: float) -> np.ndarray:
    """The index of the largest trace ``tr (..., g)``, ties within ``tol`` broken by the
    largest tie-break value ``sec (..., g)`` (numpy or torch)."""
    return where(tr >= amax(tr, -1)[..., None] - tol, sec, -math.inf).argmax(-1)


def _closest_product_np(M: np.ndarray, els: np.ndarray) -> np.ndarray:
    """numpy :func:`_closest_product` of a finite group without forming every product: the
    traces ``tr(M g) = <M, g^T>`` and the tie-break ``<M g, W> = <M, W g^T>`` are two matrix
    products of the flattened ``M`` (BLAS), then only the chosen ``M @ g`` is formed."""
    flat = M.reshape(-1, 9)
    tr = flat @ np.swapaxes(els, -1, -2).reshape(-1, 9).T  # (n, g)
    sec = flat @ (_TIE_WEIGHTS @ np.swapaxes(els, -1, -2)).reshape(-1, 9).T
    idx = _tie_pick_np(tr, sec, 1e-9)  # float64: _pick's tolerance
    return (M.reshape(-1, 3, 3) @ els[idx]).reshape(M.shape)


def _closest_product(xp: Any, M: Any, group: RotationGroup, els: Any) -> Any:
    """``M @ g`` for the ``g`` in ``G`` nearest the identity (the largest trace), ``(..., 3, 3)``."""
    if group.axis is None:
        if xp is np:
            return _closest_product_np(M, els)
        P = einsum("...ij,gjk->...gik", M, els)
        tr = P[..., 0, 0] + P[..., 1, 1] + P[..., 2, 2]
        return take_along(P, _pick(tr, P), -3)
    N = einsum("...ij,hjk->...hik", M, els)
    along, a, b = axis_trace_terms(N, group.axis)
    # tr(N turn(u, phi)) = along + a cos phi + b sin phi, largest at phi = atan2(b, a).
    phi = namespace(M).atan2(b, a)
    P = N @ _turns_about(group.axis, phi)  # the best member of each coset
    return take_along(P, _pick(axis_best_trace(along, a, b), P), -3)


def skew(u: Any) -> np.ndarray:
    """``[u]x``, the cross-product matrix of a 3-vector (``[u]x v = u x v``): ``(3,) -> (3, 3)``."""
    u = np.asarray(u, dtype=np.float64)
    return np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])


def axis_trace_terms(N: Any, u: Any) -> tuple[Any, Any, Any]:
    """The continuous-axis closed form's parts: ``tr(N turn(u, phi)) = along + a cos phi + b sin phi``.

    Args:
        N: ``(..., 3, 3)`` matrices (numpy or torch).
        u: the unit axis, ``(3,)`` numpy.

    Returns:
        ``(along, a, b)``, each ``(...)``: ``u.N.u``, ``tr N - u.N.u`` and ``tr(N [u]x)``.
    """
    uu, K = const_like(np.outer(u, u), N), const_like(skew(u), N)
    along = einsum("...ij,ij->...", N, uu)
    return along, N[..., 0, 0] + N[..., 1, 1] + N[..., 2, 2] - along, einsum("...ij,ji->...", N, K)


def axis_best_trace(along: Any, a: Any, b: Any) -> Any:
    """``max_phi tr(N turn(u, phi)) = along + sqrt(a^2 + b^2)`` of :func:`axis_trace_terms`' parts
    (torch: the square root floored, so the gradient stays finite where ``a = b = 0``)."""
    return along + sqrt_floor(a**2 + b**2)


def _turns_about(u: Any, phi: Any) -> Any:
    """The turns by ``phi`` radians about the unit axis ``u (3,)``, Rodrigues' formula
    ``cos phi I + sin phi [u]x + (1 - cos phi) u u^T``: ``(...) -> (..., 3, 3)`` (numpy or torch,
    like ``phi``)."""
    ns = namespace(phi)
    K, uu, eye = (const_like(x, phi) for x in (skew(u), np.outer(u, u), np.eye(3)))
    c, s = ns.cos(phi)[..., None, None], ns.sin(phi)[..., None, None]
    return c * eye + s * K + (1.0 - c) * uu


def _group_distance_torch(R1: Any, R2: Any, group: RotationGroup) -> Any:
    import torch

    ref = R1 if is_tensor(R1) else R2
    dtype = ref.dtype if ref.is_floating_point() else torch.float64
    R1 = torch.as_tensor(R1, dtype=dtype, device=ref.device)
    R2 = torch.as_tensor(R2, dtype=dtype, device=ref.device)
    if group.is_so3:
        return R1[..., 0, 0] * 0.0 + R2[..., 0, 0] * 0.0  # zeros that keep the graph
    M = torch.einsum("...ji,...jk->...ik", R1, R2)
    els = torch.as_tensor(group.elements, dtype=dtype, device=ref.device)
    return rotation_angle(_closest_product(torch, M, group, els))
