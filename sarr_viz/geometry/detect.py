"""Symmetry detection: estimate kappa of a mesh per object axis.

For each axis (x, y, z) the mesh is turned by ``2 pi k / n`` (n = 2 .. ``max_fold``) and by
a few irregular angles (the continuous test); a turn is a symmetry when the Hausdorff
distance between the turned and the original mesh is below the tolerance:

* ``rule="strict"`` (default): vertex-to-surface distance (turned vertices to the nearest
  point of the original triangles, both turn directions), tolerance ``0.2 %`` of the
  diameter; faceted continuous surfaces pass, a detail of a millimetre does not.
* ``rule="bop"``: BOP's rule (SPEC §6): vertex-to-vertex Hausdorff distance below
  ``max(15 mm, 0.1 x diameter)``.

An axis has kappa ``n`` when *every* turn ``2 pi k / n`` passes (so near-misses such as 24
turns on a 23-tooth rim do not count) and ``inf`` when the irregular turns pass.  The test
runs about the mesh origin and about the surface centroid (which every symmetry fixes):
a mesh that is symmetric only about its centroid is reported as off-centre, with the
offset to put in BOP's ``models_info.json``.

Distances come from scipy's cKDTree (nearest vertex, nearest triangle centres) and
trimesh's vectorised point-triangle distance: no Python loop over vertices.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, Literal, Sequence

import numpy as np

from ..errors import InputError
from ..symmetry import ALL_CLASSES, SymLike, format_kappa, kappa_to_json, resolve, symmetry_group
from ..symmetry import axis_rotation as _axis_rotation
from .mesh import load_mesh, mesh_diameter, surface_centroid

__all__ = [
    "SymmetryDetection",
    "detect_symmetry",
    "bop_tolerance",
    "strict_tolerance",
    "classes_for_kappa",
    "mesh_fit",
    "Rule",
]

Rule = Literal["strict", "bop"]
Metric = Literal["surface", "vertex"]
AXES = "xyz"
STRICT_FRACTION = 0.002
# Irregular turns (degrees) for the continuous test: none is a multiple of 360/n for any
# n below ~49, so a discrete symmetry of order <= 36 fails at least one of them.
CONTINUOUS_TEST_DEG = (7.3, -13.1, 29.9, -51.7, 97.3, -143.9, 211.3, -277.7)
_SCREEN_POINTS = 1500
_EXACT_POINTS = 20000  # up to this many vertices every distance is refined exactly


def bop_tolerance(diameter_mm: float) -> float:
    """BOP's symmetry tolerance ``max(15 mm, 0.1 x diameter)``."""
    return max(15.0, 0.1 * float(diameter_mm))


def strict_tolerance(diameter_mm: float) -> float:
    """The strict tolerance: 0.2 % of the diameter (0.2 mm for a 100 mm object)."""
    return STRICT_FRACTION * float(diameter_mm)


def classes_for_kappa(kappa: Sequence[float]) -> list[str]:
    """Shipped class names with exactly this kappa (T-LESS, then ITODD, then primitives)."""
    key = tuple(float(k) for k in kappa)
    return [c.name for c in ALL_CLASSES.values() if tuple(c.kappa) == key]


