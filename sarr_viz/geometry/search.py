"""The search for a mesh's whole rotation group (SPEC §9): candidates in, one group out.

Order of work:

1. The model's own x, y, z axes (what kappa describes; their table goes into the report).
2. Candidates from the geometry (:mod:`.candidates`): principal axes and convex-hull
   vertices, edge midpoints and face centres, restricted by the second-moment tensor (three
   distinct moments: only the principal axes, 2-fold; one distinct moment: its axis, and
   2-fold axes perpendicular to it; a round tensor: every candidate).
3. Each accepted turn is closed with the group found so far (:mod:`.groupfit`); the new
   elements are checked against the mesh before the group grows, so a loose tolerance that
   accepts turns which do not combine is reported instead of producing a wrong group.
   After each growth the group's own axes (for a higher fold), cross products and bisectors
   of its axes, and for one main axis the directions perpendicular to it are tried first.
4. Candidates that a group element maps onto an axis already tested are skipped, and so
   is everything a larger group could not add (nothing beyond ``O``, ``I`` and ``SO3``; for
   ``C_n``/``D_n`` with ``n >= 6`` only the main axis and perpendicular ones).  Once accepted
   turns fail to combine, the tolerance is too loose for this mesh: the search stops there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import SymmetryError
from ..groups import RotationGroup, named_group
from .candidates import (
    AxisCandidate,
    circle_directions,
    cluster_axes,
    hemisphere_directions,
    hull_candidates,
    inertia_shape,
    pair_candidates,
    scan_axes,
    unit,
)
from .folds import AxisFold, axis_fold, fit_axis
from .groupfit import closure_tolerance, group_from_turns, new_elements, rotation_text, snap_to_axes
from .surface import MeshSurface, Metric

__all__ = ["GroupSearch", "SearchResult", "MAX_TESTED_AXES"]

MAX_TESTED_AXES = 300  # candidate axes tested beyond x, y, z
_NEAR = 0.3  # rad: how far a candidate may be from where the moments say an axis can be
_SCAN_DIRS = 1500  # directions of the pose-free axis scan (one per axis: ~3.7 deg apart)
_SCAN_CIRCLE = 720  # directions of the scan perpendicular to a main axis (0.25 deg apart)
_SCAN_POINTS = 64  # vertices turned per scanned direction
_SCAN_TOP = 8  # minima kept per scanned turn
_AXES = "xyz"


@dataclass
class SearchResult:
    """What :class:`GroupSearch` found (about the centre it was given)."""

    group: RotationGroup
    accepted: list[AxisFold]
    rows: list[dict]
    problem: str | None
    tested: int
    inertia: str
    exhausted: bool = False
    notes: list[str] = field(default_factory=list)


class GroupSearch:
    """One search; :meth:`run` returns a :class:`SearchResult`.

    Args:
        surf: the mesh about its symmetry centre.
        metric, tol: how a turn is judged (mm).
        max_fold: largest n-fold turn tested per axis.
        moment_tol: relative tolerance for equal second moments.
        scans: fitted axes of earlier pose-free scans of the same surface and metric, by the
            moments' shape and turn angle (they do not depend on the tolerance): filled and
            reused, so searches of one mesh at several tolerances scan it once (None: no reuse).
        seed: the generating turns of the group found at a tighter tolerance (for a loose one
            such as BOP's 15 mm floor): tested first, each for the highest fold (a multiple of
            its own) or a continuous turn, before the model's axes and any other candidate.
            A loose tolerance passes turns about many axes near the true ones, and the first
            accepted decides which group the search grows; the seed's axes come from the
            geometry alone, so the answer does not depend on the pose (None: no seed).
        prescan: the fitted axes of that tighter search's pose-free scan (its ``scan``), used
            instead of scanning again (None: scan).
    """

    def __init__(self, surf: MeshSurface, metric: Metric, tol: float, max_fold: int, moment_tol: float,
                 scans: dict | None = None, seed: list[AxisFold] | None = None,
                 prescan: list[AxisCandidate] | None = None) -> None:
        self.surf, self.metric, self.tol, self.max_fold = surf, metric, tol, max_fold
        self.scans = scans
        self.seed = list(seed or [])
        self.prescan = prescan
        self.group: RotationGroup = named_group("C1")
        self.accepted: list[AxisFold] = []
        self.exact: list[tuple[np.ndarray, float]] = []
        self.tested: list[np.ndarray] = []
        self.rows: list[dict] = []
        self.problem: str | None = None
        self.perp_done = False
        self.n_tested = 0
        self.parallel = min(0.05, 0.25 * math.pi / max_fold)
        self.cluster = max(1e-5, tol / (2 * max(surf.radius, 1e-12)))
        self.tau = closure_tolerance(max_fold)
        self.shape = inertia_shape(surf.triangles, moment_tol)
        self._hull: list[AxisCandidate] | None = None
        self.scan: list[AxisCandidate] = []  # axes from the pose-free scan (:meth:`_scanned`)
        self._axes_of: tuple[RotationGroup, list[tuple[np.ndarray, float]]] | None = None  # see :meth:`_group_axes`

    # -- the run ---------------------------------------------------------------------------
    def run(self) -> SearchResult:
        self._coordinate_axes()
        self._seeded()
        exhausted = False if self._maximal() else self._drain(self._initial_candidates())
        self._final_check()
        return SearchResult(self.group, self.accepted, self.rows, self.problem, self.n_tested, self.shape.kind, exhausted)

    def _coordinate_axes(self) -> None:
        for i, name in enumerate(_AXES):
            e = np.eye(3)[i]
            r = axis_fold(self.surf, e, self.metric, self.tol, self.max_fold, source=name, rows=True)
            self.rows.extend({"axis": name, **row} for row in r.rows)
            self.tested.append(e)
            if r.fold > 1:
                self.exact.append((e, r.fold))
        if self.seed:  # the seed's axes first; the model's axes then join as candidates (:meth:`_seeded`)
            return
        for i in range(3):  # consider after all three are known, so snapping sees every exact axis
            fold = next((f for e, f in self.exact if e[i] == 1.0), 1.0)
            if fold > 1:
                self._consider(AxisFold(np.eye(3)[i], fold, 0.0, _AXES[i]))
        # Record the real distances of the accepted coordinate turns.
        for a in self.accepted:
            a.distance_mm = max((r["distance_mm"] for r in self.rows if r["axis"] == a.source and r["symmetric"]), default=0.0)

    def _seeded(self) -> None:
        """The seed's axes, each tested at this tolerance for a continuous turn or a multiple of
        its own fold, considered highest fold first (then smallest distance: an order the pose
        does not change); a higher fold that does not combine with the group so far falls back
        to the seed's own, which does.  Then the model's axes that passed a turn, where the
        group so far leaves room for them."""
        if not self.seed:
            return
        found = []
        for s in self.seed:
            multiple = 1 if math.isinf(s.fold) else int(s.fold)
            r = axis_fold(self.surf, s.axis, self.metric, self.tol, self.max_fold, source=s.source + " (seed)",
                          multiple_of=multiple)
            found.append((r if r.fold > 1 else AxisFold(r.axis, s.fold, s.distance_mm, r.source), s))
            self.tested.append(unit(s.axis))
        for r, s in sorted(found, key=lambda p: (-p[0].fold, p[0].distance_mm)):
            before = self.problem
            if not self._consider(r) and r.fold != s.fold:
                self.problem = before
                self._consider(AxisFold(r.axis, s.fold, s.distance_mm, r.source))
        for e, fold in self.exact:
            u = unit(e)
            if not self._maximal() and self._could_extend(u):
                self._consider(AxisFold(u, fold, 0.0, _AXES[int(np.argmax(np.abs(u)))]))

    def _initial_candidates(self) -> list[AxisCandidate]:
        shape, V = self.shape, self.shape.vectors
        cands = [AxisCandidate(V[:, k], "principal axis", 2.0) for k in (2, 1, 0)]
        if shape.kind == "distinct":
            cands += [c for c in self._hull_candidates() if float(np.max(np.abs(V.T @ c.axis))) > math.cos(_NEAR)]
        elif shape.kind == "axial":
            assert shape.unique_axis is not None
            e = shape.unique_axis
            cands = [AxisCandidate(e, "principal axis", 3.0)] + cands
            cands += [c for c in self._hull_candidates() if abs(float(np.dot(c.axis, e))) > math.cos(_NEAR)]
            cands += self._scanned(circle_directions(e, _SCAN_CIRCLE), (math.pi,))
            cands += self._perpendicular(e, project=False)  # e is only as good as the moments
        else:
            cands += self._scanned(hemisphere_directions(_SCAN_DIRS), (math.pi, 2 * math.pi / 3))
            cands += self._hull_candidates()
        return cluster_axes(cands, self.cluster, keep=list(np.eye(3)))

    def _scanned(self, dirs: np.ndarray, angles: tuple[float, ...]) -> list[AxisCandidate]:
        """Axes from a scan of every direction in ``dirs`` (:func:`scan_axes`), each fitted to the
        mesh: candidates that do not depend on the pose (the hull's and the moments' features
        can miss a curved object's axes)."""
        if self.prescan is not None:
            self.scan = list(self.prescan)
            return self.scan
        screen = self.surf.screen
        pts = self.surf.vertices[screen[:: max(1, len(screen) // _SCAN_POINTS)]]
        stree, cap = self.surf.stree, 0.1 * max(self.surf.radius, 1e-12)

        def nearest(Q: np.ndarray) -> np.ndarray:  # capped: far points cost a tree search and say nothing
            return np.minimum(stree.query(Q, distance_upper_bound=cap)[0], cap)

        out = []
        for angle in angles:
            key = (self.shape.kind, len(dirs), round(angle, 12))
            if self.scans is not None and key in self.scans:
                out += self.scans[key]
                continue
            found = scan_axes(pts, nearest, dirs, angle, _SCAN_TOP, "axis scan")
            fitted = [AxisCandidate(fit_axis(self.surf, c.axis, angle, self.metric), c.source, 2.0 + c.weight) for c in found]
            if self.scans is not None:
                self.scans[key] = fitted
            out += fitted
        self.scan = out
        return out

    def _drain(self, queue: list[AxisCandidate]) -> bool:
        """Test candidates in order (derived ones jump the queue); True if the budget ran out."""
        while queue:
            if self._maximal():
                return False
            if self.n_tested >= MAX_TESTED_AXES:
                return True
            c = queue.pop(0)
            u = unit(c.axis)
            if not self._could_extend(u) or self._seen(u):
                continue
            max_fold, continuous, multiple = self._fold_options(u)
            r = axis_fold(self.surf, u, self.metric, self.tol, max_fold, source=c.source, continuous=continuous,
                          multiple_of=multiple, refine=True)
            self.n_tested += 1
            self.tested.append(u)
            if self.group.axis is not None and abs(float(np.dot(u, self.group.axis))) < math.sin(self.parallel):
                self.perp_done = self.perp_done or continuous
            if self._consider(r):
                queue[:0] = self._derived()
        return False

    # -- pruning ---------------------------------------------------------------------------
    def _maximal(self) -> bool:
        """Nothing can be added: ``O``, ``I``, ``SO3``, a continuous group already probed, or the
        tolerance shown to be too loose (turns it accepts do not combine: the search stops at a
        group the mesh does have, and the report says so)."""
        g = self.group
        return g.is_so3 or g.kind in ("O", "I") or (g.axis is not None and self.perp_done) or self.problem is not None

    def _could_extend(self, u: np.ndarray) -> bool:
        g, shape = self.group, self.shape
        sin_near, cos_near = math.sin(_NEAR), math.cos(_NEAR)
        if shape.kind == "distinct" and float(np.max(np.abs(shape.vectors.T @ u))) < cos_near:
            return False
        if shape.kind == "axial":
            assert shape.unique_axis is not None
            along = abs(float(np.dot(u, shape.unique_axis)))
            if sin_near < along < cos_near:
                return False
        if g.axis is not None:
            return abs(float(np.dot(u, g.axis))) < math.sin(self.parallel)
        if g.kind in ("C", "D") and g.n is not None and (g.n >= 6 or (g.n >= 3 and shape.kind != "round")):
            along = abs(float(np.dot(u, g.main_axis)))
            return along > math.cos(self.parallel) or along < math.sin(self.parallel)
        return True

    def _seen(self, u: np.ndarray) -> bool:
        """Whether a group element maps an axis already tested onto ``u`` (within the cluster
        angle: a tested axis a little off a true one says nothing about the true one)."""
        if not self.tested:
            return False
        T = np.asarray(self.tested)
        cos = math.cos(self.cluster)
        g = self.group
        if g.axis is not None or g.is_so3:  # continuous: the candidates left are probed once (perp_done)
            return bool(np.max(np.abs(T @ u)) > cos)
        orbit = np.einsum("gij,tj->gti", g.elements, T).reshape(-1, 3)
        return bool(np.max(np.abs(orbit @ u)) > cos)

    def _fold_options(self, u: np.ndarray) -> tuple[int, bool, int]:
        """``(max_fold, continuous test, only multiples of)`` for a candidate axis."""
        shape = self.shape
        if shape.kind == "distinct":
            return 2, False, 1
        if shape.kind == "axial":
            assert shape.unique_axis is not None
            if abs(float(np.dot(u, shape.unique_axis))) < math.sin(_NEAR):
                return 2, self.group.axis is not None, 1
        if self.group.axis is not None:
            return 2, True, 1
        for a, f in self._group_axes():
            if abs(float(np.dot(a, u))) > math.cos(self.parallel):
                return self.max_fold, True, int(f)
        return self.max_fold, True, 1

    def _group_axes(self) -> list[tuple[np.ndarray, float]]:
        """``self.group.rotation_axes()``, worked out once per group (every candidate asks; a
        finite group's axes cost a rotation-vector per element).

        Returns:
            ``(axis, fold)`` pairs, highest fold first.
        """
        if self._axes_of is None or self._axes_of[0] is not self.group:
            self._axes_of = (self.group, self.group.rotation_axes())
        return self._axes_of[1]

    # -- growing the group -----------------------------------------------------------------
    def _consider(self, r: AxisFold) -> bool:
        """Add the turns of ``r`` to the group if they combine into a group the mesh has."""
        if r.fold <= 1 or self._already_has(r):
            return False
        turns = [(a.axis, a.fold) for a in self.accepted] + [(r.axis, r.fold)]
        try:
            new = group_from_turns(turns, self.tau, self.parallel)
        except SymmetryError:
            self._note(f"the {_fold_text(r.fold)}-fold turns about {_vec(r.axis)} do not combine with {self.group.type_name} "
                       f"into a finite group: the tolerance ({self.tol:.3g} mm) is too loose for this mesh")
            return False
        new = snap_to_axes(new, self.exact, self.parallel)
        extra = new_elements(new, self.group, n_continuous=2 if new.is_so3 else 8)
        if len(extra) == 0:
            return False
        worst, bad = self._verify(extra, full=False)
        if worst > self.tol:
            assert bad is not None
            self._note(f"the accepted turns combine into {rotation_text(bad)} that is {worst:.3g} mm off: the tolerance "
                       f"({self.tol:.3g} mm) is too loose for this mesh")
            return False
        self.group = new
        self.accepted.append(r)
        return True

    def _already_has(self, r: AxisFold) -> bool:
        for a, f in self._group_axes():
            if abs(float(np.dot(a, r.axis))) > math.cos(self.parallel):
                return math.isinf(f) or (not math.isinf(r.fold) and int(f) % int(r.fold) == 0)
        if self.group.is_so3:
            return True
        return False

    def _verify(self, elements: np.ndarray, full: bool) -> tuple[float, np.ndarray | None]:
        """Worst distance over ``elements`` (screen set; all vertices with ``full``), stopping at a failure."""
        worst, bad = 0.0, None
        for g in elements:
            d = self.surf.distance(g, self.surf.tiny, self.metric, self.tol, quick=True)
            if d <= self.tol:
                d = self.surf.distance(g, self.surf.all if full else self.surf.screen, self.metric, self.tol)
            if d > worst:
                worst, bad = d, g
            if worst > self.tol:
                break
        return worst, bad

    def _final_check(self) -> None:
        """Every element (continuous: samples) on all vertices; SO3 was checked by its axes."""
        if len(self.surf.screen) == len(self.surf.all) or self.group.order == 1 or self.group.is_so3:
            return
        worst, bad = self._verify(new_elements(self.group, named_group("C1")), full=True)
        if worst > self.tol:
            assert bad is not None
            self._note(f"the group {self.group.type_name} holds {rotation_text(bad)} that is {worst:.3g} mm off on all "
                       f"vertices: the tolerance ({self.tol:.3g} mm) is too loose for this mesh")

    def _note(self, text: str) -> None:
        if self.problem is None:
            self.problem = text

    # -- derived candidates ----------------------------------------------------------------
    def _derived(self) -> list[AxisCandidate]:
        g = self.group
        axes = [a for a, _ in g.rotation_axes()]
        cands = [AxisCandidate(a, "group axis", 2.0) for a in axes]
        if g.axis is None:
            cands += pair_candidates(axes)
        cands += self.scan  # the pose-free axes before the hull's features
        if g.kind in ("C", "Cinf") and axes:
            cands += self._perpendicular(axes[0])
        return cluster_axes(cands, self.cluster)

    def _perpendicular(self, a: np.ndarray, project: bool = True) -> list[AxisCandidate]:
        """Directions perpendicular to ``a``: principal axes and hull features near that plane,
        each as found and (with ``project``, for an axis known from the mesh) made exactly perpendicular."""
        near = [AxisCandidate(v, "principal axis", 2.0) for v in self.shape.vectors.T]
        near += [AxisCandidate(e, _AXES[i], 2.0) for i, e in enumerate(np.eye(3))]
        near = [c for c in near + self._hull_candidates() if abs(float(np.dot(c.axis, a))) < math.sin(_NEAR)]
        out = []
        for c in near:
            p = c.axis - np.dot(c.axis, a) * a
            if project and np.linalg.norm(p) > 1e-6:
                out.append(AxisCandidate(unit(p), c.source + " (perpendicular)", c.weight))
            out.append(c)
        return out

    def _hull_candidates(self) -> list[AxisCandidate]:
        if self._hull is None:
            cands = hull_candidates(self.surf.vertices, self.tol / 2)
            cands.sort(key=lambda c: -c.weight)
            self._hull = cands
        return self._hull


def _fold_text(f: float) -> str:
    return "inf" if math.isinf(f) else str(int(f))


def _vec(u: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.3g}" for v in u) + "]"
