"""Symmetry detection: the whole rotation group of a mesh, and its kappa view (SPEC §9).

A turn is a symmetry when the Hausdorff distance between the turned and the original mesh
is below the tolerance (:mod:`.surface`):

* ``rule="strict"`` (default): vertex-to-surface distance (turned vertices to the nearest
  point of the original triangles, both turn directions), tolerance ``0.2 %`` of the
  diameter; faceted continuous surfaces pass, a detail of a millimetre does not.
* ``rule="bop"``: BOP's rule (SPEC §6): vertex-to-vertex Hausdorff distance below
  ``max(15 mm, 0.1 x diameter)``.  At such a loose tolerance turns about axes near the true
  ones pass too, so the search starts from the strict rule's group (its axes come from the
  geometry alone) and grows it: the answer does not depend on the pose.

Candidate axes come from the geometry (principal axes, convex-hull vertices, edge midpoints
and face centres, cross products and bisectors of axes found), not only x, y, z; each is
tested for n-fold (n <= ``max_fold``, every turn ``2 pi k / n`` must pass) and continuous
turns (:mod:`.folds`); the accepted turns are closed into a group, checked against the
mesh, and identified (:mod:`.search`, :mod:`.groupfit`).  The search runs about the surface
centroid, which every symmetry fixes; the turns that also keep the model origin fixed are
the group about the origin, and a mesh symmetric only about its centroid is reported as
off-centre, with the offset to put in BOP's ``models_info.json``.

The **kappa** is the largest kappa subgroup of the group (the folds about the model's x, y
and z axes).  It is the object's symmetry class only when it is the whole group; otherwise
the report says what it covers ("kappa 1,1,3 covers 3 of 12 turns of T").
"""

from __future__ import annotations

import math
import os
import time
import warnings
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Literal

import numpy as np

from .. import sarr
from ..errors import InputError, SymmetryError
from ..groups import RotationGroup, axis_angle_rotation, group_from_rotations
from ..io.models_info import KappaView, kappa_view
from ..symmetry import SymLike, format_kappa, kappa_to_json, resolve
from .folds import CONTINUOUS_TEST_DEG
from .groupfit import rotation_text, stabilizer
from .mesh import load_mesh, mesh_diameter, surface_centroid
from .search import MAX_TESTED_AXES, GroupSearch, SearchResult
from .surface import MeshSurface, Metric

__all__ = [
    "SymmetryDetection",
    "detect_symmetry",
    "bop_tolerance",
    "strict_tolerance",
    "mesh_fit",
    "Rule",
    "MAX_FOLD",
]

Rule = Literal["strict", "bop"]
AXES = "xyz"
STRICT_FRACTION = 0.002
LOOSE_FRACTION = 0.01  # above this fraction of the diameter a search is seeded with the strict one's turns
MAX_FOLD = 360  # the largest n-fold turn a C_n / D_n group may have (groups' limit)


def bop_tolerance(diameter_mm: float) -> float:
    """BOP's symmetry tolerance ``max(15 mm, 0.1 x diameter)``."""
    return max(15.0, 0.1 * float(diameter_mm))


def strict_tolerance(diameter_mm: float) -> float:
    """The strict tolerance: 0.2 % of the diameter (0.2 mm for a 100 mm object)."""
    return STRICT_FRACTION * float(diameter_mm)