class _Surface:
    """Distances from points to a mesh's vertex set or surface (vectorised)."""

    def __init__(self, mesh: Any, centre: np.ndarray) -> None:
        from scipy.spatial import cKDTree

        self.vertices = np.asarray(mesh.vertices, dtype=np.float64) - centre
        self.faces = np.asarray(mesh.faces, dtype=np.int64)
        self.triangles = self.vertices[self.faces]
        self.vtree = cKDTree(self.vertices)
        self.ctree = cKDTree(self.triangles.mean(axis=1))
        V = len(self.vertices)
        self.all = np.arange(V)
        if V > _SCREEN_POINTS:
            self.screen = np.unique(np.linspace(0, V - 1, _SCREEN_POINTS).astype(np.int64))
        else:
            self.screen = self.all
        self.exact = V <= _EXACT_POINTS

    def distance(self, R: np.ndarray, idx: np.ndarray, metric: Metric, tol: float) -> float:
        """Max over ``vertices[idx] @ R.T`` of the distance to the original mesh (mm).

        ``surface``: exact point-triangle distances where the nearest vertex is farther
        than ``tol`` (for meshes up to 20,000 vertices: farther than 1e-9, so the figures
        are exact); elsewhere the nearest-vertex distance, an upper bound.  The 64 points
        farthest from any vertex are refined first: if one of them is off the surface by
        more than ``tol`` the turn fails at once and that distance is returned.
        """
        P = self.vertices[idx] @ R.T
        d, _ = self.vtree.query(P)
        if metric == "vertex":
            return float(d.max(initial=0.0))
        floor = 1e-9 if self.exact else tol
        need = np.flatnonzero(d > floor)
        if len(need) == 0:
            return float(d.max(initial=0.0))
        need = need[np.argsort(-d[need], kind="stable")]
        head, rest = need[:64], need[64:]
        d[head] = self._to_surface(P[head])
        worst_head = float(d[head].max())
        if worst_head > tol:
            return worst_head
        if len(rest):
            d[rest] = self._to_surface(P[rest])
        return float(d.max(initial=0.0))

    def _to_surface(self, P: np.ndarray, k: int = 8) -> np.ndarray:
        from trimesh.triangles import closest_point

        k = min(k, len(self.triangles))
        out = np.empty(len(P))
        for s in range(0, len(P), 20000):
            Q = P[s : s + 20000]
            _, tri = self.ctree.query(Q, k=k)
            tri = tri.reshape(len(Q), k)
            pts = np.repeat(Q, k, axis=0)
            cp = closest_point(self.triangles[tri.ravel()], pts)
            out[s : s + 20000] = np.linalg.norm(cp - pts, axis=1).reshape(len(Q), k).min(axis=1)
        return out


