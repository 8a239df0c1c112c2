"""Candidate symmetry axes from the geometry itself (SPEC §9).

Where can a rotation axis of an object lie?

* **Principal axes.** A turn is a symmetry of the surface's second-moment tensor too, so an
  axis of order 2 is an eigenvector of it and an axis of order 3 or more (or a continuous
  one) makes the tensor round about that axis.  With three distinct eigenvalues only the
  three principal axes can be (2-fold) axes; with one distinct eigenvalue its eigenvector is
  the only axis of order >= 3 and every other axis is perpendicular to it; only a round
  tensor (T, O, I, a sphere, or an accident) leaves every direction open.
* **The convex hull.** A symmetry maps the hull onto itself, and where an axis leaves the
  hull it meets a vertex, the midpoint of an edge or the centre of a face (the smallest
  hull face holding that point is mapped onto itself, so its centre is fixed).  Qhull merges
  facets that are flat within the tolerance (option ``C-``), so a noisy face is one facet.
* **Pairwise cross products and bisectors** of axes already found (the cube's 2-fold axes
  bisect its 4-fold ones; the cross product of two 3-fold axes of ``T`` is an axis of ``O``).

Directions are unit vectors in the frame of the symmetry centre; ``u`` and ``-u`` are one
axis.  Candidates closer than a cluster angle are merged, the first (higher priority) kept.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from scipy.spatial import ConvexHull, QhullError, cKDTree

from ..groups import axis_angle_rotation

__all__ = [
    "AxisCandidate",
    "InertiaShape",
    "surface_second_moment",
    "inertia_shape",
    "hull_candidates",
    "pair_candidates",
    "cluster_axes",
    "unit",
    "hemisphere_directions",
    "circle_directions",
    "scan_axes",
]

InertiaKind = Literal["round", "axial", "distinct"]


@dataclass
class AxisCandidate:
    """A direction to test, with where it came from and a priority weight (higher first)."""

    axis: np.ndarray
    source: str
    weight: float = 0.0


@dataclass
class InertiaShape:
    """The surface's second-moment tensor about the centre.

    Attributes:
        values: ``(3,)`` eigenvalues (mm^2, per unit area), ascending.
        vectors: ``(3, 3)`` eigenvectors as columns.
        kind: ``"round"`` (all three equal within the tolerance), ``"axial"`` (one differs)
            or ``"distinct"``.
        unique_axis: for ``"axial"``, the eigenvector of the eigenvalue that differs.
    """

    values: np.ndarray
    vectors: np.ndarray
    kind: InertiaKind
    unique_axis: np.ndarray | None


def unit(v: Any) -> np.ndarray:
    """``v / |v|`` for ``(..., 3)`` vectors (zero vectors stay zero)."""
    v = np.asarray(v, dtype=np.float64)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 1e-300)


def surface_second_moment(triangles: np.ndarray) -> np.ndarray:
    """``(1/A) * integral of x x^T dA`` over the surface, ``(3, 3)`` mm^2.

    Exact for triangles (``A/12 (S S^T + a a^T + b b^T + c c^T)`` with ``S = a + b + c``), so
    it does not depend on the triangulation: any symmetry of the surface is one of the tensor.

    Args:
        triangles: ``(F, 3, 3)`` corners relative to the centre.
    """
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    S = a + b + c
    M = np.einsum("f,fi,fj->ij", area, S, S) + sum(np.einsum("f,fi,fj->ij", area, v, v) for v in (a, b, c))
    total = float(area.sum())
    return M / (12.0 * total) if total > 0 else M


def inertia_shape(triangles: np.ndarray, rel_tol: float) -> InertiaShape:
    """Eigen-decomposition of :func:`surface_second_moment` and which eigenvalues coincide.

    Args:
        triangles: ``(F, 3, 3)`` corners relative to the centre.
        rel_tol: two eigenvalues are equal when they differ by less than this fraction of
            the largest (choose it above what noise and the tolerance can cause).
    """
    w, V = np.linalg.eigh(surface_second_moment(triangles))
    scale = max(float(w[-1]), 1e-300)
    eq01 = (w[1] - w[0]) <= rel_tol * scale
    eq12 = (w[2] - w[1]) <= rel_tol * scale
    if eq01 and eq12:
        return InertiaShape(w, V, "round", None)
    if eq01:
        return InertiaShape(w, V, "axial", V[:, 2].copy())
    if eq12:
        return InertiaShape(w, V, "axial", V[:, 0].copy())
    return InertiaShape(w, V, "distinct", None)


def hull_candidates(points: np.ndarray, flat_mm: float, limit: int = 2000) -> list[AxisCandidate]:
    """Directions to the vertices, edge midpoints and face centres of the convex hull.

    Args:
        points: ``(V, 3)`` vertices relative to the centre, mm.
        flat_mm: Qhull merges facets whose centres lie within this distance (``C-flat_mm``),
            so a face that is flat within the tolerance is one face.
        limit: at most this many of each kind (the largest faces, longest edges and
            farthest vertices first).

    Returns:
        Candidates weighted by size relative to the largest of their kind (faces by area,
        edges by length, vertices by distance from the centre), faces first; empty for a
        flat or degenerate point set.
    """
    try:
        # A copy: with some options Qhull rescales the coordinates it is given in place.
        hull = ConvexHull(np.array(points, dtype=np.float64), qhull_options=f"Qc Q12 C-{max(flat_mm, 1e-9):.6g}")
    except (QhullError, ValueError):
        return []
    facet_of = _merged_facets(hull.equations)
    out = _facet_centres(points, hull.simplices, facet_of, limit)
    out += _edge_midpoints(points, hull.simplices, hull.neighbors, facet_of, limit)
    verts = points[hull.vertices]
    r = np.linalg.norm(verts, axis=1)
    order = np.argsort(-r, kind="stable")[:limit]
    rmax = max(float(r.max(initial=0.0)), 1e-300)
    out += [AxisCandidate(unit(verts[i]), "hull vertex", float(r[i] / rmax)) for i in order if r[i] > 1e-9 * rmax]
    return out


def _merged_facets(equations: np.ndarray) -> np.ndarray:
    """Facet id per hull triangle: Qhull gives the triangles of one merged facet one plane."""
    _, inv = np.unique(np.round(equations, 9), axis=0, return_inverse=True)
    return inv.reshape(-1)


def _facet_centres(points: np.ndarray, simplices: np.ndarray, facet_of: np.ndarray, limit: int) -> list[AxisCandidate]:
    n = int(facet_of.max(initial=-1)) + 1
    tri = points[simplices]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    A = np.bincount(facet_of, weights=area, minlength=n)
    # Vertex average of each facet's corners (a symmetry permutes them, so it stays fixed).
    corner_facet = np.repeat(facet_of, 3)
    pairs = np.unique(np.stack([corner_facet, simplices.ravel()], axis=1), axis=0)
    cnt = np.bincount(pairs[:, 0], minlength=n)
    sums = np.stack([np.bincount(pairs[:, 0], weights=points[pairs[:, 1], k], minlength=n) for k in range(3)], axis=1)
    centres = sums / np.maximum(cnt, 1)[:, None]
    order = np.argsort(-A, kind="stable")[:limit]
    amax = max(float(A.max(initial=0.0)), 1e-300)
    return [AxisCandidate(unit(centres[f]), "hull face", float(A[f] / amax)) for f in order if np.linalg.norm(centres[f]) > 1e-12]


def _edge_midpoints(points: np.ndarray, simplices: np.ndarray, neighbors: np.ndarray, facet_of: np.ndarray, limit: int) -> list[AxisCandidate]:
    """Midpoints of the hull's edges between two merged facets (one per pair of facets)."""
    s_idx, k_idx = np.nonzero(facet_of[neighbors] != facet_of[:, None])
    if len(s_idx) == 0:
        return []
    # The edge opposite corner k of simplex s: the other two corners.
    a = simplices[s_idx, (k_idx + 1) % 3]
    b = simplices[s_idx, (k_idx + 2) % 3]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    _, first = np.unique(np.stack([lo, hi], axis=1), axis=0, return_index=True)
    a, b, s_idx, k_idx = a[first], b[first], s_idx[first], k_idx[first]
    f1, f2 = facet_of[s_idx], facet_of[neighbors[s_idx, k_idx]]
    key = np.stack([np.minimum(f1, f2), np.maximum(f1, f2)], axis=1)
    _, group = np.unique(key, axis=0, return_inverse=True)
    group = group.reshape(-1)
    length = np.linalg.norm(points[a] - points[b], axis=1)
    mid = 0.5 * (points[a] + points[b])
    n = int(group.max()) + 1
    L = np.bincount(group, weights=length, minlength=n)
    centre = np.stack([np.bincount(group, weights=mid[:, k] * length, minlength=n) for k in range(3)], axis=1) / np.maximum(L, 1e-300)[:, None]
    order = np.argsort(-L, kind="stable")[:limit]
    lmax = max(float(L.max(initial=0.0)), 1e-300)
    return [AxisCandidate(unit(centre[e]), "hull edge", float(L[e] / lmax)) for e in order if np.linalg.norm(centre[e]) > 1e-12]