@dataclass
class SymmetryDetection:
    """What :func:`detect_symmetry` found.

    Attributes:
        group: the rotation group about ``centre_mm`` (model frame).
        group_at_origin: the part of it that also keeps the model origin fixed.
        kappa: the largest kappa subgroup of ``group`` (``math.inf`` for continuous).
        kappa_at_origin: that of ``group_at_origin``.
        classes: shipped classes with this kappa, only when the kappa is the whole group;
            ``class_name`` the first or None.
        off_centre: the mesh is more symmetric about its centroid than about its origin.
        centre_mm: the centre the group refers to (origin or centroid), model frame.
        rule, metric, tolerance_mm, diameter_mm: how distances were judged.
        candidates: per model axis (x, y, z) and candidate turn: ``axis``, ``fold`` (int or
            ``"inf"``), ``angle_deg``, ``distance_mm`` (Hausdorff of one turn),
            ``group_distance_mm`` (worst over all turns of that order, where checked),
            ``symmetric``.
        turns: the accepted turns that generate the group: ``axis``, ``fold``,
            ``distance_mm``, ``source`` (where the candidate axis came from).
        axes_tested: candidate axes tested beyond x, y, z; ``moments`` the shape of the
            second-moment tensor (``round``, ``axial``, ``distinct``), which bounds where
            axes can lie; ``exhausted``: the candidate budget ran out.
        problem: None when the whole group maps the mesh onto itself and every accepted
            turn combined, else why not (a loose tolerance accepting turns that do not combine).
        path: the mesh file, if loaded from one.
    """

    group: RotationGroup
    group_at_origin: RotationGroup
    off_centre: bool
    centre_mm: np.ndarray
    centroid_mm: np.ndarray
    rule: str
    metric: Metric
    tolerance_mm: float
    diameter_mm: float
    candidates: list[dict] = field(default_factory=list)
    turns: list[dict] = field(default_factory=list)
    axes_tested: int = 0
    moments: str = ""
    exhausted: bool = False
    problem: str | None = None
    n_vertices: int = 0
    n_faces: int = 0
    path: str | None = None
    seconds: float = 0.0
    units: dict | None = None  # how the input's unit was read (``geometry.mesh.UnitChoice.to_json``), where known

    @cached_property
    def view(self) -> KappaView:
        """The kappa view of the group (computed once: every kappa property reads it)."""
        return kappa_view(self.group)

    @property
    def kappa(self) -> tuple[float, float, float]:
        return self.view.kappa

    @property
    def kappa_at_origin(self) -> tuple[float, float, float]:
        return self.group_at_origin.kappa_subgroup()

    @property
    def kappa_exact(self) -> bool:
        """Whether the kappa group is the whole group (kappa is then the symmetry class)."""
        return self.view.exact

    @property
    def classes(self) -> list[str]:
        return list(self.view.classes)

    @property
    def class_name(self) -> str | None:
        return self.classes[0] if self.classes else None

    @property
    def kappa_str(self) -> str:
        return format_kappa(self.kappa)

    @property
    def covers(self) -> str | None:
        """None when the kappa is the whole group, else e.g. ``"kappa 1,1,3 covers 3 of 12 turns of T"``."""
        return self.view.covers

    def to_dict(self) -> dict:
        """JSON record: ``group`` (type, order -- ``"inf"`` if continuous --, axes, frame, spec),
        ``kappa`` (ints, ``"inf"``), ``kappa_exact``, ``covers``, ``class`` (or null) and the details."""
        return {
            "mesh": self.path,
            "group": self.group.to_json(),
            **self.view.to_json(),
            "group_at_origin": self.group_at_origin.to_json(),
            "kappa_at_origin": kappa_to_json(self.kappa_at_origin),
            "off_centre": bool(self.off_centre),
            "centre_mm": [round(float(v), 6) + 0.0 for v in self.centre_mm],
            "centroid_mm": [round(float(v), 6) + 0.0 for v in self.centroid_mm],
            "rule": self.rule,
            "metric": self.metric,
            "tolerance_mm": round(float(self.tolerance_mm), 6),
            "diameter_mm": round(float(self.diameter_mm), 6),
            "vertices": int(self.n_vertices),
            "faces": int(self.n_faces),
            "consistent": self.problem is None,
            "problem": self.problem,
            "turns": self.turns,
            "axes_tested": int(self.axes_tested),
            "moments": self.moments,
            "exhausted": bool(self.exhausted),
            "group_complete": not self.exhausted,
            "candidates": self.candidates,
            "seconds": round(self.seconds, 3),
            "units": self.units or {"input": "mm", "to_mm": 1.0, "guessed": False, "warning": None},
        }

    def summary(self) -> str:
        """Human-readable report: group, kappa and what it covers, distances per model axis."""
        lines = [
            f"mesh: {self.path or '<mesh>'} ({self.n_vertices} vertices, {self.n_faces} faces, diameter {self.diameter_mm:.3f} mm)"
            + _units_text(self.units),
            f"rule: {self.rule} ({self.metric} Hausdorff distance < {self.tolerance_mm:.4g} mm)",
            self._kappa_line(),  # line 3: "kappa: ...  class: ..." (apps/03 prints it)
            f"group: {self.group.describe()}" + (" -- found so far: the search ran out (see the warning)" if self.exhausted else ""),
        ]
        if self.off_centre:
            c = ", ".join(f"{v:.3f}" for v in self.centre_mm)
            lines.append(
                f"off-centre: symmetric about its centroid ({c}) mm, not about its origin "
                f"(group there: {self.group_at_origin.type_name}, kappa {format_kappa(self.kappa_at_origin)}); re-centre it "
                f"(load_mesh(center=True)) or use the offset in models_info.json"
            )
        if self.problem:
            lines.append(f"warning: {self.problem}")
        if self.exhausted:
            lines.append(f"warning: the search ran out after {MAX_TESTED_AXES} candidate axes: {self.group.type_name} is what it "
                         f"found so far, not proven to be the whole group (it may be larger); try --tol-mm or a cleaner mesh")
        lines += ["", self._turns_line(), "", "distance per candidate turn about the model axes (mm; * = symmetric: every turn of that order passes):"]
        lines += [f"  {ax}: " + "  ".join(_row_cell(c) for c in self.candidates if c["axis"] == ax) for ax in AXES]
        return "\n".join(lines)

    def _kappa_line(self) -> str:
        view = self.view
        if view.exact:
            cls = f"  class: {', '.join(view.classes)}" if view.classes else "  class: none shipped"
            return f"kappa: {self.kappa_str}{cls}"
        return (f"kappa: {self.kappa_str} (largest kappa subgroup; {view.covers}: not the object's symmetry class, "
                f"SARR and the canonic |C forms cannot express it; use the harmonic representation or d_G)")

    def _turns_line(self) -> str:
        accepted = "; ".join(f"{t['fold']}-fold about [{', '.join(f'{v:.3g}' for v in t['axis'])}] ({t['source']})" for t in self.turns)
        return (f"axes tested: x, y, z and {self.axes_tested} from the geometry (moments: {self.moments}); "
                f"generating turns: {accepted or 'none'}")