@dataclass
class SymmetryDetection:
    """What :func:`detect_symmetry` found.

    Attributes:
        kappa: detected kappa about the symmetry centre (``math.inf`` for continuous).
        kappa_at_origin: kappa about the mesh's own origin.
        classes: shipped classes with this kappa; ``class_name`` the first or None.
        off_centre: the mesh is more symmetric about its centroid than about its origin.
        centre_mm: the centre the kappa refers to (origin or centroid), model frame.
        rule, metric, tolerance_mm, diameter_mm: how distances were judged.
        candidates: per axis and candidate turn: ``axis``, ``fold`` (int or ``"inf"``),
            ``angle_deg``, ``distance_mm`` (Hausdorff of one turn), ``group_distance_mm``
            (worst over all turns of that order, where checked), ``symmetric``.
        problem: None when the whole group ``G(kappa)`` maps the mesh onto itself, else why
            not (per-axis turns accepted by a loose tolerance that do not combine).
        path: the mesh file, if loaded from one.
    """

    kappa: tuple[float, float, float]
    kappa_at_origin: tuple[float, float, float]
    classes: list[str]
    off_centre: bool
    centre_mm: np.ndarray
    centroid_mm: np.ndarray
    rule: str
    metric: str
    tolerance_mm: float
    diameter_mm: float
    candidates: list[dict] = field(default_factory=list)
    problem: str | None = None
    n_vertices: int = 0
    n_faces: int = 0
    path: str | None = None
    seconds: float = 0.0

    @property
    def class_name(self) -> str | None:
        return self.classes[0] if self.classes else None

    @property
    def kappa_str(self) -> str:
        return format_kappa(self.kappa)

    def to_dict(self) -> dict:
        """JSON record: ``kappa`` (ints, ``"inf"``), ``class`` (or null) and the details."""
        return {
            "mesh": self.path,
            "kappa": kappa_to_json(self.kappa),
            "class": self.class_name,
            "classes": list(self.classes),
            "kappa_at_origin": kappa_to_json(self.kappa_at_origin),
            "off_centre": bool(self.off_centre),
            "centre_mm": [round(float(v), 6) for v in self.centre_mm],
            "centroid_mm": [round(float(v), 6) for v in self.centroid_mm],
            "rule": self.rule,
            "metric": self.metric,
            "tolerance_mm": round(float(self.tolerance_mm), 6),
            "diameter_mm": round(float(self.diameter_mm), 6),
            "vertices": int(self.n_vertices),
            "faces": int(self.n_faces),
            "consistent": self.problem is None,
            "problem": self.problem,
            "candidates": self.candidates,
            "seconds": round(self.seconds, 3),
        }

    def summary(self) -> str:
        """Human-readable report: kappa, matching class, distance per candidate."""
        lines = [
            f"mesh: {self.path or '<mesh>'} ({self.n_vertices} vertices, {self.n_faces} faces, diameter {self.diameter_mm:.3f} mm)",
            f"rule: {self.rule} ({self.metric} Hausdorff distance < {self.tolerance_mm:.4g} mm)",
            f"kappa: {self.kappa_str}" + (f"  class: {', '.join(self.classes)}" if self.classes else "  class: none shipped"),
        ]
        if self.off_centre:
            c = ", ".join(f"{v:.3f}" for v in self.centre_mm)
            lines.append(
                f"off-centre: symmetric about its centroid ({c}) mm, not about its origin "
                f"(kappa there: {format_kappa(self.kappa_at_origin)}); re-centre it (load_mesh(center=True)) or "
                f"use the offset in models_info.json"
            )
        if self.problem:
            lines.append(f"warning: {self.problem}")
        lines.append("")
        lines.append("distance per candidate turn (mm; * = symmetric: every turn of that order passes):")
        for ax in AXES:
            cells = []
            for c in self.candidates:
                if c["axis"] != ax:
                    continue
                d = c["distance_mm"] if c["group_distance_mm"] is None or not c["symmetric"] else c["group_distance_mm"]
                if c["group_distance_mm"] is not None and not c["symmetric"]:
                    d = c["group_distance_mm"]
                cells.append(f"{c['fold']}:{d:.3g}{'*' if c['symmetric'] else ''}")
            lines.append(f"  {ax}: " + "  ".join(cells))
        return "\n".join(lines)


