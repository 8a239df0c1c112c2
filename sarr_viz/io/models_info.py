"""BOP ``models_info.json``: entries from detected symmetry, merging, and kappa from BOP
symmetry annotations (SPEC §6).

The file itself is read and written by :mod:`sarr_viz.io.bop_dataset` (one reader, one
writer: BOP's exact layout, one object per line, numeric key order, atomic); this module
adds what symmetry detection needs:

* :func:`entry_for_mesh` -- ``diameter``, ``min_*``, ``size_*`` and, for a kappa, the
  ``symmetries_discrete`` (row-major 4x4 ``[R | t]``, identity not listed) and
  ``symmetries_continuous`` (``{"axis", "offset"}``) about a symmetry centre ``c``
  (``t = c - R c``; offset ``c``), so off-centre models are annotated correctly.
* :func:`merge_models_info` -- write or replace one object's entry, keeping the others.
* :func:`kappa_from_entry` / :func:`kappa_from_models_info` -- turn BOP annotations into
  kappa where the annotated group is a kappa group, and say why not otherwise.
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
from ..symmetry import axis_rotation as _turn
from ..symmetry import group_closure
from ..symmetry import format_kappa, kappa_to_json, symmetry_group
from .bop_dataset import models_info_entry, read_models_info, write_models_info

__all__ = [
    "entry_for_mesh",
    "merge_models_info",
    "object_id_from_path",
    "KappaFromBop",
    "kappa_from_entry",
    "kappa_from_models_info",
    "read_models_info",
    "write_models_info",
]

_ATOL = 1e-3  # BOP annotations are printed with a few decimals


def entry_for_mesh(mesh: Any, kappa: Sequence[float] | None = None, centre: Sequence[float] | None = None) -> dict:
    """A BOP ``models_info.json`` entry for a mesh in mm.

    Args:
        mesh: ``trimesh.Trimesh`` (model frame, mm).
        kappa: the symmetry class (None: no symmetry keys, as BOP omits them for kappa 1,1,1).
        centre: ``(3,)`` symmetry centre in the model frame (default: the origin).

    Returns:
        dict with ``diameter``, ``min_x/y/z``, ``size_x/y/z`` and, where kappa has any
        symmetry, ``symmetries_discrete`` ((n, 4, 4) as lists of 16) and/or
        ``symmetries_continuous``.
    """
    entry = models_info_entry(mesh, None if kappa is None else tuple(float(k) for k in kappa))
    c = np.zeros(3) if centre is None else np.asarray(centre, dtype=np.float64).reshape(3)
    if "symmetries_discrete" in entry:
        mats = []
        for T in entry["symmetries_discrete"]:
            T = np.asarray(T, dtype=np.float64).reshape(4, 4).copy()
            T[:3, 3] = c - T[:3, :3] @ c  # x -> R (x - c) + c
            mats.append([_clean(v) for v in T.reshape(16)])
        entry["symmetries_discrete"] = mats
    if "symmetries_continuous" in entry:
        entry["symmetries_continuous"] = [
            {"axis": [_clean(v) for v in s["axis"]], "offset": [_clean(v) for v in c]} for s in entry["symmetries_continuous"]
        ]
    for k in ("diameter", "min_x", "min_y", "min_z", "size_x", "size_y", "size_z"):
        entry[k] = _clean(entry[k])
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

    Returns:
        The merged ``{obj_id: entry}`` as written.
    """
    p = Path(path)
    info: dict[int, dict] = read_models_info(p) if p.is_file() and p.stat().st_size else {}
    info[int(obj_id)] = dict(entry)
    write_models_info(p, info)
    return info


# --------------------------------------------------------------------------------------
# BOP annotations -> kappa