def _units_text(units: dict | None) -> str:
    """``"; input in m, x 1000 to mm (guessed)"`` where the input was not read as plain mm."""
    if not units or (units["input"] == "mm" and not units["guessed"]):
        return ""
    scale = f", x {units['to_mm']:g} to mm" if units["input"] != "mm" else ""
    return f"; input in {units['input']}{scale}{' (guessed)' if units['guessed'] else ''}; every distance below in mm"


def _row_cell(c: dict) -> str:
    d = c["group_distance_mm"] if c["group_distance_mm"] is not None else c["distance_mm"]
    return f"{c['fold']}:{d:.3g}{'*' if c['symmetric'] else ''}"


def _tolerance(rule: str, tol_mm: float | None, diameter: float) -> float:
    if tol_mm is not None:
        if not (np.isfinite(tol_mm) and tol_mm > 0):
            raise InputError(f"tolerance must be a positive number of mm, got {tol_mm}")
        return float(tol_mm)
    return bop_tolerance(diameter) if rule == "bop" else strict_tolerance(diameter)


def _check_options(rule: str, max_fold: int, centre: str) -> None:
    if rule not in ("strict", "bop"):
        raise InputError(f"unknown detection rule {rule!r}; choose strict or bop")
    if not 2 <= int(max_fold) <= MAX_FOLD:
        raise InputError(f"max_fold must be between 2 and {MAX_FOLD} (a C_n group has at most {MAX_FOLD} turns), got {max_fold}")
    if centre not in ("auto", "origin", "centroid"):
        raise InputError(f"unknown centre {centre!r}; choose auto, origin or centroid")


