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

The largest distance of a turn is found without refining most points: each point's distance
to one nearby triangle, then its first guess, bound it from above, so only points that can
beat the largest exact figure so far are refined.  Over all vertices, a turned vertex that
lands on a vertex (a symmetry) is matched by its grid cell rather than a tree search, and
each turn's largest nearest-sample distance is remembered (a sweep and a detection's final
check measure the same turns again), as are the last 16 turns' nearest samples.  The exact
pass takes its candidate triangles from the 16 nearest triangle centres wherever those hold
them all (one k-nearest query instead of a sphere search), with the same answers.
"""

from __future__ import annotations

import itertools
from functools import cached_property
from typing import Any, Literal, NamedTuple

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["MeshSurface", "Metric"]

Metric = Literal["surface", "vertex"]
_TINY_POINTS = 48
_SCREEN_POINTS = 500
_EXACT_POINTS = 20000  # up to this many vertices every reported distance is refined exactly
_SAMPLE_BUDGET = 10000
_REFINE_K = 6  # nearest triangle centres for the first guess of the closest surface point
_RING_K = 16  # centres fetched per point: the first guess's 6, then the exact pass's candidates
_RING_POINTS = 128  # from this many points at once the exact pass asks the 16 nearest centres first
_CHUNK = 20000  # points per exact closest-point pass
_CELL = 1e-6  # grid spacing (of the radius) for matching turned vertices to vertices
_COINCIDE = 1e-9  # a turned vertex this close (of the radius) to a vertex has found its nearest sample
_GATE_MISSES = 48  # of 64 turned points without a vertex in their cell: the turn goes straight to the tree
_NEAR_TURN = 1e-9  # turns this close (Frobenius) share a remembered figure, as a bound
_RECENT_TURNS = 16  # all-vertex nearest-sample answers kept, the latest used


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
        self.centres = self.triangles.mean(axis=1)
        self.ctree = cKDTree(self.centres)
        V = len(self.vertices)
        order = np.random.default_rng(0).permutation(V)
        self.all = np.arange(V)
        self.tiny = np.sort(order[:_TINY_POINTS])
        self.screen = np.sort(order[:_SCREEN_POINTS]) if V > _SCREEN_POINTS else self.all
        self.exact = V <= _EXACT_POINTS
        samples, sample_tri, self.rho = _surface_samples(self.triangles, self.vertices, self.faces)
        self.sample_tri = sample_tri
        self.stree = self.vtree if samples is None else cKDTree(samples, balanced_tree=False, compact_nodes=False)
        self._memory: dict[str, tuple[list[np.ndarray], list[float]]] = {}  # see :meth:`_remember`
        self._recent: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}  # see :meth:`_turn_nearest`

    def distance(self, R: np.ndarray, idx: np.ndarray, metric: Metric, tol: float, quick: bool = False,
                 exact: bool = False) -> float:
        """Largest distance (mm) from ``vertices[idx] @ R.T`` to the original mesh.

        ``vertex``: the nearest-vertex distance (exact).  ``surface``: the exact point-to-surface
        distance wherever it decides something: a point within ``tol`` of a sample passes
        unrefined (the figure is then an upper bound), unless ``exact`` is asked for on a mesh
        of up to 20,000 vertices (then every point farther than 1e-9 mm from a sample is
        refined and passing figures are exact).  The 64 points farthest from any sample are
        refined first: if one of them is more than ``tol`` off, the turn fails at once and
        that distance is returned.  A turn of all vertices within 1e-9 of one measured before
        passes on that one's remembered figure where it settles the turn (:meth:`_known_max`).

        Args:
            R: ``(3, 3)`` turn about the centre.
            idx: vertex indices to test.
            metric: ``"surface"`` or ``"vertex"``.
            tol: the tolerance (mm) the decision is made against.
            quick: return a certified lower bound (> ``tol``) as soon as one point is
                surely off by more than ``tol``, without refining (for rejecting candidates).
            exact: exact figures for passing turns (for the report's table).
        """
        floor = 1e-9 if exact and self.exact else tol
        known = self._known_max(R, idx, metric)
        if known is not None and (metric == "vertex" or known <= floor):  # queried before: nothing to refine
            return known
        P = self.vertices[idx] @ R.T
        if metric == "vertex":
            d, _ = self._nearest(P, self.vtree)
            return self._remember(R, idx, metric, float(d.max(initial=0.0)))
        d, j = self._turn_nearest(R, idx, P)
        self._remember(R, idx, metric, float(d.max(initial=0.0)))
        if quick:
            low = float((d - self.rho).max(initial=0.0))
            if low > tol:
                return low
        need = np.flatnonzero(d > floor)
        if len(need) == 0:
            return float(d.max(initial=0.0))
        need = need[np.argsort(-d[need], kind="stable")]
        head, rest = need[:64], need[64:]
        d[head] = np.minimum(d[head], self._to_surface(P[head], j[head]))
        worst_head = float(d[head].max())
        if worst_head > tol or len(rest) == 0:
            return float(d.max(initial=0.0)) if worst_head <= tol else worst_head
        # The rest only matter where they can beat the largest figure so far (each point's
        # figure is min(d, exact distance); see :meth:`_largest`).
        settled = float(np.delete(d, rest).max(initial=0.0))
        return self._largest(P[rest], j[rest], d[rest], settled)

    def max_distance(self, R: np.ndarray, idx: np.ndarray, metric: Metric, below: float = 0.0,
                     stop: float = np.inf) -> float:
        """The exact largest distance (mm) from ``vertices[idx] @ R.T`` to the mesh.

        Only the points that can hold the largest distance are refined: a point's distance lies
        between its nearest-sample distance ``d`` and ``d - rho``, so a point whose ``d`` is below
        the largest ``d - rho``, or below the exact largest distance of the 500 points with the
        largest ``d`` (measured first), cannot be the farthest.

        Args:
            below: where every ``d`` is at most this (mm), their largest is returned unrefined:
                an upper bound, for turns that only need to be known to pass ``below``
                (also from a remembered turn, :meth:`_known_max`).
            stop: return as soon as some point is known to be at least this far (the figure is
                then a lower bound, at least ``stop``), for turns that only need to be known to fail.
        """
        known = self._known_max(R, idx, metric)
        if known is not None and (metric == "vertex" or known <= below):  # queried before: the figure is known
            return known
        P = self.vertices[idx] @ R.T
        if metric == "vertex":
            return self._remember(R, idx, metric, float(self._nearest(P, self.vtree)[0].max(initial=0.0)))
        d, j = self._turn_nearest(R, idx, P)
        if len(d) == 0:
            return 0.0
        if self._remember(R, idx, metric, float(d.max())) <= below:
            return float(d.max())
        low = float((d - self.rho).max())
        if low >= stop:
            return low
        if len(d) > 4 * _SCREEN_POINTS:  # the exact figure of the farthest-looking points bounds the rest from below
            sub = np.argpartition(-d, _SCREEN_POINTS)[:_SCREEN_POINTS]
            low = max(low, float(self._to_surface(P[sub], j[sub]).max()))
        need = np.flatnonzero(d >= low)
        return self._largest(P[need], j[need], np.full(len(need), np.inf), low, stop)

    def _turn_nearest(self, R: np.ndarray, idx: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`_nearest` of ``P = vertices[idx] @ R.T`` in the sample tree; over all vertices
        the last 16 turns' answers are kept (a sweep measures its first detection's turns again,
        at another tolerance, and the same turn gives the same answer).

        Returns:
            ``(d, j)`` (copies: callers refine ``d`` in place).
        """
        if idx is not self.all:
            return self._nearest(P, self.stree)
        key = np.ascontiguousarray(R, dtype=np.float64).tobytes()
        hit = self._recent.pop(key, None)
        if hit is None:
            hit = self._nearest(P, self.stree)
            if len(self._recent) >= _RECENT_TURNS:
                self._recent.pop(next(iter(self._recent)))  # the oldest
        self._recent[key] = hit
        return hit[0].copy(), hit[1].copy()

    def _nearest(self, P: np.ndarray, tree: cKDTree) -> tuple[np.ndarray, np.ndarray]:
        """``tree.query(P)`` (the tree's samples begin with the vertices): a point that lands on a
        vertex (within 1e-9 of the radius, as every vertex under a symmetry does) is matched by
        its grid cell instead of a tree search; the others are searched.

        Returns:
            ``(d, j)``: each point's distance to its nearest sample and that sample's index.
        """
        if len(P) < 4 * _SCREEN_POINTS or self.radius <= 0:
            return tree.query(P)
        # Most of 64 points miss: not a symmetry (a noisy mesh, a test turn), search the tree.  A
        # symmetry's misses are scattered (a few per 64), so they alone go to the tree below.
        if len(self._cell_match(P[:64])[2]) > _GATE_MISSES:
            return tree.query(P)
        d, v, miss = self._cell_match(P)
        if len(miss):
            d[miss], v[miss] = tree.query(P[miss])
        return d, v

    def _cell_match(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Turned points matched to vertices by grid cell (:meth:`_nearest`).

        Returns:
            ``(d, v, misses)``: each point's distance to the vertex found in its cell, that
            vertex, and the indices of the points with none within 1e-9 of the radius.
        """
        keys, verts, q = self._vertex_cells
        pk = _cell_keys(P, q)
        at = np.minimum(np.searchsorted(keys, pk), len(keys) - 1)
        v = verts[at]
        d = np.sqrt(((P - self.vertices[v]) ** 2).sum(axis=1))
        return d, v, np.flatnonzero((keys[at] != pk) | (d > _COINCIDE * self.radius))  # keys[at]: the cell of v

    @cached_property
    def _vertex_cells(self) -> tuple[np.ndarray, np.ndarray, float]:
        """The vertices by grid cell (a 1e-6-of-the-radius grid).

        Returns:
            ``(sorted cell keys, the vertex of each, cell size)``.
        """
        q = _CELL * self.radius
        keys = _cell_keys(self.vertices, q)
        order = np.argsort(keys, kind="stable")
        return keys[order], order, q

    def _known_max(self, R: np.ndarray, idx: np.ndarray, metric: Metric) -> float | None:
        """The largest nearest-sample distance over all vertices of the turn ``R``, or an upper
        bound of it, from a turn queried before (None if none is near enough).

        The same turn gives the figure itself.  For the surface metric a turn ``R0`` within
        ``e = |R - R0|`` (Frobenius, at most 1e-9) of ``R`` gives the bound ``d0 + e radius``:
        each turned vertex moves by at most ``e |p|`` (a group element found by closure repeats
        a turn measured about the same axis up to rounding).

        Returns:
            The figure or bound (mm), or None.
        """
        if idx is not self.all or metric not in self._memory:
            return None
        Rs, ds = self._memory[metric]
        gap = np.sqrt(((np.asarray(Rs) - R) ** 2).sum(axis=(1, 2)))
        i = int(np.argmin(gap))
        if gap[i] == 0.0:
            return ds[i]
        if metric == "surface" and gap[i] <= _NEAR_TURN:
            return ds[i] + float(gap[i]) * self.radius
        return None

    def _remember(self, R: np.ndarray, idx: np.ndarray, metric: Metric, d_max: float) -> float:
        """Keep a turn's largest nearest-sample distance over all vertices (a sweep measures a
        detection's own group elements again, and a detection's final check repeats its axes'
        turns).

        Args:
            R, idx, metric: the turn and points measured (kept only for all vertices).
            d_max: their largest nearest-sample distance (mm).

        Returns:
            ``d_max``.
        """
        if idx is self.all:
            Rs, ds = self._memory.setdefault(metric, ([], []))
            Rs.append(np.array(R, dtype=np.float64))
            ds.append(d_max)
        return d_max

    def _largest(self, P: np.ndarray, nearest_sample: np.ndarray, upper: np.ndarray, low: float,
                 stop: float = np.inf) -> float:
        """``max(low, largest min(upper, exact distance))`` over the points, exact.

        A point's distance to one nearby triangle (:meth:`_beyond`) and its first guess
        (:meth:`_first_guess`) are attained distances, so bounds of its exact one from above:
        only the points whose bound exceeds the largest exact figure so far get the first guess
        and then the exact pass, the largest bounds first (on a finely faceted mesh the guess is
        nearly always the answer, so few do).

        Args:
            upper: a known upper bound of each point's figure (it is also the figure where smaller).
            low: a figure already reached.
            stop: return as soon as a figure of at least this is reached (then a lower bound).

        Returns:
            The figure (mm).
        """
        best = low
        for s in range(0, len(P), _CHUNK):
            keep = s + self._beyond(P[s : s + _CHUNK], upper[s : s + _CHUNK], best)
            if len(keep) == 0 or best >= stop:
                continue
            Q, up = P[keep], upper[keep]
            near = None if self.sample_tri is None else self.sample_tri[nearest_sample[keep]]
            guess = self._first_guess(Q, near)
            u = np.minimum(guess.d, up)
            order = np.argsort(-u, kind="stable")
            start, size = 0, 256
            while start < len(order) and best < stop:
                blk = order[start : start + size]
                blk = blk[u[blk] > best]
                if len(blk) == 0:
                    break
                e = self._exact_pass(Q[blk], guess.take(blk))[1]
                best = max(best, float(np.minimum(e, up[blk]).max()))
                start, size = start + size, 4 * size
        return best

    def _to_surface(self, P: np.ndarray, nearest_sample: np.ndarray) -> np.ndarray:
        """Distance from each point to the surface (see :meth:`_closest`)."""
        return self._closest(P, nearest_sample)[1]

    def _closest(self, P: np.ndarray, nearest_sample: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact closest surface points and their distances (``(n, 3)``, ``(n,)``).

        A first guess (the best over the triangles of the nearest triangle centres and of the
        nearest sample) is an attained distance ``d``, so an upper bound; then every triangle
        whose bounding sphere comes within ``d`` of the point is measured too (the spheres are
        searched per size class, so a few long slivers do not widen the search for the small
        triangles), which makes the answer exact whatever the triangle shapes.
        """
        pts_out = np.empty_like(P)
        out = np.empty(len(P))
        for s in range(0, len(P), _CHUNK):
            Q = P[s : s + _CHUNK]
            near = None if self.sample_tri is None else self.sample_tri[nearest_sample[s : s + _CHUNK]]
            pts_out[s : s + _CHUNK], out[s : s + _CHUNK] = self._exact_pass(Q, self._first_guess(Q, near, ring=True))
        return pts_out, out

    def _beyond(self, Q: np.ndarray, upper: np.ndarray, best: float) -> np.ndarray:
        """Indices of the points that can be farther than ``best`` from the surface: a cheap
        attained distance (to the triangle of the nearest triangle centre), and ``upper``,
        bound each point's distance from above (most points of a turn that misses by a little
        are settled by it, before the costlier first guess).

        Args:
            Q: ``(n, 3)`` points; upper: ``(n,)`` known upper bounds; best: a figure already reached.

        Returns:
            Indices into ``Q``.
        """
        if len(Q) == 0:
            return np.zeros(0, dtype=np.int64)
        from trimesh.triangles import closest_point

        _, tri = self.ctree.query(Q)
        bound = np.minimum(upper, np.linalg.norm(closest_point(self.triangles[tri], Q) - Q, axis=1))
        return np.flatnonzero(bound > best)

    def _first_guess(self, Q: np.ndarray, near: np.ndarray | None, ring: bool = False) -> _Guess:
        """Closest points over the triangles of the ``k`` nearest centres (and ``near``): an
        upper bound.

        With ``ring`` (every point goes on to the exact pass) and 128 points or more, one query
        fetches the 16 nearest centres, for the exact pass too (:meth:`_ring_pairs`); their first
        ``k`` are a ``k``-query's unless two of the first ``k + 1`` distances tie (then which
        comes first may differ): those points are queried for ``k`` alone.

        Returns:
            :class:`_Guess`.
        """
        from trimesh.triangles import closest_point

        n, F = len(Q), len(self.triangles)
        k = min(_REFINE_K, F)
        K = min(_RING_K, F) if ring and n >= _RING_POINTS else k
        dc, tri = self.ctree.query(Q, k=K)
        dc, tri = dc.reshape(n, K), tri.reshape(n, K)
        fetched = None
        if K > k:
            fetched = (dc.copy(), tri.copy())
            tied = np.flatnonzero((np.diff(dc[:, : k + 1], axis=1) == 0).any(axis=1))
            if len(tied):
                dk, tk = self.ctree.query(Q[tied], k=k)
                dc[tied, :k], tri[tied, :k] = dk.reshape(-1, k), tk.reshape(-1, k)
        reach = dc[:, k - 1].copy() if k < F else np.full(n, np.inf)
        tri = tri[:, :k]
        if near is not None:
            tri = np.concatenate([tri, near[:, None]], axis=1)
        kk = tri.shape[1]
        cp = closest_point(self.triangles[tri.ravel()], np.repeat(Q, kk, axis=0)).reshape(n, kk, 3)
        dist = np.linalg.norm(cp - Q[:, None], axis=2)
        best = dist.argmin(axis=1)
        rows = np.arange(n)
        return _Guess(cp[rows, best], dist[rows, best], reach, tri, fetched)

    def _exact_pass(self, Q: np.ndarray, guess: _Guess) -> tuple[np.ndarray, np.ndarray]:
        """Improve the first guess over every triangle whose bounding sphere is within ``d`` of its
        point (beyond the ``reach`` of the first guess): exact closest points and distances.

        For 128 points or more the candidates come from the 16 nearest centres where those hold
        all of them (the 16th farther than ``d`` plus the largest triangle radius: one k-nearest
        query, cheaper than the spheres' search), else from :meth:`_sphere_pairs`.  Both give the
        same candidates and so the same answer (the nearest, where strictly nearer than ``d``)
        wherever the nearest is unique; where two tie, the spheres' order decides, as it always
        did, so those points search the spheres.
        """
        slack = self._slack(guess.d)
        covered = np.zeros(len(Q), dtype=bool)
        cp, d, tied = guess.cp, guess.d, np.zeros(0, dtype=np.int64)
        if len(Q) >= _RING_POINTS:
            pi, ti, covered = self._ring_pairs(Q, guess, slack)  # the guess's own 16, or a query now
            cp, d, tied = self._improve(Q, guess.cp, guess.d, pi, ti, guess.tried)
        ball = np.union1d(np.flatnonzero(~covered), tied)
        if len(ball) == len(Q):
            pi, ti = self._sphere_pairs(Q, guess.d, guess.reach)
            return self._improve(Q, guess.cp, guess.d, pi, ti, guess.tried)[:2]
        if len(ball):
            g = guess.take(ball)
            pi, ti = self._sphere_pairs(Q[ball], g.d, g.reach)
            cp[ball], d[ball] = self._improve(Q[ball], g.cp, g.d, pi, ti, g.tried)[:2]
        return cp, d

    def _improve(self, Q: np.ndarray, cp: np.ndarray, d: np.ndarray, pi: np.ndarray, ti: np.ndarray,
                 tried: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(cp, d)`` (copies) improved over the candidate ``(point, triangle)`` pairs: per point the
        nearest candidate (the first of equals, in the pairs' order) where strictly nearer than ``d``.

        The first guess's own triangles (``tried``, per point) are not measured again: ``d`` is
        already their smallest distance, so the answer is the same (about nine in ten of a fine
        mesh's sphere candidates are such repeats).

        Returns:
            ``(cp, d, tied)``: ``tied`` the points improved where two candidates tie for nearest.
        """
        from trimesh.triangles import closest_point

        cp, d = cp.copy(), d.copy()
        fresh = ~(tried[pi] == ti[:, None]).any(axis=1)
        pi, ti = pi[fresh], ti[fresh]
        if len(pi) == 0:
            return cp, d, np.zeros(0, dtype=np.int64)
        c = closest_point(self.triangles[ti], Q[pi])
        dist = np.linalg.norm(c - Q[pi], axis=1)
        order = np.lexsort((dist, pi))  # per point, the nearest first
        pi, dist, c = pi[order], dist[order], c[order]
        first = np.flatnonzero(np.r_[True, pi[1:] != pi[:-1]])
        p, best, bc = pi[first], dist[first], c[first]
        nxt = np.minimum(first + 1, len(pi) - 1)
        tie = (nxt > first) & (pi[nxt] == p) & (dist[nxt] == best)
        better = best < d[p]
        cp[p[better]], d[p[better]] = bc[better], best[better]
        return cp, d, p[better & tie]

    def _ring_pairs(self, Q: np.ndarray, guess: _Guess, slack: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The candidate pairs of :meth:`_sphere_pairs` from the 16 nearest centres, for the points
        whose candidates all lie among them (every centre not fetched is farther than ``d`` plus
        the largest triangle radius, or every triangle was fetched).

        Returns:
            ``(point, triangle, covered)``: index arrays, and which points they cover.
        """
        n, F = len(Q), len(self.triangles)
        K = min(_RING_K, F)
        if guess.fetched is not None:
            dc, tri = guess.fetched
        else:
            dc, tri = self.ctree.query(Q, k=K)
            dc, tri = dc.reshape(n, K), tri.reshape(n, K)
        covered = np.ones(n, dtype=bool) if K == F else dc[:, -1] > (slack + self._largest_radius) * (1.0 + 1e-9)
        rows = np.flatnonzero(covered)
        pi, ti = np.repeat(rows, K), tri[rows].ravel()
        keep = slack[pi] + self._class_radius[ti] > guess.reach[pi]  # a size class the spheres' search asks
        pi, ti = pi[keep], ti[keep]
        keep = self._may_hold(Q, pi, ti, slack)
        return pi[keep], ti[keep], covered

    def _may_hold(self, Q: np.ndarray, pi: np.ndarray, ti: np.ndarray, slack: np.ndarray) -> np.ndarray:
        """Which ``(point, triangle)`` pairs may hold a triangle point within ``slack`` of the point
        (``(m,)`` bool): those whose bounding sphere and plane both come that near.  A triangle is
        no nearer than its plane less its corners' own rounding off it, and a cone's long slivers
        pass the sphere test for much of the mesh."""
        q = Q[pi]
        keep = np.linalg.norm(q - self.centres[ti], axis=1) - self.tri_radius[ti] <= slack[pi]
        plane = np.abs(np.einsum("pi,pi->p", q, self._unit_normals[ti]) - self._plane_offsets[ti])
        return keep & (plane - self._plane_thickness[ti] <= slack[pi])

    def _slack(self, d: np.ndarray) -> np.ndarray:
        """``d`` widened by rounding's reach, for the sphere and plane tests."""
        return d * (1.0 + 1e-9) + 1e-12 * max(self.radius, 1e-300)

    @cached_property
    def _unit_normals(self) -> np.ndarray:
        """``(F, 3)`` unit normal of each triangle (zero for a degenerate one: its plane test
        then passes every point)."""
        n = np.cross(self.triangles[:, 1] - self.triangles[:, 0], self.triangles[:, 2] - self.triangles[:, 0])
        norm = np.linalg.norm(n, axis=1, keepdims=True)
        return np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)

    @cached_property
    def _plane_offsets(self) -> np.ndarray:
        """``(F,)`` each triangle's plane offset along its unit normal (the centre's), mm."""
        return np.einsum("fi,fi->f", self._unit_normals, self.centres)

    @cached_property
    def _plane_thickness(self) -> np.ndarray:
        """``(F,)`` the largest distance of a triangle's corners from its computed plane, mm: for
        any unit vector, a point's plane distance less this bounds its distance to the triangle
        from below, however rounded the normal of a near-degenerate triangle is."""
        off = np.einsum("fki,fi->fk", self.triangles, self._unit_normals) - self._plane_offsets[:, None]
        return np.abs(off).max(axis=1)

    @cached_property
    def _class_radius(self) -> np.ndarray:
        """``(F,)`` the largest bounding-sphere radius of each triangle's size class."""
        out = np.zeros(len(self.triangles))
        for _, members, rmax in self.size_classes:
            out[members] = rmax
        return out

    @cached_property
    def _largest_radius(self) -> float:
        """The largest bounding-sphere radius of any triangle (mm)."""
        return float(self.tri_radius.max(initial=0.0))

    def _sphere_pairs(self, Q: np.ndarray, d: np.ndarray, reach: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(point, triangle)`` index pairs with ``|q - centre| - radius <= d`` (a necessary
        condition for the triangle to hold a point within ``d`` of ``q``).  A size class whose
        largest radius ``r`` has ``reach - r >= d`` for a point adds nothing for it: its
        triangles outside the first guess have centres at least ``reach`` away."""
        pis, tis = [], []
        slack = self._slack(d)
        for tree, members, rmax in self.size_classes:
            ask = np.flatnonzero(slack + rmax > reach)
            if len(ask) == 0:
                continue
            hits = tree.query_ball_point(Q[ask], slack[ask] + rmax, return_sorted=False)
            counts = np.fromiter(map(len, hits), dtype=np.int64, count=len(hits))
            if counts.sum() == 0:
                continue
            flat = np.fromiter(itertools.chain.from_iterable(hits), dtype=np.int64, count=int(counts.sum()))
            pi = np.repeat(ask, counts)
            ti = members[flat]
            keep = self._may_hold(Q, pi, ti, slack)
            pis.append(pi[keep])
            tis.append(ti[keep])
        if not pis:
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        return np.concatenate(pis), np.concatenate(tis)

    @cached_property
    def size_classes(self) -> list[tuple[cKDTree, np.ndarray, float]]:
        """Triangle centres in trees by bounding-sphere radius (factors of 4 apart): ``(tree,
        triangle indices, largest radius)`` per class."""
        r = self.tri_radius
        if len(r) == 0:
            return []
        base = max(float(np.median(r)), 1e-300)
        cls = np.clip(np.floor(np.log(np.maximum(r, base) / base) / np.log(4.0)), 0, 60).astype(np.int64)
        out = []
        for c in np.unique(cls):
            members = np.flatnonzero(cls == c)
            out.append((cKDTree(self.centres[members]), members, float(r[members].max())))
        return out

    @cached_property
    def tri_radius(self) -> np.ndarray:
        """``(F,)`` radius of each triangle's bounding sphere about its centre (mm)."""
        return np.linalg.norm(self.triangles - self.centres[:, None], axis=2).max(axis=1)

    def closest(self, P: np.ndarray, metric: Metric) -> np.ndarray:
        """The nearest point of the original mesh to each of ``(n, 3)`` points: on the surface,
        or (``vertex``) the nearest vertex."""
        if metric == "vertex":
            return self.vertices[self.vtree.query(P)[1]]
        _, j = self.stree.query(P)
        return self._closest(P, j)[0]


class _Guess(NamedTuple):
    """A first guess of the closest surface points (:meth:`MeshSurface._first_guess`), per point.

    Attributes:
        cp, d: the closest point and distance so far (an upper bound).
        reach: the ``k``-th nearest centre's distance (every other centre is at least that far).
        tried: ``(n, k)`` or ``(n, k + 1)`` the triangles measured.
        fetched: ``((n, 16), (n, 16))`` the 16 nearest centres' distances and triangles, where
            the first guess's query fetched them (:meth:`MeshSurface._ring_pairs`).
    """

    cp: np.ndarray
    d: np.ndarray
    reach: np.ndarray
    tried: np.ndarray
    fetched: tuple[np.ndarray, np.ndarray] | None = None

    def take(self, idx: np.ndarray) -> _Guess:
        """The guess of the points ``idx``."""
        fetched = None if self.fetched is None else (self.fetched[0][idx], self.fetched[1][idx])
        return _Guess(self.cp[idx], self.d[idx], self.reach[idx], self.tried[idx], fetched)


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
    # A triangle gets about (edge / s)^2 / 2 points whatever its area: needles and zero-area
    # triangles with long edges would ask for billions, so about 64 budgets at most (slivers
    # up to 1:128 are spaced by their area alone).
    s = max(s, float(np.sqrt((edges**2).sum() / (128.0 * _SAMPLE_BUDGET))))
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


def _cell_keys(P: np.ndarray, q: float) -> np.ndarray:
    """One int64 per point naming its cell of a grid of spacing ``q`` (21 bits an axis: the
    points lie within ``2**20 q`` of the centre, as every turned vertex does for ``q`` 1e-6 of
    the radius).

    Returns:
        ``(n,)`` int64 keys.
    """
    # Cells centred on the grid points: a coordinate of exactly 0 (many a mesh's vertices lie on
    # the coordinate planes) is then mid-cell, not on a border a turn's rounding crosses.
    c = np.clip(np.floor(P / q + 0.5).astype(np.int64) + (1 << 20), 0, (1 << 21) - 1)
    return (c[:, 0] << 42) | (c[:, 1] << 21) | c[:, 2]


def _vertex_triangles(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """One triangle touching each vertex (0 for an unused vertex)."""
    out = np.zeros(n_vertices, dtype=np.int64)
    out[faces[::-1].ravel()] = np.repeat(np.arange(len(faces))[::-1], 3)
    return out
