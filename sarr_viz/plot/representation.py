"""Rotation representations as the figures draw them: a pluggable registry (no matplotlib).

A :class:`Representation` is an ``encode`` function with its component names and display
labels, a colour range, and optionally the canonic angles whose jumps are its symmetry
boundaries.  The encoding, the component names and the Lipschitz bound are the trainer's
(:mod:`sarr_viz.representations`, one class per representation): ``"sarr"``
(:func:`sarr_representation`, kappa classes only) and ``"harmonic"``
(:func:`harmonic_representation`, every group) add how the figures label and colour them, and
every other trainer representation is drawn as it is (:func:`codec_representation`:
``representation("quaternion", "II")``, ``"trig|C"``).  :func:`register_representation` adds a
factory ``group -> Representation`` under a name (``--repr NAME``).  The sphere map
(:mod:`sarr_viz.plot.sphere`), the Euler-angle figures (:mod:`sarr_viz.plot.panels`) and the
curves (:mod:`sarr_viz.plot.curves`) all draw through it.

This module also holds SARR's default-component rule (:func:`default_component`): the sine
of the class's symmetry axis, else the first component that varies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from .. import harmonic
from ..colors import COMPONENT_LABELS
from ..errors import InputError, SymmetryError
from ..groups import RotationGroup
from ..representations import NAMES, get_representation
from ..representations import Representation as TrainedRepresentation
from ..sarr import gimbal_axis, matrix_to_canonical_euler, matrix_to_euler
from ..symmetry import SymLike, SymmetryClass, resolve, resolve_group

__all__ = [
    "Representation",
    "RepresentationFactory",
    "register_representation",
    "unregister_representation",
    "representation_names",
    "representation",
    "sarr_representation",
    "harmonic_representation",
    "codec_representation",
    "needs_kappa",
    "default_component",
    "pick_component",
    "value_range",
    "is_constant",
    "SARR_FALLBACK",
]

AngleFn = Callable[[np.ndarray], np.ndarray]
_CONST_TOL = 1e-9
_AXES = ("alpha", "beta", "gamma")
# SARR components tried, in order, when the default one is constant on what is drawn.
SARR_FALLBACK = ("s_gamma", "s_alpha", "s_beta", "c_gamma", "c_alpha", "c_beta")


@dataclass(frozen=True)
class Representation:
    """A rotation representation as the figures use it.

    Attributes:
        name: registry name (``"sarr"``).
        title: for figure titles (``"SARR"``).
        components: component names, in the order of ``encode``'s last axis.
        labels: display labels (matplotlib mathtext), one per component.
        encode: ``(..., 3, 3)`` rotations -> ``(..., len(components))`` values.
        value_range: fixed colour range, or None for a range symmetric about 0 from the values.
        canonic_angles: a pair of functions ``(..., 3, 3) -> (..., 3)`` radians: the canonic
            angles, whose jumps are the symmetry boundaries, and the raw angles they fold;
            None for a representation without boundaries (drawn as such).
        default: the component shown when none is asked for (the first component that
            varies is used if it is constant on what is drawn).
        fallback: the order in which components are tried when ``default`` is constant
            (None: ``components`` in order).
        lipschitz: a bound ``L`` on ``|encode(R1) - encode(R2)| / angle(R1, R2)`` (radians)
            that holds everywhere, or None (SARR jumps at gimbal lock): a curve sampled every
            ``s`` radians then changes by at most ``L s`` between samples, and more is a jump.
            The Euler figures also read it as the highest frequency along a turn (true of the
            harmonic embedding, a polynomial of degree ``L`` in each angle) and warn when a grid
            step exceeds half the period ``360 / L`` degrees.
    """

    name: str
    title: str
    components: tuple[str, ...]
    labels: tuple[str, ...]
    encode: AngleFn
    value_range: tuple[float, float] | None = None
    canonic_angles: tuple[AngleFn, AngleFn] | None = None
    default: str | None = None
    fallback: tuple[str, ...] | None = None
    lipschitz: float | None = None

    def index(self, component: str) -> int:
        """Position of a component in ``encode``'s output; raises :class:`InputError` naming the choices."""
        if component not in self.components:
            raise InputError(f"unknown {self.title} component {component!r}; choose from {', '.join(self.components)}")
        return self.components.index(component)

    def label(self, component: str) -> str:
        return self.labels[self.index(component)]

    @property
    def dim(self) -> int:
        """The number of components."""
        return len(self.components)