def detect_symmetry(
    mesh: Any,
    rule: Rule = "strict",
    tol_mm: float | None = None,
    max_fold: int = 36,
    metric: Metric | None = None,
    centre: Literal["auto", "origin", "centroid"] = "auto",
) -> SymmetryDetection:
    """The rotation symmetry group of a mesh (mm), with its kappa view.

    Args:
        mesh: a ``trimesh.Trimesh`` or a path to a mesh file.
        rule: ``"strict"`` (0.2 % of the diameter, vertex-to-surface) or ``"bop"``
            (``max(15 mm, 0.1 x diameter)``, vertex-to-vertex, SPEC §6).
        tol_mm: explicit tolerance in mm (overrides the rule's).
        max_fold: largest n tested per axis (2 .. 360; at least 36 is sensible).
        metric: override the distance (``"surface"`` or ``"vertex"``).
        centre: ``"auto"`` searches about the surface centroid and reports how much of the
            group keeps the origin fixed (off-centre symmetry); ``"origin"``/``"centroid"``
            search about that point only.

    Returns:
        :class:`SymmetryDetection`.

    Raises:
        InputError: bad tolerance, rule, centre or max_fold, or an unreadable mesh file.
    """
    return _detection(mesh, rule, tol_mm, max_fold, metric, centre)[0]


def _detection(
    mesh: Any,
    rule: Rule,
    tol_mm: float | None,
    max_fold: int,
    metric: Metric | None,
    centre: Literal["auto", "origin", "centroid"],
    diameter: float | None = None,
) -> tuple[SymmetryDetection, MeshSurface]:
    """:func:`detect_symmetry`, and the :class:`MeshSurface` it searched (about the centre the
    search used: the centroid, or the origin for ``centre="origin"``), so that a sweep measures
    on it again (its trees and remembered turns) instead of building another.

    Args:
        diameter: the mesh's diameter where the caller has it already (None: computed).

    Returns:
        ``(detection, surface)``.
    """
    t0 = time.perf_counter()
    _check_options(rule, max_fold, centre)
    path = None
    if isinstance(mesh, (str, os.PathLike)):
        path = str(mesh)
        mesh = load_mesh(mesh)
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    diameter = mesh_diameter(vertices) if diameter is None else diameter
    if diameter <= 0:
        raise InputError(f"{path or 'mesh'}: all vertices coincide (diameter 0)")
    tol = _tolerance(rule, tol_mm, diameter)
    met: Metric = metric or ("vertex" if rule == "bop" else "surface")
    centroid = surface_centroid(mesh)
    about = np.zeros(3) if centre == "origin" else centroid
    surf = MeshSurface(mesh, about)
    found = _search(surf, met, tol, int(max_fold), diameter)
    at_origin, off, used = found.group, False, about
    if centre == "auto":
        at_origin = stabilizer(found.group, -about, tol)
        off = at_origin.order < found.group.order or at_origin.kind != found.group.kind
        used = about if off else np.zeros(3)
    det = SymmetryDetection(
        group=found.group,
        group_at_origin=at_origin,
        off_centre=off,
        centre_mm=np.asarray(used, dtype=np.float64),
        centroid_mm=centroid,
        rule=rule if tol_mm is None else f"{rule} (tolerance set)",
        metric=met,
        tolerance_mm=tol,
        diameter_mm=diameter,
        candidates=found.rows,
        turns=[a.to_dict() for a in found.accepted],
        axes_tested=found.tested,
        moments=found.inertia,
        exhausted=found.exhausted,
        problem=found.problem,
        n_vertices=len(vertices),
        n_faces=len(mesh.faces),
        path=path,
        seconds=time.perf_counter() - t0,
    )
    return det, surf


def _search(surf: MeshSurface, metric: Metric, tol: float, max_fold: int, diameter: float) -> SearchResult:
    """The group search on ``surf`` (the mesh about the centre searched).  A loose tolerance (over
    1 % of the diameter, as BOP's 15 mm floor) passes turns about many axes near the true ones,
    and whichever passes first would decide the group (that depends on the pose): it is seeded
    with the strict search's turns (:class:`.search.GroupSearch` ``seed``), so it grows the
    mesh's exact group."""
    strict = strict_tolerance(diameter)
    if tol <= LOOSE_FRACTION * diameter:
        return GroupSearch(surf, metric, tol, max_fold, _moment_tol(tol, diameter)).run()
    tight = GroupSearch(surf, "surface", strict, max_fold, _moment_tol(strict, diameter))
    seed = tight.run().accepted  # they generate a group the mesh has, even where the search noted a problem
    return GroupSearch(surf, metric, tol, max_fold, _moment_tol(tol, diameter), seed=seed, prescan=tight.scan).run()


