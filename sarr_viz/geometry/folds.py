"""The fold of one axis: how many turns about it map the mesh onto itself.

About a unit axis ``u`` the mesh is turned by a few irregular angles (the continuous test)
and by ``2 pi / n`` both ways for ``n = 2 .. max_fold``; the axis has fold ``n`` when *every*
turn ``2 pi k / n`` passes (tested from the largest candidate ``n`` down, stopping at the
first full pass), so near-misses such as 24 turns on a 23-tooth rim do not count, and fold
``inf`` when the irregular turns pass.  Each turn is tried on 48 vertices first (a certified
rejection costs one tree query), then on 500, then on all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from ..groups import axis_angle_rotation
from .candidates import unit
from .surface import MeshSurface, Metric

__all__ = ["AxisFold", "axis_fold", "refine_axis", "fit_axis", "CONTINUOUS_TEST_DEG"]

# Irregular turns (degrees) for the continuous test: none is a multiple of 360/n for any
# n below ~49, so a discrete symmetry of order <= 36 fails at least one of them.
CONTINUOUS_TEST_DEG = (7.3, -13.1, 29.9, -51.7, 97.3, -143.9, 211.3, -277.7)


@dataclass
class AxisFold:
    """What :func:`axis_fold` found about one axis.

    Attributes:
        axis: the unit axis (model frame, about the symmetry centre).
        fold: 1 (no turn), ``n`` or ``math.inf``.
        distance_mm: the worst distance over the fold's turns (for fold 1: the smallest
            single-turn distance seen, i.e. how close the best candidate came).
        source: where the axis came from (``"x"``, ``"hull face"``, ...).
        rows: per candidate turn (only when asked): ``fold`` (int or ``"inf"``),
            ``angle_deg``, ``distance_mm``, ``group_distance_mm``, ``symmetric``.
    """

    axis: np.ndarray
    fold: float
    distance_mm: float
    source: str = ""
    rows: list[dict] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "axis": [round(float(v), 9) + 0.0 for v in self.axis],
            "fold": "inf" if math.isinf(self.fold) else int(self.fold),
            "distance_mm": round(float(self.distance_mm), 6),
            "source": self.source,
        }


class _Turns:
    """Distances of turns ``2 pi f`` about one axis, cached per fraction ``f`` of a turn (``k/n``
    and ``2k/2n`` are one turn, so a loose tolerance that passes many ``n`` costs each turn once)."""

    def __init__(self, surf: MeshSurface, axis: np.ndarray, metric: Metric, tol: float, exact: bool = False) -> None:
        self.surf, self.axis, self.metric, self.tol, self.exact = surf, axis, metric, tol, exact
        self.cache: dict[Fraction, float] = {}
        self.staged_cache: dict[Fraction, float] = {}
        self.checked: dict[int, float] = {}  # n -> worst distance over its turns, where verified

    def rotation(self, angle: float) -> np.ndarray:
        return axis_angle_rotation(self.axis, angle)

    def staged(self, angle: float) -> float:
        """Distance on 48 vertices (quick rejection), then 500 if it passes."""
        R = self.rotation(angle)
        d = self.surf.distance(R, self.surf.tiny, self.metric, self.tol, quick=True)
        if d > self.tol or len(self.surf.screen) <= len(self.surf.tiny):
            return d
        return self.surf.distance(R, self.surf.screen, self.metric, self.tol, exact=self.exact)

    def staged_turn(self, frac: Fraction) -> float:
        """:meth:`staged` for the turn ``2 pi frac``, cached."""
        key = frac % 1
        if key not in self.staged_cache:
            self.staged_cache[key] = self.staged(2 * math.pi * float(key))
        return self.staged_cache[key]

    def full(self, frac: Fraction) -> float:
        key = frac % 1
        if key not in self.cache:
            R = self.rotation(2 * math.pi * float(key))
            self.cache[key] = self.surf.distance(R, self.surf.all, self.metric, self.tol, exact=self.exact)
        return self.cache[key]

    def group_worst(self, n: int, full: bool) -> float:
        """Worst distance over the turns ``2 pi k / n`` (staged on the subsets, or all vertices),
        the turns nearest a half-turn first: they move the mesh most, so a wrong ``n`` fails at once."""
        worst = 0.0
        for k in sorted(range(1, n), key=lambda k: (-min(k, n - k), k)):
            d = self.full(Fraction(k, n)) if full else self.staged_turn(Fraction(k, n))
            worst = max(worst, d)
            if worst > self.tol:
                break
        return worst


def _continuous(turns: _Turns) -> tuple[bool, float, float]:
    """The continuous test: ``(passes, worst distance, last angle tried in degrees)``."""
    surf, tol = turns.surf, turns.tol
    cont: list[float] = []
    for deg in CONTINUOUS_TEST_DEG:
        d = turns.staged(math.radians(deg))
        cont.append(d)
        if d > tol:
            break
    passes = max(cont) <= tol
    last = CONTINUOUS_TEST_DEG[len(cont) - 1]
    if passes and len(surf.screen) < len(surf.all):
        # All vertices, three of the angles: a small detail fails any irregular turn (the
        # subsets above already ruled out discrete orders with all eight).
        cont = []
        for deg in CONTINUOUS_TEST_DEG[:3]:
            d = surf.distance(turns.rotation(math.radians(deg)), surf.all, turns.metric, tol, exact=turns.exact)
            cont.append(d)
            if d > tol:
                break
        passes = max(cont) <= tol
        last = CONTINUOUS_TEST_DEG[len(cont) - 1]
    return passes, max(cont), last


def axis_fold(
    surf: MeshSurface,
    axis: np.ndarray,
    metric: Metric,
    tol: float,
    max_fold: int,
    source: str = "",
    continuous: bool = True,
    rows: bool = False,
    multiple_of: int = 1,
    refine: bool = False,
) -> AxisFold:
    """The fold of ``axis`` (see the module docstring).

    Args:
        surf: the mesh about its symmetry centre.
        axis: ``(3,)`` unit axis.
        metric, tol: how a turn is judged (mm).
        max_fold: largest ``n`` tested.
        source: recorded in the result.
        continuous: run the continuous test first (off where the geometry rules it out).
        rows: record every candidate turn (the per-axis table of the report), with exact
            figures (:meth:`MeshSurface.distance` ``exact``).
        multiple_of: test only folds that are multiples of this (an axis already known to
            be that fold); a result of 1 then means "no higher fold".
        refine: for a candidate direction (not the model's own axes): when no turn passes
            but one misses by less than three tolerances, fit the axis to the mesh
            (:func:`refine_axis`) and test once more; an accepted axis is refined too.
    """
    out, near = _fold_search(surf, np.asarray(axis, dtype=np.float64), metric, tol, max_fold, source, continuous, rows, multiple_of)
    if not refine:
        return out
    if out.fold > 1:
        return _refined(surf, out, metric, tol, continuous)
    if near is None or near[0] > 3 * tol:
        return out
    u = refine_axis(surf, out.axis, near[1], metric)
    again, _ = _fold_search(surf, u, metric, tol, max_fold, source + " (refined)", continuous, False, multiple_of)
    return _refined(surf, again, metric, tol, continuous) if again.fold > 1 else out


def _refined(surf: MeshSurface, found: AxisFold, metric: Metric, tol: float, continuous: bool) -> AxisFold:
    """An accepted axis fitted to the mesh; a high finite fold is tried as continuous once more
    (a noisy round object can miss the irregular turns by a hair on the unfitted axis)."""
    u = refine_axis(surf, found.axis, _refine_angle(found.fold), metric)
    if continuous and not math.isinf(found.fold) and found.fold >= 12:
        passes, d, _ = _continuous(_Turns(surf, u, metric, tol))
        if passes:
            return AxisFold(refine_axis(surf, u, _refine_angle(math.inf), metric), math.inf, d, found.source)
    return AxisFold(u, found.fold, found.distance_mm, found.source)


def _refine_angle(fold: float) -> float:
    """The turn used to fit an axis of this fold: the one nearest a half-turn (best conditioned)."""
    if math.isinf(fold):
        return math.radians(97.3)
    n = int(fold)
    return 2 * math.pi * (n // 2) / n


def _fold_search(
    surf: MeshSurface, axis: np.ndarray, metric: Metric, tol: float, max_fold: int, source: str,
    continuous: bool, rows: bool, multiple_of: int,
) -> tuple[AxisFold, tuple[float, float] | None]:
    """:func:`axis_fold` for one axis as given; also the nearest miss ``(distance, angle)``."""
    turns = _Turns(surf, axis, metric, tol, exact=rows)
    out = AxisFold(turns.axis, 1.0, math.inf, source)
    near: tuple[float, float] | None = None
    if continuous:
        passes, d, last = _continuous(turns)
        if rows:
            out.rows.append({"fold": "inf", "angle_deg": float(last), "distance_mm": round(d, 6), "group_distance_mm": None, "symmetric": passes})
        if passes:  # every turn is a symmetry: the n-fold candidates add nothing
            out.fold, out.distance_mm = math.inf, d
            return out, None
        near = (d, math.radians(last))
    single: dict[int, float] = {}
    step = max(1, int(multiple_of))
    for n in range(2 if step == 1 else 2 * step, max_fold + 1, step):
        d = turns.staged_turn(Fraction(1, n))
        if d <= tol:
            d = max(d, turns.staged_turn(Fraction(-1, n)))
        single[n] = d
        if near is None or d < near[0]:
            near = (d, 2 * math.pi / n)
    best, worst_best = _largest_full_pass(turns, single)
    out.fold = float(best)
    out.distance_mm = worst_best if best > 1 else min(single.values(), default=math.inf)
    if rows:
        out.rows.extend(_fold_rows(turns, single, best))
    return out, near


def _largest_full_pass(turns: _Turns, single: dict[int, float]) -> tuple[int, float]:
    """The largest ``n`` whose every turn passes (its divisors pass with it), and its worst distance."""
    tol, surf = turns.tol, turns.surf
    for n in sorted((n for n, d in single.items() if d <= tol), reverse=True):
        worst = turns.group_worst(n, full=False)
        if worst <= tol and len(surf.screen) < len(surf.all):
            worst = turns.group_worst(n, full=True)
        turns.checked[n] = worst
        if worst <= tol:
            return n, worst
    return 1, math.inf


def _fold_rows(turns: _Turns, single: dict[int, float], best: int) -> list[dict]:
    checked = turns.checked
    rows = []
    for n, d in single.items():
        if n == best:
            d = max(turns.full(Fraction(1, n)), turns.full(Fraction(-1, n)))
        rows.append(
            {
                "fold": n,
                "angle_deg": 360.0 / n,
                "distance_mm": round(d, 6),
                "group_distance_mm": round(checked[n], 6) if n in checked else None,
                "symmetric": best % n == 0,
            }
        )
    return rows


def refine_axis(surf: MeshSurface, axis: np.ndarray, angle: float, metric: Metric, iters: int = 4) -> np.ndarray:
    """An axis made more exact: the turn about it is fitted to the mesh (a few ICP steps).

    Each step turns the screening vertices by ``angle`` about the axis, takes the closest
    mesh points, solves for the rotation that maps the vertices best onto them (Kabsch, about
    the centre) and keeps its axis, with the angle fixed; :func:`fit_axis` then polishes it
    (the point-to-point steps stall on nearly round objects).  A candidate direction from a
    noisy hull face is then as good as the mesh allows, and products of refined turns stay
    within the tolerance.

    Args:
        surf: the mesh about its symmetry centre.
        axis: ``(3,)`` unit axis (its sign is kept).
        angle: the turn (radians), e.g. ``2 pi / n`` for an n-fold axis.
        metric: ``"surface"`` (closest surface points) or ``"vertex"`` (nearest vertices).

    Returns:
        ``(3,)`` unit axis.
    """
    P = surf.vertices[surf.screen]
    u = np.asarray(axis, dtype=np.float64)
    for _ in range(iters):
        C = surf.closest(P @ axis_angle_rotation(u, angle).T, metric)
        U, _, Vt = np.linalg.svd(C.T @ P)
        M = U @ np.diag([1.0, 1.0, float(np.sign(np.linalg.det(U @ Vt)))]) @ Vt
        rv = Rotation.from_matrix(M).as_rotvec()
        if np.linalg.norm(rv) < 1e-9:
            break
        new = rv / np.linalg.norm(rv)
        new = new if float(np.dot(new, u)) >= 0 else -new
        step = float(np.linalg.norm(new - u))
        u = new
        if step < 1e-9:
            break
    return fit_axis(surf, u, angle, metric, iters=6)  # point-to-point steps stall on round objects


def fit_axis(surf: MeshSurface, axis: np.ndarray, angle: float, metric: Metric, iters: int = 12) -> np.ndarray:
    """An axis fitted so the turn by ``angle`` about it moves the mesh least (Gauss-Newton).

    Minimises the sum of squared distances from the turned screening vertices to the mesh over
    the axis direction (two parameters, the angle fixed): each step linearises every distance
    along its gradient (the unit vector from the closest mesh point to the turned vertex) and
    keeps the step only if the sum falls (halving it otherwise).  Unlike :func:`refine_axis`'s
    point-to-point fit it converges on nearly round objects, where closest points slide along
    the surface; a direction from a coarse scan (a degree or two off) ends up as good as the
    mesh allows.

    Args:
        surf: the mesh about its symmetry centre.
        axis: ``(3,)`` start direction.
        angle: the turn (radians).
        metric: ``"surface"`` or ``"vertex"`` (distances to the nearest vertex).
        iters: at most this many accepted steps.

    Returns:
        ``(3,)`` unit axis (the start if nothing improved on it).
    """
    P = surf.vertices[surf.screen]
    u = np.asarray(axis, dtype=np.float64) / max(float(np.linalg.norm(axis)), 1e-300)

    def cost(v: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        Q = P @ axis_angle_rotation(v, angle).T
        C = surf.closest(Q, metric)
        return float(((Q - C) ** 2).sum()), Q, C

    f, Q, C = cost(u)
    h = 1e-7
    for _ in range(iters):
        t1 = np.cross(u, np.eye(3)[int(np.argmin(np.abs(u)))])
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(u, t1)
        d = np.linalg.norm(Q - C, axis=1)
        n = np.divide(Q - C, d[:, None], out=np.zeros_like(Q), where=d[:, None] > 1e-12)
        J = np.stack([np.einsum("pi,pi->p", n, (P @ axis_angle_rotation(unit(u + h * t), angle).T - Q) / h) for t in (t1, t2)], axis=1)
        step = np.linalg.lstsq(J, -d, rcond=None)[0]
        improved = False
        for scale in (1.0, 0.5, 0.25, 0.125):
            v = unit(u + scale * (step[0] * t1 + step[1] * t2))
            fv, Qv, Cv = cost(v)
            if fv < f:
                u, f, Q, C, improved = v, fv, Qv, Cv, True
                break
        if not improved or float(np.linalg.norm(step)) < 1e-9:
            break
    return u