@dataclass
class KappaFromBop:
    """What a BOP symmetry annotation says in kappa terms.

    Attributes:
        obj_id: the object.
        kappa: the kappa whose group equals the annotated one, or None.
        classes: shipped classes with that kappa.
        why: None when ``kappa`` is set, else why the annotation is not a kappa group.
        order: number of elements of the annotated group (``inf`` with a continuous axis).
        centre_mm: common fixed point of the annotated symmetries (model frame).
        notes: remarks (the listed elements were not closed, off-centre offsets, ...).
    """

    obj_id: int
    kappa: tuple[float, float, float] | None
    classes: list[str] = field(default_factory=list)
    why: str | None = None
    order: float = 1.0
    centre_mm: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {
            "obj_id": self.obj_id,
            "kappa": None if self.kappa is None else kappa_to_json(self.kappa),
            "class": self.classes[0] if self.classes else None,
            "classes": list(self.classes),
            "why": self.why,
            "order": "inf" if math.isinf(self.order) else int(self.order),
            "centre_mm": [round(float(v), 6) for v in self.centre_mm],
            "notes": list(self.notes),
        }


def _index(elems: list[np.ndarray], R: np.ndarray, tol: float = 1e-2) -> int:
    """Index of ``R`` among ``elems`` (max-abs difference below ``tol``), or -1."""
    if not elems:
        return -1
    d = np.abs(np.stack(elems) - R).reshape(len(elems), 9).max(axis=1)
    i = int(d.argmin())
    return i if d[i] < tol else -1


def _axis_angle(R: np.ndarray) -> tuple[np.ndarray, float]:
    from scipy.spatial.transform import Rotation

    v = Rotation.from_matrix(R).as_rotvec()
    a = float(np.linalg.norm(v))
    return (v / a if a > 1e-9 else np.array([0.0, 0.0, 1.0])), a


def _describe(R: np.ndarray) -> str:
    ax, a = _axis_angle(R)
    return f"a {math.degrees(a):.4g}-degree turn about [{', '.join(f'{v:.3g}' for v in ax)}]"