def _moment_tol(tol: float, diameter: float) -> float:
    """Second moments count as equal within what the tolerance (and noise below it) can move them."""
    return max(0.01, 6.0 * tol / diameter)


def mesh_fit(mesh: Any, sym: SymLike, R: np.ndarray, C: np.ndarray | None = None, tol_mm: float | None = None) -> dict:
    """Whether a kappa fits a mesh, judged by the geometry (``check --mesh``).

    * P1 (mesh): the canonic pose ``C(R)`` must look like ``R``: the mesh turned by
      ``R^T C(R)`` (in the object frame) must stay within ``tol_mm`` of itself.
    * P2 (mesh): every symmetry the mesh really has (its whole detected group, strict rule)
      must leave SARR unchanged: otherwise two poses look identical but get different SARR.

    Args:
        mesh: ``trimesh.Trimesh`` or path.
        sym: the class / kappa being tested.
        R: ``(N, 3, 3)`` grid rotations; C: their canonic rotations (computed if None).
        tol_mm: distance tolerance (default: the strict detection tolerance).

    Returns:
        dict with ``kappa_mesh`` (the mesh's largest kappa subgroup), ``group_mesh``,
        ``tolerance_mm``, ``p1_max_mm``, ``p1_bad_poses``, ``p2_violations``,
        ``p2_bad_poses``, ``fits``, ``why`` and per-pose ``p1_mm`` ((N,) array).
    """
    if isinstance(mesh, (str, os.PathLike)):
        mesh = load_mesh(mesh)
    cls = resolve(sym)
    det = detect_symmetry(mesh, rule="strict", tol_mm=tol_mm, centre="auto")
    tol = det.tolerance_mm
    surf = MeshSurface(mesh, det.centre_mm)
    R = np.asarray(R, dtype=np.float64)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        if C is None:
            C = sarr.canonicalize(R, cls)
        p1_mm = _p1_distances(surf, np.einsum("nji,njk->nik", R, C), tol)
        viol, p2_bad = _p2_violations(det.group, R, cls)
    why = []
    if (p1_mm > tol).any():
        why.append(f"kappa {cls.kappa_str} claims turns the mesh does not have (worst {p1_mm.max():.3g} mm off)")
    if viol:
        why.append(f"the mesh has symmetries (group {det.group.type_name}, kappa {det.kappa_str}) that kappa {cls.kappa_str} does not fold")
    return {
        "kappa_mesh": kappa_to_json(det.kappa),
        "group_mesh": det.group.type_name,
        "tolerance_mm": round(tol, 6),
        "p1_max_mm": round(float(p1_mm.max(initial=0.0)), 6),
        "p1_bad_poses": int((p1_mm > tol).sum()),
        "p2_violations": viol,
        "p2_bad_poses": int(p2_bad.sum()),
        "fits": not why,
        "why": "; ".join(why) if why else None,
        "p1_mm": p1_mm,
    }