RepresentationFactory = Callable[[Any], Representation]
_REGISTRY: dict[str, RepresentationFactory] = {}


def register_representation(name: str, factory: RepresentationFactory) -> None:
    """Make ``representation(name, group)`` (and ``--repr NAME`` of ``sarr-viz plot sphere``) build ``factory(group)``.

    ``factory`` gets the symmetry the user gave, resolved to a
    :class:`~sarr_viz.groups.RotationGroup` (a kappa class's group has ``.kappa`` set), and
    raises :class:`~sarr_viz.errors.SymmetryError` for a group it cannot express.
    """
    _REGISTRY[name] = factory


def unregister_representation(name: str) -> None:
    """Remove a registered representation (no error if absent)."""
    _REGISTRY.pop(name, None)


def representation_names() -> tuple[str, ...]:
    """The registered representation names, in registration order."""
    return tuple(_REGISTRY)


def representation(name: str, group: RotationGroup | SymLike) -> Representation:
    """Build a registered representation (or any of the trainer's, :func:`codec_representation`) for a group.

    Raises:
        InputError: an unknown name.
        SymmetryError: a group the representation cannot express (SARR: a group without a kappa).
    """
    if name in _REGISTRY:
        return _REGISTRY[name](group)
    try:
        trained = get_representation(name)
    except InputError:
        raise InputError(f"unknown representation {name!r}; choose from {', '.join(_REGISTRY)} "
                         f"(or a training representation: {', '.join(NAMES)}, with |C or |min)") from None
    if trained.name in _REGISTRY and trained is get_representation(trained.name):  # an alias: "SARR", "sarr|C"
        return _REGISTRY[trained.name](group)
    return codec_representation(trained, group)


def needs_kappa(name: str) -> bool:
    """Whether the representation ``name`` is one kappa class's (SARR, a trainer ``|C`` form: its codec
    says so); False for one that takes any group, and for a registered representation the trainer does not know."""
    try:
        return get_representation(name).needs_kappa
    except InputError:
        return False


def codec_representation(rep: str | TrainedRepresentation, group: RotationGroup | SymLike) -> Representation:
    """Any of the trainer's representations (:func:`sarr_viz.representations.get_representation`) as the
    figures draw it: its ``encode`` for the group (a kappa class where it needs one: SARR, ``|C`` forms),
    its component names (as labels), a colour range symmetric about 0, its Lipschitz bound.

    Raises:
        SymmetryError: a form that needs a kappa and a group without one.
    """
    r = get_representation(rep)
    g = resolve_group(group, prefer="group")
    sym: SymmetryClass | RotationGroup = resolve(g) if r.needs_kappa else g
    names = r.components(sym)
    return Representation(
        name=r.label, title=r.label, components=names, labels=names,
        encode=lambda R: np.asarray(r.encode(R, sym)), lipschitz=r.lipschitz(sym),
    )


# --------------------------------------------------------------------------------------
# SARR and its default component


def _symmetry_axis(cls: SymmetryClass) -> int:
    """The axis with the largest finite kappa > 1 (ties go to z, then y), or -1 if none."""
    best, axis = 1.0, -1
    for i in (2, 1, 0):
        k = cls.kappa[i]
        if math.isfinite(k) and k > best:
            best, axis = k, i
    return axis


def is_constant(values: np.ndarray) -> bool:
    """Whether ``values`` vary by no more than rounding (a component that is constant on a grid)."""
    return bool(np.ptp(values) <= _CONST_TOL)


def default_component(sym: SymLike, values: np.ndarray | None = None) -> str:
    """The SARR component a figure shows when none is asked for.

    The sine of the class's symmetry axis (the axis with the largest finite kappa > 1:
    ``s_gamma`` for T-LESS II and III, ``s_beta`` for V, ``s_gamma`` for a class without one).
    If ``values`` (``(N, 2, 3)`` or ``(N, 6)`` SARR of the grid) is given and that component is
    constant on it (``s_beta`` on ``T``, where beta = 0), the first non-constant component of
    :data:`SARR_FALLBACK` is used instead.
    """
    cls = resolve(sym)
    axis = _symmetry_axis(cls)
    first = f"s_{_AXES[axis if axis >= 0 else 2]}"
    if values is None:
        return first
    rep = sarr_representation(cls)
    return pick_component(rep, np.reshape(np.asarray(values), (-1, rep.dim)), None)