def pair_candidates(axes: list[np.ndarray], limit: int = 400) -> list[AxisCandidate]:
    """Cross products and both bisectors of every pair of (non-parallel) axes."""
    out: list[AxisCandidate] = []
    for i in range(len(axes)):
        for j in range(i + 1, len(axes)):
            a, b = axes[i], axes[j]
            c = np.cross(a, b)
            if np.linalg.norm(c) < 1e-6:
                continue
            out.append(AxisCandidate(unit(c), "cross product", 1.0))
            out.append(AxisCandidate(unit(a + b), "bisector", 1.0))
            out.append(AxisCandidate(unit(a - b), "bisector", 1.0))
            if len(out) >= limit:
                return out
    return out


def cluster_axes(cands: list[AxisCandidate], angle: float, keep: list[np.ndarray] | None = None) -> list[AxisCandidate]:
    """Drop candidates within ``angle`` radians of an earlier one (or of one in ``keep``); ``u ~ -u``."""
    cos = float(np.cos(angle))
    kept = np.zeros((len(cands) + len(keep or []), 3))
    n = 0
    for k in keep or []:
        kept[n] = unit(k)
        n += 1
    out: list[AxisCandidate] = []
    for c in cands:
        u = unit(c.axis)
        if np.linalg.norm(u) < 0.5 or (n and float(np.max(np.abs(kept[:n] @ u))) > cos):
            continue
        kept[n] = u
        n += 1
        out.append(AxisCandidate(u, c.source, c.weight))
    return out