def kappa_from_entry(obj_id: int, entry: Mapping[str, Any]) -> KappaFromBop:
    """The kappa of one ``models_info.json`` entry's symmetry annotation.

    The annotated group is generated by ``symmetries_discrete`` (rotation parts, closed under
    composition) and ``symmetries_continuous``; it is a kappa group when it equals
    ``G(kappa)`` for some kappa (SPEC §1).  Translations must share one fixed point (the
    symmetry centre, reported).

    Args:
        obj_id: the object id (for messages).
        entry: as returned by :func:`read_models_info` (arrays) or raw JSON (lists).
    """
    from ..geometry.detect import classes_for_kappa

    res = KappaFromBop(obj_id=int(obj_id), kappa=None)
    raw_disc = entry.get("symmetries_discrete")
    disc = [] if raw_disc is None else [np.asarray(T, dtype=np.float64).reshape(4, 4) for T in raw_disc]
    raw_cont = entry.get("symmetries_continuous")
    cont = [] if raw_cont is None else list(raw_cont)
    rots, trans = [], []
    for i, T in enumerate(disc):
        R = T[:3, :3]
        if abs(np.linalg.det(R) + 1) < 0.1:
            res.why = f"symmetries_discrete[{i}] is a reflection (det -1), not a rotation"
            return res
        if np.abs(R.T @ R - np.eye(3)).max() > 0.02:
            res.why = f"symmetries_discrete[{i}] has no rotation part (R^T R differs from I by {np.abs(R.T @ R - np.eye(3)).max():.3g})"
            return res
        U, _, Vt = np.linalg.svd(R)
        R = U @ Vt
        if np.abs(R - np.eye(3)).max() < _ATOL:
            res.notes.append(f"symmetries_discrete[{i}] is the identity (BOP leaves it out)")
            continue
        rots.append(R)
        trans.append(T[:3, 3])
    # Common centre: t = c - R c for every discrete element; continuous axes pass through it.
    A = [np.eye(3) - R for R in rots]
    b = list(trans)
    axes = []
    for i, s in enumerate(cont):
        try:
            ax = np.asarray(s["axis"], dtype=np.float64).reshape(3)
            off = np.asarray(s.get("offset", [0, 0, 0]), dtype=np.float64).reshape(3)
        except (KeyError, TypeError, ValueError):
            res.why = f"symmetries_continuous[{i}] needs an axis of 3 numbers"
            return res
        n = np.linalg.norm(ax)
        if n < 1e-9:
            res.why = f"symmetries_continuous[{i}] has a zero axis"
            return res
        ax = ax / n
        axes.append(ax)
        P = np.eye(3) - np.outer(ax, ax)  # c lies on the axis line through `off`
        A.append(P)
        b.append(P @ off)
    if A:
        M, y = np.concatenate(A), np.concatenate(b)
        c, *_ = np.linalg.lstsq(M, y, rcond=None)
        resid = float(np.abs(M @ c - y).max())
        res.centre_mm = [float(v) for v in c]
        if resid > 0.5:
            res.why = f"the annotated symmetries have no common fixed point (off by {resid:.3g} mm): not a point group"
            return res
        if float(np.linalg.norm(c)) > 0.5:
            res.notes.append(f"off-centre: the symmetries fix [{', '.join(f'{v:.3f}' for v in c)}] mm, not the model origin")

    # Continuous part.
    cont_axis: int | None = None
    if axes:
        idx = []
        for ax in axes:
            hit = [k for k in range(3) if abs(abs(ax[k]) - 1) < _ATOL]
            if not hit:
                res.why = f"continuous axis [{', '.join(f'{v:.3g}' for v in ax)}] is not one of the object's x, y, z axes"
                return res
            idx.append(hit[0])
        if len(set(idx)) >= 2:
            res.kappa = (math.inf, math.inf, math.inf)
            res.order = math.inf
            res.classes = classes_for_kappa(res.kappa)
            res.notes.append("two continuous axes: all rotations (a sphere)")
            return res
        cont_axis = idx[0]
    if cont_axis is not None:
        e = np.eye(3)[cont_axis]
        flips = False
        for R in rots:
            v = R @ e
            if abs(v[cont_axis] - 1) < _ATOL:
                continue  # a turn about the axis itself: part of the continuous symmetry
            if abs(v[cont_axis] + 1) < _ATOL:
                flips = True
                continue
            res.why = (f"{_describe(R)} moves the continuous {'xyz'[cont_axis]} axis: the group is "
                       "not the symmetry of a single axis (no kappa)")
            return res
        k = [2.0 if flips else 1.0] * 3
        k[cont_axis] = math.inf
        res.kappa = (k[0], k[1], k[2])
        res.order = math.inf
        res.classes = classes_for_kappa(res.kappa)
        return res

    # Finite part.
    closed = group_closure(rots, cap=500, tol=1e-2) if rots else np.eye(3)[None]
    group = None if closed is None else list(closed)
    if group is None:
        res.why = "the listed rotations generate more than 500 elements (not a finite point group)"
        return res
    res.order = float(len(group))
    if len(group) > len(rots) + 1:
        res.notes.append(f"BOP lists {len(rots)} non-identity symmetries; closed under composition the group has {len(group)} elements")
    kappa = []
    for ax in range(3):
        best = 1
        for n in range(2, len(group) + 1):
            if _index(group, _turn(ax, 2 * math.pi / n)) >= 0:
                best = max(best, n)
        kappa.append(float(best))
    G = symmetry_group(tuple(kappa))
    gen = list(G.elements) if G.is_finite else []
    missing = [g for g in group if _index(gen, g) < 0]
    if missing or len(gen) != len(group):
        res.why = (f"the annotated group has {len(group)} elements but turns about x, y, z generate only "
                   f"{len(gen)} of them (kappa {format_kappa(kappa)})"
                   + (f"; e.g. {_describe(missing[0])} is not generated" if missing else ""))
        return res
    res.kappa = (kappa[0], kappa[1], kappa[2])
    res.classes = classes_for_kappa(res.kappa)
    return res


def kappa_from_models_info(path: str | os.PathLike, obj_ids: Sequence[int] | None = None) -> list[KappaFromBop]:
    """:func:`kappa_from_entry` for every object of a ``models_info.json`` (or ``obj_ids``).

    Raises:
        InputError: unreadable file, or an ``obj_id`` that is not in it (listing the known ids).
    """
    info = read_models_info(path)
    ids = sorted(info) if obj_ids is None else [int(i) for i in obj_ids]
    missing = [i for i in ids if i not in info]
    if missing:
        raise InputError(f"{path}: no object {missing[0]}; objects: {', '.join(str(i) for i in sorted(info))}")
    return [kappa_from_entry(i, info[i]) for i in ids]
