"""How far a turned mesh lies from itself: the one distance every symmetry decision uses.

A turn ``R`` (about a centre ``c``) is a symmetry of a mesh when every turned vertex lies
within the tolerance of the original mesh: of its surface (``metric="surface"``, the strict
rule) or of its vertex set (``metric="vertex"``, BOP's rule, SPEC §6).  Turning by ``R`` and
by ``R^T`` both pass for a symmetry, so testing both directions (or a whole group, which
holds every inverse) makes the test symmetric.

Distances come from scipy's cKDTree and trimesh's vectorised point-triangle distance.  For
the surface metric the mesh is also sampled densely (a barycentric grid on each large
triangle, with a known covering radius ``rho``): the distance ``d`` to the nearest sample is
an upper bound of the distance to the surface and ``d - rho`` a lower bound, so most turns
are decided from one tree query and only the undecided points are refined exactly.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["MeshSurface", "Metric"]

Metric = Literal["surface", "vertex"]
_TINY_POINTS = 48
_SCREEN_POINTS = 500
_EXACT_POINTS = 20000  # up to this many vertices every reported distance is refined exactly
_SAMPLE_BUDGET = 10000
_REFINE_K = 8  # nearest triangle centres searched for the closest surface point


class MeshSurface:
    """A mesh about a centre, ready for "how far is the turned mesh from itself" queries.

    Attributes:
        vertices: ``(V, 3)`` vertices relative to the centre, mm.
        triangles: ``(F, 3, 3)`` corner coordinates, mm.
        radius: the largest vertex distance from the centre, mm.
        tiny, screen, all: vertex index sets (48, 500 and all vertices, the smaller ones a
            fixed pseudo-random spread) for quick rejection, screening and the final test.
        rho: covering radius of the surface samples, mm (every surface point lies within
            ``rho`` of a sample).
    """

    def __init__(self, mesh: Any, centre: np.ndarray) -> None:
        self.vertices = np.asarray(mesh.vertices, dtype=np.float64) - np.asarray(centre, dtype=np.float64)
        self.faces = np.asarray(mesh.faces, dtype=np.int64)
        self.triangles = self.vertices[self.faces]
        self.radius = float(np.linalg.norm(self.vertices, axis=1).max(initial=0.0))
        self.vtree = cKDTree(self.vertices)
        self.ctree = cKDTree(self.triangles.mean(axis=1))
        V = len(self.vertices)
        order = np.random.default_rng(0).permutation(V)
        self.all = np.arange(V)
        self.tiny = np.sort(order[:_TINY_POINTS])
        self.screen = np.sort(order[:_SCREEN_POINTS]) if V > _SCREEN_POINTS else self.all
        self.exact = V <= _EXACT_POINTS
        samples, sample_tri, self.rho = _surface_samples(self.triangles, self.vertices, self.faces)
        self.sample_tri = sample_tri
        self.stree = self.vtree if samples is None else cKDTree(samples, balanced_tree=False, compact_nodes=False)

    def distance(self, R: np.ndarray, idx: np.ndarray, metric: Metric, tol: float, quick: bool = False,
                 exact: bool = False) -> float:
        """Largest distance (mm) from ``vertices[idx] @ R.T`` to the original mesh.

        ``vertex``: the nearest-vertex distance (exact).  ``surface``: the exact point-to-surface
        distance wherever it decides something: a point within ``tol`` of a sample passes
        unrefined (the figure is then an upper bound), unless ``exact`` is asked for on a mesh
        of up to 20,000 vertices (then every point farther than 1e-9 mm from a sample is
        refined and passing figures are exact).  The 64 points farthest from any sample are
        refined first: if one of them is more than ``tol`` off, the turn fails at once and
        that distance is returned.

        Args:
            R: ``(3, 3)`` turn about the centre.
            idx: vertex indices to test.
            metric: ``"surface"`` or ``"vertex"``.
            tol: the tolerance (mm) the decision is made against.
            quick: return a certified lower bound (> ``tol``) as soon as one point is
                surely off by more than ``tol``, without refining (for rejecting candidates).
            exact: exact figures for passing turns (for the report's table).
        """
        P = self.vertices[idx] @ R.T
        if metric == "vertex":
            d, _ = self.vtree.query(P)
            return float(d.max(initial=0.0))
        d, j = self.stree.query(P)
        if quick:
            low = float((d - self.rho).max(initial=0.0))
            if low > tol:
                return low
        floor = 1e-9 if exact and self.exact else tol
        need = np.flatnonzero(d > floor)
        if len(need) == 0:
            return float(d.max(initial=0.0))
        need = need[np.argsort(-d[need], kind="stable")]
        head, rest = need[:64], need[64:]
        d[head] = np.minimum(d[head], self._to_surface(P[head], j[head]))
        worst_head = float(d[head].max())
        if worst_head > tol:
            return worst_head
        if len(rest):
            d[rest] = np.minimum(d[rest], self._to_surface(P[rest], j[rest]))
        return float(d.max(initial=0.0))

    def _to_surface(self, P: np.ndarray, nearest_sample: np.ndarray) -> np.ndarray:
        """Distance from each point to the surface (see :meth:`_closest`)."""
        return self._closest(P, nearest_sample)[1]

    def _closest(self, P: np.ndarray, nearest_sample: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Closest surface points and their distances: the best over the triangles of the 8
        nearest triangle centres and the triangle of the nearest sample."""
        from trimesh.triangles import closest_point

        k = min(_REFINE_K, len(self.triangles))
        pts_out = np.empty_like(P)
        out = np.empty(len(P))
        for s in range(0, len(P), 20000):
            Q = P[s : s + 20000]
            _, tri = self.ctree.query(Q, k=k)
            tri = tri.reshape(len(Q), k)
            if self.sample_tri is not None:
                tri = np.concatenate([tri, self.sample_tri[nearest_sample[s : s + 20000], None]], axis=1)
            kk = tri.shape[1]
            pts = np.repeat(Q, kk, axis=0)
            cp = closest_point(self.triangles[tri.ravel()], pts).reshape(len(Q), kk, 3)
            dist = np.linalg.norm(cp - Q[:, None], axis=2)
            best = dist.argmin(axis=1)
            out[s : s + 20000] = dist[np.arange(len(Q)), best]
            pts_out[s : s + 20000] = cp[np.arange(len(Q)), best]
        return pts_out, out

    def closest(self, P: np.ndarray, metric: Metric) -> np.ndarray:
        """The nearest point of the original mesh to each of ``(n, 3)`` points: on the surface,
        or (``vertex``) the nearest vertex."""
        if metric == "vertex":
            return self.vertices[self.vtree.query(P)[1]]
        _, j = self.stree.query(P)
        return self._closest(P, j)[0]


def _surface_samples(triangles: np.ndarray, vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None, float]:
    """Points on the surface with a known covering radius: ``(samples, triangle of each, rho)``.

    Each triangle longer than the spacing ``s`` gets an ``m x m`` barycentric grid
    (``m = ceil(longest edge / s)``), so every point of it lies within ``longest edge / m``
    of a grid point; ``s`` is chosen so that about 10,000 points cover the mesh.  Where no
    triangle needs a grid (fine meshes) the vertices are the samples (``None`` is returned and
    ``rho`` is the longest edge).
    """
    edges = np.linalg.norm(triangles - np.roll(triangles, 1, axis=1), axis=2).max(axis=1)
    area = 0.5 * np.linalg.norm(np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]), axis=1)
    s = float(np.sqrt(2.0 * area.sum() / _SAMPLE_BUDGET)) if area.sum() > 0 else 0.0
    if s <= 0 or edges.max(initial=0.0) <= s:
        return None, None, float(edges.max(initial=0.0))
    m = np.maximum(1, np.ceil(edges / s)).astype(np.int64)
    pts = [vertices]
    tri_of = [_vertex_triangles(faces, len(vertices))]
    for mv in np.unique(m[m > 1]):
        sel = np.flatnonzero(m == mv)
        i, j = np.meshgrid(np.arange(mv + 1), np.arange(mv + 1), indexing="ij")
        keep = (i + j) <= mv
        w = np.stack([i[keep], j[keep], mv - i[keep] - j[keep]], axis=1) / mv  # (k, 3) barycentric
        w = w[(w < 1.0 - 1e-12).all(axis=1)]  # the corners are vertices already
        pts.append(np.einsum("kc,tcx->tkx", w, triangles[sel]).reshape(-1, 3))
        tri_of.append(np.repeat(sel, len(w)))
    rho = float(np.max(edges / m))
    return np.concatenate(pts), np.concatenate(tri_of), rho


def _vertex_triangles(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """One triangle touching each vertex (0 for an unused vertex)."""
    out = np.zeros(n_vertices, dtype=np.int64)
    out[faces[::-1].ravel()] = np.repeat(np.arange(len(faces))[::-1], 3)
    return out