def hemisphere_directions(n: int) -> np.ndarray:
    """``(n, 3)`` nearly uniform unit vectors on the upper half sphere (a Fibonacci spiral):
    one per axis, since ``u`` and ``-u`` are one axis; spacing about ``sqrt(2 pi / n)`` rad."""
    k = np.arange(n) + 0.5
    z = 1.0 - k / n  # (0, 1]
    phi = k * math.pi * (3.0 - math.sqrt(5.0))
    s = np.sqrt(np.clip(1.0 - z * z, 0.0, 1.0))
    return np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=1)


def circle_directions(axis: np.ndarray, n: int) -> np.ndarray:
    """``(n, 3)`` unit vectors perpendicular to ``axis``, evenly over half a turn."""
    a = unit(axis)
    b = unit(np.cross(a, np.eye(3)[int(np.argmin(np.abs(a)))]))
    c = np.cross(a, b)
    t = np.arange(n) * math.pi / n
    return np.cos(t)[:, None] * b + np.sin(t)[:, None] * c


def scan_axes(points: np.ndarray, nearest: Any, dirs: np.ndarray, angle: float, top: int, source: str) -> list[AxisCandidate]:
    """Directions where a turn by ``angle`` moves ``points`` least: the local minima of the
    mean squared distance ``mean |nearest(R_u p)|^2`` over the direction set ``dirs``.

    The search does not depend on the pose: it looks at every direction (to the grid's
    spacing), so an axis is found however the mesh lies; each minimum is only as exact as
    the grid and is to be refined before its fold is tested.

    Args:
        points: ``(P, 3)`` points about the centre (a spread of vertices), mm.
        nearest: ``(Q, 3) -> (Q,)`` distance of each point to the mesh (mm; an upper bound will do).
        dirs: ``(N, 3)`` unit directions to score (e.g. :func:`hemisphere_directions`).
        angle: the turn (radians), e.g. ``pi`` for 2-fold axes.
        top: how many minima to return, best first.
        source: recorded in each candidate.

    Returns:
        Up to ``top`` candidates, weight ``1 / (1 + score / median score)``; empty for no ``dirs``.
    """
    if len(dirs) == 0 or len(points) == 0:
        return []
    R = axis_angle_rotation(dirs, np.full(len(dirs), angle))  # (N, 3, 3)
    moved = np.einsum("nij,pj->npi", R, points).reshape(-1, 3)
    score = (np.asarray(nearest(moved)) ** 2).reshape(len(dirs), len(points)).mean(axis=1)
    k = min(9, 2 * len(dirs))
    _, nb = cKDTree(np.vstack([dirs, -dirs])).query(dirs, k=k)
    nb = nb % len(dirs)
    minima = np.flatnonzero(score <= score[nb].min(axis=1))
    minima = minima[np.argsort(score[minima], kind="stable")][:top]
    ref = max(float(np.median(score)), 1e-300)
    return [AxisCandidate(dirs[i].copy(), source, float(1.0 / (1.0 + score[i] / ref))) for i in minima]
