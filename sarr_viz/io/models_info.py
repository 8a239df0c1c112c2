"""BOP ``models_info.json`` and symmetry: entries from a group, merging, and the group (with
its kappa view) of BOP symmetry annotations (SPEC §6, §9).

The file layout itself is read and written by :mod:`sarr_viz.io.bop_dataset` (BOP's exact
layout, one object per line, numeric key order, atomic).  This module adds:

* :func:`models_info_entry` -- the one entry builder: ``diameter``, ``min_*``, ``size_*``
  and the **full** rotation group as ``symmetries_discrete`` (row-major 4x4 ``[R | t]``,
  identity not listed, ``t = c - R c`` about the symmetry centre ``c``) and
  ``symmetries_continuous`` (``{"axis", "offset": c}``).  It takes numbers, not a mesh (the
  diameter is geometry's: :func:`sarr_viz.geometry.entry_for_mesh` builds one from a mesh).
* :func:`merge_models_info` -- write or replace one object's entry, keeping the others.
* :func:`symmetry_from_entry` / :func:`symmetry_from_models_info` -- the rotation group of
  BOP annotations (:func:`sarr_viz.groups.group_from_bop`), their common fixed point, and
  the kappa view (:class:`KappaView`): the largest kappa subgroup and what it covers.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from ..errors import InputError
from ..groups import RotationGroup, group_from_bop, group_from_kappa
from ..symmetry import classes_for_kappa, format_kappa, kappa_to_json
from .bop_dataset import read_models_info, write_models_info
from .jsonfile import read_json

__all__ = [
    "KappaView",
    "kappa_view",
    "models_info_entry",
    "merge_models_info",
    "check_models_info",
    "object_id_from_path",
    "BopSymmetry",
    "symmetry_from_entry",
    "symmetry_from_models_info",
    "read_models_info",
    "write_models_info",
]

Kappa = tuple[float, float, float]
_CENTRE_TOL_MM = 0.5  # BOP annotations are printed with a few decimals


# --------------------------------------------------------------------------------------
# The kappa view of a group


@dataclass(frozen=True)
class KappaView:
    """What a per-axis kappa says about a rotation group.

    Attributes:
        kappa: the largest kappa whose group ``G(kappa)`` lies inside the group (the folds
            about the model's x, y, z axes).
        exact: ``G(kappa)`` is the whole group (then kappa *is* the object's symmetry class).
        covered: the order of ``G(kappa)`` (``inf`` with a continuous axis).
        order: the order of the group.
        classes: shipped classes with that kappa -- only when ``exact``.
    """

    kappa: Kappa
    exact: bool
    covered: float
    order: float
    group_name: str
    classes: tuple[str, ...] = ()

    @property
    def covers(self) -> str | None:
        """None when exact, else e.g. ``"kappa 1,1,3 covers 3 of 12 turns of T"``."""
        if self.exact:
            return None
        return f"kappa {format_kappa(self.kappa)} covers {_order_text(self.covered)} of {_order_text(self.order)} turns of {self.group_name}"

    def to_json(self) -> dict[str, Any]:
        """The kappa part of a detection's or annotation's JSON record: ``kappa``, ``kappa_exact``,
        ``kappa_order``, ``covers``, ``class`` (only for an exact kappa, else null), ``classes``."""
        return {
            "kappa": kappa_to_json(self.kappa),
            "kappa_exact": self.exact,
            "kappa_order": "inf" if math.isinf(self.covered) else int(self.covered),
            "covers": self.covers,
            "class": self.classes[0] if self.classes else None,
            "classes": list(self.classes),
        }


def kappa_view(group: RotationGroup) -> KappaView:
    """The largest kappa subgroup of ``group`` and whether it is the whole group."""
    k = group.kappa_subgroup()
    exact = group.exact_kappa() is not None
    sub = group_from_kappa(k)
    return KappaView(k, exact, sub.order, group.order, group.type_name, tuple(classes_for_kappa(k)) if exact else ())


def _order_text(order: float) -> str:
    return "inf" if math.isinf(order) else str(int(order))


# --------------------------------------------------------------------------------------
# Entries


def models_info_entry(
    vertices: Any,
    diameter: float,
    symmetry: RotationGroup | Sequence[float] | None = None,
    centre: Any = None,
) -> dict:
    """A BOP ``models_info.json`` entry (mm).

    Args:
        vertices: ``(V, 3)`` model vertices, mm (for ``min_*`` and ``size_*``).
        diameter: BOP's diameter, mm.
        symmetry: the object's rotation group, or a kappa (its ``G(kappa)``), or None (no
            symmetry keys, as BOP omits them for an object without symmetry).
        centre: ``(3,)`` symmetry centre in the model frame, mm (default: the origin).

    Returns:
        dict with ``diameter``, ``min_x/y/z``, ``size_x/y/z`` and, where the group is not
        trivial, ``symmetries_discrete`` (lists of 16) and/or ``symmetries_continuous``.
    """
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    lo, hi = v.min(axis=0), v.max(axis=0)
    entry: dict[str, Any] = {"diameter": _clean(diameter)}
    for i, ax in enumerate("xyz"):
        entry[f"min_{ax}"] = _clean(lo[i])
    for i, ax in enumerate("xyz"):
        entry[f"size_{ax}"] = _clean(hi[i] - lo[i])
    if symmetry is None:
        return entry
    group = symmetry if isinstance(symmetry, RotationGroup) else group_from_kappa(tuple(float(k) for k in symmetry))
    c = [0.0, 0.0, 0.0] if centre is None else [float(v) for v in np.asarray(centre, dtype=np.float64).reshape(3)]
    entry.update(group.to_bop(c))
    return entry


def _clean(v: float) -> float:
    """Round to 1e-9 and drop float noise (-0.0, 0.9999999999) so files are stable."""
    return round(float(v), 9) + 0.0


def object_id_from_path(path: str | os.PathLike) -> int | None:
    """BOP model file names carry the id: ``obj_000005.ply -> 5``; else None."""
    m = re.search(r"obj_0*(\d+)", Path(path).stem)
    return int(m.group(1)) if m else None


def merge_models_info(path: str | os.PathLike, obj_id: int, entry: Mapping[str, Any]) -> dict[int, dict]:
    """Write ``entry`` for ``obj_id`` into ``models_info.json``, creating the file or replacing
    that object's entry and keeping every other object (atomic).

    Raises:
        InputError: an existing file that is not a valid ``models_info.json`` (naming the file
            and the object), which is then left untouched.

    Returns:
        The merged ``{obj_id: entry}`` as written.
    """
    p = Path(path)
    info: dict[int, dict] = {}
    if check_models_info(p):
        info = read_models_info(p)
    info[int(obj_id)] = dict(entry)
    write_models_info(p, info)
    return info


def check_models_info(path: str | os.PathLike) -> bool:
    """Whether ``path`` holds a models_info.json to merge into (False: absent or empty, so a
    new one is written); checked before any work so a bad target fails first.

    Raises:
        InputError: the path is a folder, or holds something that is not a valid
            ``models_info.json`` (naming the file, the object and the field).
    """
    p = Path(path)
    if p.is_dir():
        raise InputError(f"{p}: is a folder, not a models_info.json file")
    if not p.exists() or p.stat().st_size == 0:
        return False
    _read_symmetries(read_json(p), p)  # a clear error for a bad annotation, before BOP's reader
    return True


# --------------------------------------------------------------------------------------
# BOP annotations -> group, centre and kappa view


@dataclass
class BopSymmetry:
    """What one object's BOP symmetry annotation says.

    Attributes:
        obj_id: the object.
        group: the annotated rotation group (discrete turns closed, continuous axes).
        view: its kappa view (largest kappa subgroup, whether it is the whole group).
        centre_mm: common fixed point of the annotated symmetries (model frame).
        notes: remarks (the listed turns were not closed, off-centre, an identity listed).
    """

    obj_id: int
    group: RotationGroup
    view: KappaView
    centre_mm: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    notes: list[str] = field(default_factory=list)

    @property
    def kappa(self) -> Kappa:
        return self.view.kappa

    @property
    def classes(self) -> list[str]:
        return list(self.view.classes)

    def to_dict(self) -> dict:
        """JSON record: ``group`` (type, order, axes, frame, spec), ``kappa`` (the largest kappa
        subgroup), ``kappa_exact``, ``covers``, ``class`` (only for an exact kappa), ``centre_mm``, ``notes``."""
        return {
            "obj_id": self.obj_id,
            "group": self.group.to_json(),
            **self.view.to_json(),
            "centre_mm": [round(float(v), 6) + 0.0 for v in self.centre_mm],
            "notes": list(self.notes),
        }


def symmetry_from_entry(obj_id: int, entry: Mapping[str, Any], source: str = "<models_info>") -> BopSymmetry:
    """The rotation group, fixed point and kappa view of one ``models_info.json`` entry.

    Args:
        obj_id: the object id (for messages).
        entry: raw JSON (lists) or as returned by :func:`read_models_info` (arrays).
        source: names the file in messages.

    Raises:
        InputError: a malformed annotation (not a list, not 16 / 3 finite numbers, not a
            rotation, no common fixed point), naming the file, the object and the field.
    """
    where = f"{source}: object {obj_id}"
    group = group_from_bop(entry, source=where)
    centre = _annotation_centre(entry, where)
    notes = _annotation_notes(entry, group, centre)
    return BopSymmetry(int(obj_id), group, kappa_view(group), [float(v) for v in centre], notes)


def _annotation_centre(entry: Mapping[str, Any], where: str) -> np.ndarray:
    """The common fixed point ``c``: ``t = c - R c`` for each discrete ``[R | t]`` and ``c`` on
    each continuous axis line (through its offset), by least squares."""
    A: list[np.ndarray] = []
    b: list[np.ndarray] = []
    for T in entry.get("symmetries_discrete", []) or []:
        M = np.asarray(T, dtype=np.float64).reshape(4, 4)  # validated by group_from_bop
        A.append(np.eye(3) - M[:3, :3])
        b.append(M[:3, 3])
    for k, s in enumerate(entry.get("symmetries_continuous", []) or []):
        axis = np.asarray(s["axis"], dtype=np.float64).reshape(3)
        axis = axis / np.linalg.norm(axis)
        off = _three_finite(s.get("offset", [0.0, 0.0, 0.0]), f"{where}: symmetries_continuous[{k}].offset")
        P = np.eye(3) - np.outer(axis, axis)
        A.append(P)
        b.append(P @ off)
    if not A:
        return np.zeros(3)
    M, y = np.concatenate(A), np.concatenate(b)
    c, *_ = np.linalg.lstsq(M, y, rcond=None)
    resid = float(np.abs(M @ c - y).max())
    if resid > _CENTRE_TOL_MM:
        raise InputError(f"{where}: the annotated symmetries have no common fixed point (off by {resid:.3g} mm): not a point group")
    return c


def _three_finite(value: Any, what: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64).reshape(3)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be 3 numbers, got {value!r}"[:300]) from None
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{what} {arr.tolist()} is not finite")
    return arr


def _annotation_notes(entry: Mapping[str, Any], group: RotationGroup, centre: np.ndarray) -> list[str]:
    notes = []
    listed = [np.asarray(T, dtype=np.float64).reshape(4, 4)[:3, :3] for T in entry.get("symmetries_discrete", []) or []]
    identities = [i for i, R in enumerate(listed) if np.abs(R - np.eye(3)).max() < 1e-3]
    for i in identities:
        notes.append(f"symmetries_discrete[{i}] is the identity (BOP leaves it out)")
    n_listed = len(listed) - len(identities)
    if group.is_finite and group.order > n_listed + 1:
        notes.append(f"BOP lists {n_listed} non-identity symmetries; closed under composition the group has {int(group.order)} elements")
    if float(np.linalg.norm(centre)) > _CENTRE_TOL_MM:
        notes.append(f"off-centre: the symmetries fix [{', '.join(f'{v:.3f}' for v in centre)}] mm, not the model origin")
    return notes


def _read_symmetries(data: Any, path: Path) -> dict[int, BopSymmetry]:
    """:func:`symmetry_from_entry` for every object of raw ``models_info.json`` content."""
    if not isinstance(data, Mapping):
        raise InputError(f"{path}: expected a JSON object keyed by object id, got {type(data).__name__}")
    out: dict[int, BopSymmetry] = {}
    for key, entry in data.items():
        try:
            oid = int(key)
        except (TypeError, ValueError):
            raise InputError(f"{path}: key {key!r} is not an integer object id") from None
        if not isinstance(entry, Mapping):
            raise InputError(f"{path}: object {oid}: expected an object with diameter and symmetries, got {type(entry).__name__}")
        out[oid] = symmetry_from_entry(oid, entry, str(path))
    return out


def symmetry_from_models_info(path: str | os.PathLike, obj_ids: Sequence[int] | None = None) -> list[BopSymmetry]:
    """:func:`symmetry_from_entry` for every object of a ``models_info.json`` (or ``obj_ids``).

    Raises:
        InputError: unreadable file, a malformed annotation, or an ``obj_id`` that is not in
            it (listing the known ids).
    """
    p = Path(path)
    info = _read_symmetries(read_json(p), p)
    ids = sorted(info) if obj_ids is None else [int(i) for i in obj_ids]
    missing = [i for i in ids if i not in info]
    if missing:
        raise InputError(f"{p}: no object {missing[0]}; objects: {', '.join(str(i) for i in sorted(info))}")
    return [info[i] for i in ids]