def _axis_kappa(
    surf: _Surface, axis: int, metric: Metric, tol: float, max_fold: int
) -> tuple[float, list[dict]]:
    cache: dict[Fraction, float] = {}

    def dist(frac: Fraction, idx: np.ndarray, full: bool) -> float:
        key = frac % 1
        if full and key in cache:
            return cache[key]
        R = _axis_rotation(axis, 2 * math.pi * float(key))
        d = surf.distance(R, idx, metric, tol)
        if full:
            cache[key] = d
        return d

    rows: list[dict] = []
    # Continuous test first: screening subset, then all vertices.
    cont = []
    for deg in CONTINUOUS_TEST_DEG:
        R = _axis_rotation(axis, math.radians(deg))
        d = surf.distance(R, surf.screen, metric, tol)
        cont.append(d)
        if d > tol:
            break
    continuous = max(cont) <= tol
    if continuous and len(surf.screen) < len(surf.all):
        # All vertices, three of the angles: a small detail fails any irregular turn (the
        # subset above already ruled out discrete orders with all eight).
        cont = []
        for deg in CONTINUOUS_TEST_DEG[:3]:
            d = surf.distance(_axis_rotation(axis, math.radians(deg)), surf.all, metric, tol)
            cont.append(d)
            if d > tol:
                break
        continuous = max(cont) <= tol
    rows.append(
        {
            "axis": AXES[axis],
            "fold": "inf",
            "angle_deg": float(CONTINUOUS_TEST_DEG[len(cont) - 1]),
            "distance_mm": round(max(cont), 6),
            "group_distance_mm": None,
            "symmetric": bool(continuous),
        }
    )
    if continuous:  # every turn is a symmetry: the n-fold candidates add nothing
        return math.inf, rows
    by_n: dict[int, dict] = {}
    for n in range(2, max_fold + 1):
        f1 = Fraction(1, n)
        d_screen = max(dist(f1, surf.screen, False), dist(-f1, surf.screen, False))
        by_n[n] = {"axis": AXES[axis], "fold": n, "angle_deg": 360.0 / n, "distance_mm": round(d_screen, 6), "group_distance_mm": None, "symmetric": False}

    def group_worst(n: int, idx: np.ndarray, full: bool) -> float:
        worst = 0.0
        for k in range(1, n):
            worst = max(worst, dist(Fraction(k, n), idx, full))
            if worst > tol:
                break
        return worst

    # The largest n whose every turn passes is the order (its divisors pass with it), so
    # test the candidates from the top and stop at the first full pass.
    best = 1
    for n in sorted((n for n, r in by_n.items() if r["distance_mm"] <= tol), reverse=True):
        if best % n == 0:
            break
        worst = group_worst(n, surf.screen, False)
        if worst <= tol and len(surf.screen) < len(surf.all):
            worst = group_worst(n, surf.all, True)
        by_n[n]["group_distance_mm"] = round(worst, 6)
        if worst <= tol:
            best = n
            by_n[n]["distance_mm"] = round(max(dist(Fraction(1, n), surf.all, True), dist(Fraction(-1, n), surf.all, True)), 6)
            break
    for n, r in by_n.items():
        r["symmetric"] = best % n == 0
        rows.append(r)
    return float(best), rows


def _kappa_about(mesh: Any, centre: np.ndarray, metric: Metric, tol: float, max_fold: int) -> tuple[tuple[float, float, float], list[dict], str | None]:
    surf = _Surface(mesh, centre)
    kappa = []
    rows: list[dict] = []
    for axis in range(3):
        k, r = _axis_kappa(surf, axis, metric, tol, max_fold)
        kappa.append(k)
        rows.extend(r)
    kap = (kappa[0], kappa[1], kappa[2])
    return kap, rows, _group_problem(surf, kap, metric, tol)


def _group_problem(surf: _Surface, kappa: tuple[float, float, float], metric: Metric, tol: float) -> str | None:
    """Check the whole group ``G(kappa)``, not just each axis: products of per-axis turns
    must be symmetries too.  A loose tolerance can accept axis turns whose products are not."""
    G = symmetry_group(kappa)
    if G.is_so3:
        if all(math.isinf(k) for k in kappa):
            return None
        return (f"the per-axis symmetries {format_kappa(kappa)} generate a group dense in SO(3), which the mesh "
                f"does not have: the tolerance ({tol:.3g} mm) is too loose for this mesh")
    els = [g for g in (G.elements if G.is_finite else G.sample(8)) if float(np.abs(g - np.eye(3)).max()) > 1e-9]
    worst, bad = 0.0, None
    for idx in (surf.screen, surf.all):  # the subset first: a failing product fails fast
        for g in els:
            d = surf.distance(g, idx, metric, tol)
            if d > worst:
                worst, bad = d, g
            if worst > tol:
                break
        if worst > tol or len(surf.screen) == len(surf.all):
            break
    if worst > tol:
        from ..symmetry import rotation_angle

        return (f"the per-axis symmetries {format_kappa(kappa)} combine into a turn of "
                f"{math.degrees(float(rotation_angle(bad))):.4g} deg that is {worst:.3g} mm off: the tolerance "
                f"({tol:.3g} mm) is too loose for this mesh")
    return None