def _p1_distances(surf: MeshSurface, Q: np.ndarray, tol: float) -> np.ndarray:
    """Mesh distance of each object-frame turn ``Q[i]`` (few distinct ones: each once)."""
    keys = np.round(Q.reshape(len(Q), 9), 4)
    uniq, inv = np.unique(keys, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    d_u = np.zeros(len(uniq))
    for u in range(len(uniq)):
        d_u[u] = surf.distance(Q[np.flatnonzero(inv == u)[0]], surf.all, "surface", tol)
    return d_u[inv]


def _p2_violations(group: RotationGroup, R: np.ndarray, cls: Any) -> tuple[int, np.ndarray]:
    els = group.sample(12)
    S = sarr.forward(R, cls)
    bad = np.zeros(len(R), dtype=bool)
    viol = 0
    for g in els:
        if float(np.abs(g - np.eye(3)).max()) < 1e-9:
            continue
        d = np.abs(sarr.forward(R @ g, cls) - S).reshape(len(R), 6).max(axis=1)
        viol += int((d > 1e-6).sum())
        bad |= d > 1e-6
    return viol, bad


SWEEP_RANGE = (1e-5, 1e-2)  # tolerances swept, as fractions of the diameter
_SWEEP_STEPS = 24  # at most this many groups along one sweep


def tolerance_sweep(
    mesh: Any,
    lo: float = SWEEP_RANGE[0],
    hi: float = SWEEP_RANGE[1],
    max_fold: int = 36,
    metric: Metric = "surface",
) -> list[dict]:
    """The detected group as a function of the tolerance, from ``hi`` down to ``lo`` x diameter.

    A group found at tolerance ``t`` stays the answer for every tolerance from its worst turn's
    deviation ``d`` up to ``t``, so the sweep detects at ``hi``, measures each turn of the
    group (exact largest vertex-to-surface distance, :meth:`MeshSurface.max_distance`; a
    continuous group by 12 turns per coset), and goes on just below ``d``: the thresholds are
    the measured deviations, not a grid.  Below a finite group's threshold the answer is the
    subgroup of its turns that still pass (closed and checked, no new detection: every
    symmetry at a tighter tolerance is one at the looser); only a continuous group (or turns
    that pass but do not close) is detected again, and where the detection's own turns still
    pass below a sampled deviation, the tolerance steps down by 1.5x.

    Args:
        mesh: ``trimesh.Trimesh`` (mm) or a path.
        lo, hi: the range swept, as fractions of the diameter (``0 < lo < hi``).
        max_fold, metric: as :func:`detect_symmetry`.

    Returns:
        One dict per group, loosest first: ``group`` (type, order, spec), ``from_mm`` /
        ``to_mm`` (the tolerances it is the answer for; ``from_mm`` is its threshold),
        ``from_fraction`` / ``to_fraction`` (of the diameter), ``broken``: the turns that fail
        below the threshold, worst first (up to 6: ``turn`` text and ``deviation_mm``).

    Raises:
        InputError: a bad range, or what :func:`detect_symmetry` raises.
    """
    if not (0 < lo < hi < 1):
        raise InputError(f"tolerance sweep range must satisfy 0 < lo < hi < 1 (fractions of the diameter), got {lo}, {hi}")
    if isinstance(mesh, (str, os.PathLike)):
        mesh = load_mesh(mesh)
    diameter = mesh_diameter(np.asarray(mesh.vertices, dtype=np.float64))
    t, floor = hi * diameter, lo * diameter
    # The detection's surface (about the centroid, as centre_mm) serves every measure below.
    det, surf = _detection(mesh, "strict", t, max_fold, metric, "centroid", diameter)
    group = det.group
    axes = [np.asarray(a["axis"], dtype=np.float64) for a in det.turns if a["fold"] == "inf"]
    scans: dict = {}  # one surface and one axis scan for every detection below
    out: list[dict[str, Any]] = []
    for _ in range(_SWEEP_STEPS):
        els = np.array([g for g in group.sample(12) if float(np.abs(g - np.eye(3)).max()) > 1e-9]).reshape(-1, 3, 3)
        dev = _turn_deviations(surf, els, metric, floor, exact_all=group.is_finite)
        worst = float(dev.max(initial=0.0))
        order = np.argsort(-dev, kind="stable")
        step: dict[str, Any] = {"group": {k: group.to_json()[k] for k in ("type", "order", "spec")},
                "from_mm": round(max(min(worst, t), floor), 9), "to_mm": round(t, 9),
                "from_fraction": round(max(min(worst, t), floor) / diameter, 9), "to_fraction": round(t / diameter, 9),
                "broken": [{"turn": rotation_text(els[i]), "deviation_mm": round(float(dev[i]), 9)} for i in order[:6] if worst > floor]}
        again = bool(out) and out[-1]["group"]["type"] == step["group"]["type"] and out[-1]["group"]["order"] == step["group"]["order"]
        if again:  # the detection's own turns pass below the sampled deviation: the group holds down to here
            step["to_mm"], step["to_fraction"] = out[-1]["to_mm"], out[-1]["to_fraction"]
            out[-1] = step
        else:
            out.append(step)
        if worst <= floor or not len(els):
            break
        t = min(worst, t / 1.5) * (1.0 - 1e-6) if again else worst * (1.0 - 1e-6)
        if not group.is_finite and _continuous_test_below(surf, axes, metric, t):
            t /= 1.5  # the detection's own turns still pass at t: it would say this group again (skip that detection)
        if t <= floor:
            break
        sub = _passing_subgroup(els, dev, t) if group.is_finite else None
        if sub is None:  # detect again (as detect_symmetry about the centroid), reusing the surface and the scan
            found = GroupSearch(surf, metric, t, int(max_fold), _moment_tol(t, diameter), scans).run()
            sub, axes = found.group, [a.axis for a in found.accepted if math.isinf(a.fold)]
        group = sub
    return out


def _turn_deviations(surf: MeshSurface, els: np.ndarray, metric: Metric, floor: float, exact_all: bool) -> np.ndarray:
    """``(m,)`` largest deviation (mm) of each turn of ``els`` (``(m, 3, 3)``), exact on all
    vertices (figures up to ``floor`` may be upper bounds).  With ``exact_all`` False (the
    sampled turns of a continuous group, where only the worst few matter) every turn is
    measured on the 500-vertex screening subset and the 6 worst of those on all vertices; the
    rest keep their subset figure (a lower bound)."""
    if exact_all or len(surf.screen) == len(surf.all):
        return np.array([surf.max_distance(g, surf.all, metric, below=floor) for g in els])
    dev = np.array([surf.max_distance(g, surf.screen, metric) for g in els])
    top = np.argsort(-dev, kind="stable")[:6]
    dev[top] = [surf.max_distance(els[i], surf.all, metric, below=floor) for i in top]
    return dev


def _continuous_test_below(surf: MeshSurface, axes: list[np.ndarray], metric: Metric, t: float) -> bool:
    """Whether every turn the continuous test makes about ``axes`` deviates by less than ``t`` mm
    (exactly; the irregular angles, the first three on all vertices, the rest on the screening
    subset, as :func:`.folds.axis_fold`): then the detection at ``t`` accepts those axes as
    continuous again.

    Every turn is tried on the subset first (its exact figure there bounds the all-vertex one
    from below, so a failing turn is found cheaply), and each measure stops at the first point
    known to be ``t`` off.

    Returns:
        True when the largest deviation is below ``t``.
    """
    turns = [(axis_angle_rotation(u, math.radians(deg)), k < 3) for u in axes for k, deg in enumerate(CONTINUOUS_TEST_DEG)]
    if any(surf.max_distance(R, surf.screen, metric, stop=t) >= t for R, _ in turns):
        return False
    return not any(surf.max_distance(R, surf.all, metric, stop=t) >= t for R, on_all in turns if on_all)


def _passing_subgroup(els: np.ndarray, dev: np.ndarray, t: float) -> RotationGroup | None:
    """The group the turns ``els`` (``(m, 3, 3)``, a finite group less its identity) that deviate
    by at most ``t`` mm generate, when every element of it is among them (a turn is matched to
    ``els`` within 1e-6); None when they generate a turn that fails (detect again)."""
    keep = els[dev <= t]
    try:
        sub = group_from_rotations(keep, tol=1e-6)
    except SymmetryError:  # pragma: no cover - a subset of a finite group generates a finite group
        return None
    rest = sub.elements[np.abs(sub.elements - np.eye(3)).reshape(len(sub.elements), 9).max(axis=1) > 1e-9]
    if len(rest) == 0:
        return sub
    gap = np.abs(rest[:, None] - els[None]).reshape(len(rest), len(els), 9).max(axis=2)
    match = gap.argmin(axis=1)
    if (gap[np.arange(len(rest)), match] > 1e-6).any() or (dev[match] > t).any():
        return None
    return sub


def sweep_text(steps: list[dict]) -> str:
    """The sweep as lines: ``"  1e-05 .. 0.000312 x diameter (0.00081 .. 0.025 mm): D32; breaks at ..."``."""
    lines = ["group vs tolerance (fractions of the diameter; mm):"]
    for s in steps:
        g = s["group"]
        line = f"  {s['from_fraction']:.3g} .. {s['to_fraction']:.3g} ({s['from_mm']:.4g} .. {s['to_mm']:.4g} mm): {g['type']} (order {g['order']})"
        if s["broken"]:
            b = s["broken"][0]
            line += f"; below {s['from_mm']:.4g} mm it breaks: {b['turn']} deviates by {b['deviation_mm']:.4g} mm"
            if len(s["broken"]) > 1:
                line += f" (and {len(s['broken']) - 1} more listed in --json)"
        lines.append(line)
    return "\n".join(lines)
