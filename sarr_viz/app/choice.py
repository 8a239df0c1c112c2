"""The symmetry a session explores: a kappa class, or any rotation group (SPEC §9).

``ViewSettings.sym`` holds a *name*:

* a shipped class (``"tless:II"``, ``"CUBE"``) or ``"custom:K"`` for a typed kappa;
* ``"group:SPEC"`` for a rotation group: the named groups offered in the class list
  (``"group:T"``, ``"group:O"``, ...), a typed spec (``"group:T@0.1,0.2,0.3"``) or the group
  detected on an uploaded mesh (``"group:"`` + its :meth:`~sarr_viz.groups.RotationGroup.spec`).

A :class:`SymChoice` holds the group (always) and the kappa class where the group is exactly
some ``G(kappa)``: SARR, its canonic pose, the symmetry boundaries and the P2/P4 check need
one (``D6`` is ``2,2,6``; ``T`` and ``I`` have none).  Its components are the six SARR
components where there is a kappa, then those of the harmonic embedding
(:mod:`sarr_viz.harmonic`, named ``"h:l4 m-2"``; ``SO3`` has none).

Nothing here touches viser: the session and the panel share these functions, and tests
check them without a browser.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

from .. import harmonic
from ..errors import InputError, SymmetryError
from ..groups import RotationGroup, nearest_to_identity
from ..sarr import COMPONENTS, canonicalize
from ..symmetry import Kappa, SymmetryClass, parse_group, resolve

__all__ = [
    "GROUP_PREFIX",
    "HARMONIC_PREFIX",
    "NAMED_GROUPS",
    "GROUP_OPTIONS",
    "ORBIT_TURNS",
    "SymChoice",
    "symmetry_choice",
    "is_group_name",
    "group_name",
    "parse_typed_group",
    "orbit_elements",
    "canonic_rotations",
    "check_component",
    "harmonic_index",
]

GROUP_PREFIX = "group:"
HARMONIC_PREFIX = "h:"
# The named groups the class list offers (SPEC §9), in their standard frames.
NAMED_GROUPS = ("T", "O", "I", "D6", "C4", "Cinf", "Dinf")
GROUP_OPTIONS = tuple(GROUP_PREFIX + g for g in NAMED_GROUPS)
# Turns per coset shown for a continuous group's orbit (Cinf, Dinf); SO3 gets as many random poses.
ORBIT_TURNS = 24


def is_group_name(name: str) -> bool:
    """Whether a settings name is a group (``"group:..."``) rather than a kappa class."""
    return name.startswith(GROUP_PREFIX)


def group_name(group: RotationGroup) -> str:
    """The settings name of a group: ``"group:"`` + its spec (``"group:D6"``, ``"group:T@0.1,..."``)."""
    return GROUP_PREFIX + group.spec()


def parse_typed_group(text: str) -> RotationGroup:
    """A group from the panel's text field: a spec (``T``, ``D6``, ``T@0.1,0.2,0.3``,
    ``C4@axis=1,0,0``), optionally written ``group:SPEC``.

    Raises:
        InputError: an empty text, or a group file (the browser does not name files to read).
        SymmetryError: a bad spec, naming it and the accepted forms.
    """
    t = str(text).strip()
    if t.lower().startswith(GROUP_PREFIX):
        t = t[len(GROUP_PREFIX):].strip()
    if not t:
        raise InputError("no group given: type a group spec such as T, O, I, D6, C4, Cinf, Dinf or T@0.1,0.2,0.3")
    if t.lower().endswith(".json") or "/" in t or "\\" in t:
        raise InputError(f"group {text!r}: group files are not read from the browser; type a spec such as T@0.1,0.2,0.3")
    try:
        return parse_group(t)
    except SymmetryError as exc:  # the browser refuses files: do not offer group:FILE.json
        raise SymmetryError(str(exc).replace(", or group:FILE.json", "")) from None


@dataclass(frozen=True, eq=False)
class SymChoice:
    """The symmetry a session explores.

    Attributes:
        name: what ``ViewSettings.sym`` holds (``"tless:II"``, ``"custom:1,1,6"``, ``"group:T"``).
        group: the rotation group (model frame).
        cls: the kappa class when the group is exactly some ``G(kappa)``, else None.
    """

    name: str
    group: RotationGroup
    cls: SymmetryClass | None

    @cached_property
    def harmonic(self) -> tuple[str, ...]:
        """The harmonic components as offered (``"h:l4 m-2"``), in encoding order (computed on
        first use: the embedding's set-up takes up to a second for a new band)."""
        return tuple(HARMONIC_PREFIX + n for n in harmonic.component_names(self.group))

    @property
    def kappa(self) -> Kappa | None:
        return None if self.cls is None else self.cls.kappa

    @property
    def spec(self) -> str:
        """The group's spec: the cache key of its harmonic values."""
        return self.group.spec()

    @property
    def components(self) -> tuple[str, ...]:
        """What can colour the points: SARR's six (with a kappa), then the harmonic ones."""
        return (COMPONENTS if self.cls is not None else ()) + self.harmonic

    @property
    def order_text(self) -> str:
        """``|G|`` for people: ``"24"``, or ``"infinite"`` for a continuous group."""
        return self.group.order_text

    def default_component(self, current: str) -> str:
        """``current`` where this choice offers it, else ``s_gamma`` (kappa) or the first harmonic one."""
        if self.cls is not None and current in COMPONENTS:
            return current
        comps = self.components
        if current in comps:
            return current
        if not comps:
            raise SymmetryError(f"{self.name}: nothing to colour by (no kappa, and the harmonic embedding of {self.group.type_name} is empty)")
        return "s_gamma" if self.cls is not None else comps[0]


def _class_of_group(name: str, group: RotationGroup) -> SymmetryClass | None:
    kappa = group.exact_kappa()
    if kappa is None:
        return None
    return SymmetryClass(name=name, kappa=kappa, description=group.describe())


@lru_cache(maxsize=64)
def _choice(name: str) -> SymChoice:
    if is_group_name(name):
        group = parse_typed_group(name)
        cls = _class_of_group(name, group)
    else:
        cls = resolve(name)
        group = cls.group()
    return SymChoice(name, group, cls)


def symmetry_choice(name: str, custom: SymmetryClass | None = None) -> SymChoice:
    """The :class:`SymChoice` of a settings name (cached); ``custom`` is the session's typed
    kappa class, used where ``name`` is its name.

    Raises:
        SymmetryError, InputError: an unknown class or a bad group spec, naming it.
    """
    if custom is not None and name == custom.name:
        return _custom_choice(custom)
    return _choice(str(name))


@lru_cache(maxsize=16)
def _custom_choice(custom: SymmetryClass) -> SymChoice:
    return SymChoice(custom.name, custom.group(), custom)


def orbit_elements(group: RotationGroup, turns: int = ORBIT_TURNS) -> np.ndarray:
    """The group elements an orbit ``{R @ g}`` is drawn with: ``(m, 3, 3)``.

    Finite groups: all ``|G|`` elements (identity first).  Cinf / Dinf: ``turns`` turns per
    coset.  SO3 (every pose looks the same): ``turns`` seeded random rotations.
    """
    if group.is_so3:
        return group.sample(max(1, math.ceil(turns / 4)))[:turns]
    return group.sample(turns)


def canonic_rotations(R: np.ndarray, choice: SymChoice) -> np.ndarray:
    """The canonic pose of ``(..., 3, 3)`` rotations: SARR's ``R|C`` with a kappa, else the
    orbit member nearest the identity (:func:`sarr_viz.groups.nearest_to_identity`)."""
    R = np.asarray(R, dtype=np.float64)
    if choice.cls is not None:
        return np.asarray(canonicalize(R, choice.cls))
    return nearest_to_identity(R, choice.group)


def check_component(choice: SymChoice, component: str) -> None:
    """Raise InputError for a component this choice does not offer, naming the choices (and
    why there are no SARR ones for a group without a kappa)."""
    if (choice.cls is not None and component in COMPONENTS) or component in choice.components:
        return
    offered = ", ".join(choice.components) or "none"
    why = "" if choice.cls is not None else f" ({choice.group.type_name} has no kappa, so no SARR components)"
    raise InputError(f"unknown component {component!r} for {choice.name}{why}; choose from {offered}")


def harmonic_index(choice: SymChoice, component: str) -> int | None:
    """Position of a harmonic component in :func:`sarr_viz.harmonic.encode`'s output (None for SARR ones).

    Raises:
        InputError: a component this choice does not offer (:func:`check_component`).
    """
    check_component(choice, component)
    if choice.cls is not None and component in COMPONENTS:
        return None
    return choice.harmonic.index(component)