def _group_size(kappa: Sequence[float]) -> float:
    G = symmetry_group(tuple(kappa))
    if G.is_so3:
        return math.inf * 2
    if G.continuous_axis is not None:
        return math.inf if len(G.elements) == 1 else math.inf  # ordered below by finite part
    return float(len(G.elements))


def _more_symmetric(a: Sequence[float], b: Sequence[float]) -> bool:
    """Whether kappa ``a`` describes strictly more symmetry than ``b`` (entrywise >=, one >)."""
    return all(x >= y for x, y in zip(a, b)) and any(x > y for x, y in zip(a, b))


def detect_symmetry(
    mesh: Any,
    rule: Rule = "strict",
    tol_mm: float | None = None,
    max_fold: int = 36,
    metric: Metric | None = None,
    centre: Literal["auto", "origin", "centroid"] = "auto",
) -> SymmetryDetection:
    """Estimate the kappa of a mesh (mm) about its own axes.

    Args:
        mesh: a ``trimesh.Trimesh`` or a path to a mesh file.
        rule: ``"strict"`` (0.2 % of the diameter, vertex-to-surface) or ``"bop"``
            (``max(15 mm, 0.1 x diameter)``, vertex-to-vertex, SPEC §6).
        tol_mm: explicit tolerance in mm (overrides the rule's).
        max_fold: largest n tested per axis (at least 36 is sensible).
        metric: override the distance (``"surface"`` or ``"vertex"``).
        centre: ``"auto"`` tests about the origin and about the surface centroid and
            reports off-centre symmetry; ``"origin"``/``"centroid"`` test one only.

    Returns:
        :class:`SymmetryDetection`.

    Raises:
        InputError: bad tolerance or max_fold, or an unreadable mesh file.
    """
    t0 = time.perf_counter()
    path = None
    if isinstance(mesh, (str, os.PathLike)):
        path = str(mesh)
        mesh = load_mesh(mesh)
    if rule not in ("strict", "bop"):
        raise InputError(f"unknown detection rule {rule!r}; choose strict or bop")
    if max_fold < 2:
        raise InputError(f"max_fold must be >= 2, got {max_fold}")
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    diameter = mesh_diameter(vertices)
    if diameter <= 0:
        raise InputError(f"{path or 'mesh'}: all vertices coincide (diameter 0)")
    if tol_mm is not None:
        if not (np.isfinite(tol_mm) and tol_mm > 0):
            raise InputError(f"tolerance must be a positive number of mm, got {tol_mm}")
        tol = float(tol_mm)
    else:
        tol = bop_tolerance(diameter) if rule == "bop" else strict_tolerance(diameter)
    met: Metric = metric or ("vertex" if rule == "bop" else "surface")
    centroid = surface_centroid(mesh)
    origin = np.zeros(3)
    same = float(np.linalg.norm(centroid)) <= 1e-6 * diameter
    if centre == "centroid":
        k_c, rows, problem = _kappa_about(mesh, centroid, met, tol, max_fold)
        k_o, c_used, off = k_c, centroid, False
    else:
        k_o, rows_o, prob_o = _kappa_about(mesh, origin, met, tol, max_fold)
        k_c, rows, c_used, off, problem = k_o, rows_o, origin, False, prob_o
        if centre == "auto" and not same:
            k_cent, rows_c, prob_c = _kappa_about(mesh, centroid, met, tol, max_fold)
            if _more_symmetric(k_cent, k_o):
                k_c, rows, c_used, off, problem = k_cent, rows_c, centroid, True, prob_c
    return SymmetryDetection(
        kappa=k_c,
        kappa_at_origin=k_o,
        classes=classes_for_kappa(k_c),
        off_centre=off,
        centre_mm=np.asarray(c_used, dtype=np.float64),
        centroid_mm=centroid,
        rule=rule if tol_mm is None else f"{rule} (tolerance set)",
        metric=met,
        tolerance_mm=tol,
        diameter_mm=diameter,
        candidates=rows,
        problem=problem,
        n_vertices=len(vertices),
        n_faces=len(mesh.faces),
        path=path,
        seconds=time.perf_counter() - t0,
    )