def sarr_representation(group: RotationGroup | SymLike) -> Representation:
    """SARR (:func:`sarr_viz.sarr.forward`) of a kappa class: six components in [-1, 1].

    Its boundaries are where the canonic Euler angles (:func:`sarr_viz.sarr.matrix_to_canonical_euler`)
    jump.  Raises :class:`~sarr_viz.errors.SymmetryError` for a group no kappa expresses.
    """
    cls = resolve(group)
    gimbal = gimbal_axis(cls.kappa)
    rep = get_representation("sarr")  # the trainer's
    names = rep.components(cls)
    return Representation(
        name=rep.name,
        title=rep.label,
        components=names,
        labels=tuple(COMPONENT_LABELS[c] for c in names),
        encode=lambda R: np.asarray(rep.encode(R, cls)),
        value_range=(-1.0, 1.0),
        canonic_angles=(lambda R: np.asarray(matrix_to_canonical_euler(R, cls)), lambda R: np.asarray(matrix_to_euler(R, gimbal=gimbal))),
        default=default_component(cls),
        fallback=SARR_FALLBACK,
    )


def harmonic_representation(group: RotationGroup | SymLike) -> Representation:
    """The harmonic embedding (:func:`sarr_viz.harmonic.encode`) of any group: unit-norm components.

    It is continuous everywhere, so it has no boundaries to draw, and its Lipschitz constant is
    at most the largest band (the norm of a rotation generator on band ``l`` is ``l``; with
    ``|h| = 1``).  The default component is
    the first of the highest band (``l2 m-2`` for C2, whose band-1 block is only the axis
    direction): the band that carries the group's turns.  ``SO3`` has no components (a
    :class:`~sarr_viz.errors.SymmetryError`).
    """
    g = resolve_group(group, prefer="group")
    rep = get_representation("harmonic")  # the trainer's
    info = harmonic.embedding_info(g)
    names = rep.components(g)
    if not names:
        raise SymmetryError(f"group {g.spec()} (SO3) has no harmonic components: every pose looks the same")
    top = int(np.argmax(info.bands))  # the first block of the highest band
    start = info.slices[top].start if info.slices else 0
    return Representation(
        name=rep.name,
        title="harmonic embedding",
        components=names,
        labels=tuple(f"$h_{{{n.replace(' ', ',')}}}$" for n in names),
        encode=lambda R: np.asarray(rep.encode(R, g)),
        value_range=None,
        canonic_angles=None,
        default=names[start or 0],
        lipschitz=rep.lipschitz(g),
    )


register_representation("sarr", sarr_representation)
register_representation("harmonic", harmonic_representation)


# --------------------------------------------------------------------------------------
# Which component, which colour range


def pick_component(rep: Representation, values: Any, component: str | None) -> str:
    """The component to draw: the one asked for, else the representation's default if it varies.

    Args:
        rep: the representation.
        values: ``(..., rep.dim)`` its values on what is drawn.
        component: a component name, or None for the default.

    Returns:
        ``component`` (checked), else the first of ``rep.default``, then ``rep.fallback`` (or
        ``rep.components``), that is not constant on ``values``; the first of them if all are.
    """
    if component is not None:
        rep.index(component)
        return component
    vals = np.asarray(values, dtype=np.float64).reshape(-1, rep.dim)
    order = ([rep.default] if rep.default else []) + list(rep.fallback or rep.components)
    for name in order:
        if not is_constant(vals[:, rep.index(name)]):
            return name
    return order[0]


def value_range(rep: Representation, values: Any) -> tuple[float, float]:
    """The colour range: the representation's fixed one, else symmetric about 0 over ``values``."""
    if rep.value_range is not None:
        return rep.value_range
    v = np.asarray(values, dtype=np.float64)
    m = float(np.nanmax(np.abs(v))) if v.size else 1.0
    return (-m, m) if m > 0 else (-1.0, 1.0)