def mesh_fit(mesh: Any, sym: SymLike, R: np.ndarray, C: np.ndarray | None = None, tol_mm: float | None = None) -> dict:
    """Whether a kappa fits a mesh, judged by the geometry (``check --mesh``).

    * P1 (mesh): the canonic pose ``C(R)`` must look like ``R``: the mesh turned by
      ``R^T C(R)`` (in the object frame) must stay within ``tol_mm`` of itself.
    * P2 (mesh): every axis-turn symmetry the mesh really has (detected, strict rule) must
      leave SARR unchanged: otherwise two poses look identical but get different SARR.

    Args:
        mesh: ``trimesh.Trimesh`` or path.
        sym: the class / kappa being tested.
        R: ``(N, 3, 3)`` grid rotations; C: their canonic rotations (computed if None).
        tol_mm: distance tolerance (default: the strict detection tolerance).

    Returns:
        dict with ``kappa_mesh``, ``tolerance_mm``, ``p1_max_mm``, ``p1_bad_poses``,
        ``p2_violations``, ``p2_bad_poses``, ``fits``, ``why`` and per-pose ``p1_mm`` ((N,) array).
    """
    import warnings

    from .. import sarr

    if isinstance(mesh, (str, os.PathLike)):
        mesh = load_mesh(mesh)
    cls = resolve(sym)
    det = detect_symmetry(mesh, rule="strict", tol_mm=tol_mm, centre="auto")
    tol = det.tolerance_mm
    surf = _Surface(mesh, det.centre_mm)
    R = np.asarray(R, dtype=np.float64)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        if C is None:
            C = sarr.canonicalize(R, cls)
        Q = np.einsum("nji,njk->nik", R, C)  # object-frame turn from R to C(R)
        # Few distinct turns (group elements for a fitting kappa): evaluate each once.
        keys = np.round(Q.reshape(len(Q), 9), 4)
        uniq, inv = np.unique(keys, axis=0, return_inverse=True)
        inv = inv.reshape(-1)
        d_u = np.zeros(len(uniq))
        for u in range(len(uniq)):
            Qu = Q[np.flatnonzero(inv == u)[0]]
            d_u[u] = surf.distance(Qu, surf.all, "surface", tol)
        p1_mm = d_u[inv]
        # P2 (mesh): the mesh's own symmetries.
        G = symmetry_group(det.kappa)
        els = G.sample(12) if not G.is_finite else G.elements
        S = sarr.forward(R, cls)
        p2_bad = np.zeros(len(R), dtype=bool)
        viol = 0
        for g in els:
            if float(np.abs(g - np.eye(3)).max()) < 1e-9:
                continue
            d = np.abs(sarr.forward(R @ g, cls) - S).reshape(len(R), 6).max(axis=1)
            bad = d > 1e-6
            viol += int(bad.sum())
            p2_bad |= bad
    why = []
    if (p1_mm > tol).any():
        why.append(f"kappa {cls.kappa_str} claims turns the mesh does not have (worst {p1_mm.max():.3g} mm off)")
    if viol:
        why.append(f"the mesh has symmetries (kappa {det.kappa_str}) that kappa {cls.kappa_str} does not fold")
    return {
        "kappa_mesh": kappa_to_json(det.kappa),
        "tolerance_mm": round(tol, 6),
        "p1_max_mm": round(float(p1_mm.max(initial=0.0)), 6),
        "p1_bad_poses": int((p1_mm > tol).sum()),
        "p2_violations": viol,
        "p2_bad_poses": int(p2_bad.sum()),
        "fits": not why,
        "why": "; ".join(why) if why else None,
        "p1_mm": p1_mm,
    }
