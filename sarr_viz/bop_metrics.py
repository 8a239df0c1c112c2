"""BOP's pose errors: MSSD, MSPD (with the full symmetry group, exact for continuous axes) and VSD.

Pure numpy on arrays (no files, no renderer); :mod:`sarr_viz.bop_eval` reads a BOP dataset,
renders the depth images VSD needs and scores AR_VSD / AR_MSSD / AR_MSPD with these.

Conventions (BOP): a pose ``(R, t)`` maps model to camera coordinates, ``x_cam = R x + t``,
``t`` in mm; ``K`` is a pinhole matrix with pixel centres at integer coordinates; depth
images hold camera-frame z in mm, 0 where nothing was measured.

* A model's symmetries are a :class:`SymmetrySet`: every transform ``x -> c + S (x - c)``
  with ``S`` in the rotation group and ``c`` the point the symmetries keep fixed.  A finite
  group is listed in full; a continuous axis ``u`` (``Cinf``/``Dinf``) is kept as an axis,
  ``S = turn(u, phi) h`` over the coset representatives ``h``, never discretised.
* **MSSD** = ``min_S max_x |(R_e x + t_e) - (R_g S x + t_g)|`` (mm).  The distance is the norm
  of an affine function of ``x``, so its maximum over the model is reached at a vertex of the
  convex hull: only those points are used (the same value, fewer points).  For a continuous
  axis, the squared distance of every point is ``A + B cos(phi) + C sin(phi)``; the minimum
  over ``phi`` of their maximum is found by a scan of :data:`N_SCAN` angles, golden-section
  refinement around the best :data:`N_REFINE` scan minima, and the closed-form angle that
  minimises the sum of squares (exact 0 for a pure turn about the axis).  The result is never
  above a discretisation's value up to the refinement's tolerance (1e-7 rad).
* **MSPD** = the same with image projections (px), over all model points; the same scan and
  refinement on the projected distance.
* ``SO3`` (a sphere): MSSD is the distance of the two centres, exactly; MSPD takes
  ``S = R_g^T R_e`` (the projections of the two centred models then coincide up to the shift).
* **VSD** (``'step'`` cost, BOP-19 visibility: a pixel without measured depth counts as
  visible) from the test depth and the depths rendered at the estimated and GT poses, for
  all ``taus`` at once.  Distances are compared in the toolkit's float precision (float32
  visibility test), so the value equals the BOP toolkit's given the same renders.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal, Mapping, Sequence

import numpy as np

from .groups import RotationGroup, group_from_bop

__all__ = [
    "VSD_TAUS",
    "VSD_DELTAS_MM",
    "VSD_DELTA_DEFAULT_MM",
    "MSSD_THRESHOLDS",
    "MSPD_THRESHOLDS_PX",
    "N_SCAN",
    "N_REFINE",
    "SymmetrySet",
    "listed_entry",
    "hull_points",
    "mssd",
    "mspd",
    "depth_to_distance",
    "vsd",
]

VSD_TAUS: tuple[float, ...] = tuple(float(v) for v in np.arange(0.05, 0.51, 0.05))
"""BOP-19's misalignment tolerances (fractions of the diameter), also the VSD thresholds."""
MSSD_THRESHOLDS: tuple[float, ...] = VSD_TAUS
"""MSSD correctness thresholds, fractions of the object diameter."""
MSPD_THRESHOLDS_PX: tuple[float, ...] = tuple(float(v) for v in np.arange(5, 51, 5))
"""MSPD correctness thresholds in px at an image width of 640 (scaled by ``640 / width``)."""
VSD_DELTAS_MM: dict[str, float] = {
    "hb": 15.0, "icbin": 15.0, "icmi": 15.0, "itodd": 5.0, "lm": 15.0, "lmo": 15.0, "ruapc": 15.0,
    "tless": 15.0, "tudl": 15.0, "tyol": 15.0, "ycbv": 15.0, "hope": 15.0,
}
"""BOP-19's VSD visibility tolerance per dataset (mm)."""
VSD_DELTA_DEFAULT_MM = 15.0

N_SCAN = 72
"""Angles of the scan of a continuous axis (5 deg apart)."""
N_REFINE = 2
"""Scan minima refined by golden-section search."""
_GOLDEN_STEPS = 32
_CHUNK = 1 << 21  # floats per temporary
_SCAN_CHUNK = 1 << 18  # floats per temporary of a continuous axis's scan (measured best: 1.5-3x faster than 2M)
_VSD_CHUNK = 1 << 19  # floats per temporary of VSD, a few images (measured: 2M made the 5,100-pair benchmark ~1.3x slower)


@dataclass(frozen=True)
class SymmetrySet:
    """A model's symmetry transforms ``x -> c + S (x - c)``.

    Attributes:
        S: ``(K, 3, 3)``: all rotations of a finite group (identity first), or the coset
            representatives ``h`` of a continuous one (``S = turn(axis, phi) h``).
        center: ``(3,)`` the point every symmetry keeps fixed (mm, model frame).
        axis: ``(3,)`` unit continuous axis through ``center``, or None.
        so3: every rotation about ``center`` (a sphere).
    """

    S: np.ndarray
    center: np.ndarray
    axis: np.ndarray | None = None
    so3: bool = False

    @classmethod
    def from_group(cls, group: RotationGroup, center: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0)) -> SymmetrySet:
        """The transforms of a rotation group about ``center`` (mm)."""
        c = np.asarray(center, dtype=np.float64).reshape(3)
        axis = None if group.axis is None else np.asarray(group.axis, np.float64) / np.linalg.norm(group.axis)
        return cls(np.asarray(group.elements, np.float64), c, axis, group.is_so3)

    @classmethod
    def from_bop(cls, entry: Mapping[str, Any], source: str = "<models_info>") -> SymmetrySet:
        """The full group of a ``models_info`` entry (:func:`~sarr_viz.groups.group_from_bop`, closed),
        about the point its listed ``[R|t]`` and axis offsets keep fixed (least squares).

        Raises:
            InputError: a malformed entry, naming ``source`` and the field.
        """
        plain = listed_entry(entry)
        return cls.from_group(group_from_bop(plain, source), _fixed_point(plain))

    @property
    def n_transforms(self) -> int:
        """``K``: the transforms listed (coset representatives for a continuous axis)."""
        return int(len(self.S))


def listed_entry(entry: Mapping[str, Any]) -> dict[str, Any]:
    """A ``models_info`` entry with its symmetries as JSON lists (``read_models_info`` gives
    arrays; :func:`~sarr_viz.groups.group_from_bop` reads lists)."""
    plain = dict(entry)
    if isinstance(plain.get("symmetries_discrete"), np.ndarray):
        plain["symmetries_discrete"] = [m.reshape(16).tolist() for m in plain["symmetries_discrete"]]
    if plain.get("symmetries_continuous"):
        plain["symmetries_continuous"] = [{k: np.asarray(v, np.float64).tolist() for k, v in c.items()}
                                          for c in plain["symmetries_continuous"]]
    return plain


def _fixed_point(entry: Mapping[str, Any]) -> np.ndarray:
    """The point ``c`` with ``(I - R) c = t`` for every listed ``[R|t]`` and ``c`` on every axis line."""
    rows, rhs = [], []
    for m in entry.get("symmetries_discrete", []) or []:
        T = np.asarray(m, np.float64).reshape(4, 4)
        rows.append(np.eye(3) - T[:3, :3])
        rhs.append(T[:3, 3])
    for s in entry.get("symmetries_continuous", []) or []:
        u = np.asarray(s["axis"], np.float64).reshape(3)
        P = np.eye(3) - np.outer(u, u) / float(u @ u)
        rows.append(P)
        rhs.append(P @ np.asarray(s.get("offset", (0.0, 0.0, 0.0)), np.float64).reshape(3))
    if not rows:
        return np.zeros(3)
    c, *_ = np.linalg.lstsq(np.concatenate(rows), np.concatenate(rhs), rcond=None)
    return c


def hull_points(points: np.ndarray) -> np.ndarray:
    """The vertices of the convex hull of ``(N, 3)`` points (all of them where flat or tiny).

    MSSD's maximum over the model is reached at one of them (the distance is convex in ``x``).
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(pts) < 5:
        return pts
    from scipy.spatial import ConvexHull, QhullError

    try:
        return pts[np.sort(ConvexHull(pts).vertices)]
    except (QhullError, ValueError):  # flat or degenerate: every point
        return pts


def _poses(R_e: Any, t_e: Any, R_g: Any, t_g: Any) -> tuple[np.ndarray, ...]:
    Re, Rg = np.asarray(R_e, np.float64), np.asarray(R_g, np.float64)
    te, tg = np.asarray(t_e, np.float64), np.asarray(t_g, np.float64)
    if Re.shape[-2:] != (3, 3) or Rg.shape[-2:] != (3, 3) or te.shape[-1:] != (3,) or tg.shape[-1:] != (3,):
        raise ValueError(f"expected (I, 3, 3) rotations and (I, 3) translations, got shapes {Re.shape}, {te.shape}, {Rg.shape}, {tg.shape}")
    n = np.broadcast_shapes(Re.shape[:-2], te.shape[:-1], Rg.shape[:-2], tg.shape[:-1])
    if len(n) != 1:
        raise ValueError(f"expected one batch dimension (I, ...), got batch shape {n}")
    return (np.broadcast_to(Re, (*n, 3, 3)), np.broadcast_to(te, (*n, 3)), np.broadcast_to(Rg, (*n, 3, 3)), np.broadcast_to(tg, (*n, 3)))


def _chunks(n: int, per_item: int, budget: int = _CHUNK) -> list[slice]:
    """Slices of ``n`` items, each about ``budget`` floats of ``per_item`` each."""
    step = max(1, budget // max(per_item, 1))
    return [slice(i, min(i + step, n)) for i in range(0, n, step)]


def _golden_min(f: Any, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Golden-section minimum of ``f(phi (...)) -> (...)`` on per-item brackets ``[lo, hi]``."""
    g = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = lo.copy(), hi.copy()
    x1, x2 = b - g * (b - a), a + g * (b - a)
    f1, f2 = f(x1), f(x2)
    for _ in range(_GOLDEN_STEPS):
        left = f1 < f2  # the minimum is in [a, x2]: x2 <- x1, new x1; else in [x1, b]: x1 <- x2, new x2
        a, b = np.where(left, a, x1), np.where(left, x2, b)
        x1, x2, f1, f2 = np.where(left, b - g * (b - a), x2), np.where(left, x1, a + g * (b - a)), np.where(left, f1, f2), np.where(left, f1, f2)
        fn = f(np.where(left, x1, x2))
        f1, f2 = np.where(left, fn, f1), np.where(left, f2, fn)
    best = np.where(f1 < f2, x1, x2)
    return best, np.minimum(f1, f2)


def _continuous_min(f: Any, extra: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """``min_phi f(phi)`` for ``f: (..., ) angles -> (...)`` values: scan, refine, closed-form guesses.

    Args:
        f: the objective, batched over ``shape``.
        extra: ``(E, *shape)`` angles to try as well (closed-form candidates).
        shape: the batch shape.
    """
    h = 2.0 * math.pi / N_SCAN
    scan = np.stack([f(np.full(shape, k * h)) for k in range(N_SCAN)])  # (N_SCAN, *shape)
    best = scan.min(axis=0)
    # Local minima of the scan (cyclic), best first: refine each in its two neighbouring steps.
    local = (scan <= np.roll(scan, 1, axis=0)) & (scan <= np.roll(scan, -1, axis=0))
    ranked = np.argsort(np.where(local, scan, np.inf), axis=0, kind="stable")[:N_REFINE]
    for k in ranked:
        phi = k * h
        _, val = _golden_min(f, phi - h, phi + h)
        best = np.minimum(best, val)
    for phi in extra:
        best = np.minimum(best, f(phi))
    return best


def _model_terms(pts: np.ndarray, sym: SymmetrySet) -> np.ndarray:
    """``z = S (x - c)``: ``(K, N, 3)`` the model under each listed transform, about ``c``."""
    return np.einsum("kij,nj->kni", sym.S, pts - sym.center)


def _mssd_chunk(Re: np.ndarray, te: np.ndarray, Rg: np.ndarray, tg: np.ndarray, pts: np.ndarray, sym: SymmetrySet) -> np.ndarray:
    c = sym.center
    # a = R_g^T (R_e x + t_e - t_g) - c: the estimate in the GT model frame, about c.
    M = np.einsum("iba,ibc->iac", Rg, Re)
    a = np.einsum("iac,nc->ina", M, pts) + (np.einsum("iba,ib->ia", Rg, te - tg) - c)[:, None, :]
    if sym.so3:
        # The best rotation about c is R_g^T R_e: every point then differs by the same vector.
        return np.linalg.norm(a[:, 0] - np.einsum("iac,c->ia", M, pts[0] - c), axis=-1)
    z = _model_terms(pts, sym)  # (K, N, 3)
    if sym.axis is None:
        d = a[:, None] - z[None]
        return np.sqrt(np.einsum("iknc,iknc->ikn", d, d).max(axis=-1)).min(axis=-1)
    u = sym.axis
    ua, uz = a @ u, z @ u  # (I, N), (K, N)
    az = np.einsum("inc,knc->ikn", a, z)
    cross = np.cross(u, z)  # (K, N, 3)
    A = (np.einsum("inc,inc->in", a, a)[:, None] + np.einsum("knc,knc->kn", z, z)[None]
         - 2.0 * ua[:, None] * uz[None])
    B = -2.0 * (az - ua[:, None] * uz[None])
    C = -2.0 * np.einsum("inc,knc->ikn", a, cross)

    buf = np.empty((2, *A.shape))

    def f(phi: np.ndarray) -> np.ndarray:
        # A + B cos + C sin, in place (the same operations in the same order: the same bits).
        out = np.multiply(B, np.cos(phi)[..., None], out=buf[0])
        np.add(A, out, out=out)
        out += np.multiply(C, np.sin(phi)[..., None], out=buf[1])
        return out.max(axis=-1)

    # The angle minimising the sum of squares: exact where a pure turn matches the model.
    guess = np.arctan2(-C.sum(axis=-1), -B.sum(axis=-1))[None]
    return np.sqrt(np.maximum(_continuous_min(f, guess, A.shape[:2]), 0.0)).min(axis=-1)


def mssd(R_e: Any, t_e: Any, R_g: Any, t_g: Any, points: Any, sym: SymmetrySet, hull: bool = True) -> np.ndarray:
    """Maximum Symmetry-Aware Surface Distance (mm) of ``I`` estimates against their ground truths.

    Args:
        R_e, t_e: ``(I, 3, 3)`` and ``(I, 3)`` estimated poses (mm).
        R_g, t_g: ``(I, 3, 3)`` and ``(I, 3)`` ground-truth poses (broadcast against the estimates).
        points: ``(N, 3)`` model points (mm), e.g. the mesh vertices.
        sym: the model's :class:`SymmetrySet` (``SymmetrySet.from_bop(entry)``).
        hull: use only the convex hull's vertices (the same value; False for all points).

    Returns:
        ``(I,)`` float64 errors in mm; nan where a pose is not finite.
    """
    Re, te, Rg, tg = _poses(R_e, t_e, R_g, t_g)
    pts = np.asarray(points, np.float64).reshape(-1, 3)
    if hull:
        pts = hull_points(pts)
    out = np.full(len(Re), np.nan)
    ok = np.flatnonzero(np.isfinite(Re).all(axis=(1, 2)) & np.isfinite(te).all(axis=1) & np.isfinite(Rg).all(axis=(1, 2)) & np.isfinite(tg).all(axis=1))
    for s in _chunks(len(ok), 3 * sym.n_transforms * len(pts), _SCAN_CHUNK if sym.axis is not None else _CHUNK):
        i = ok[s]
        out[i] = _mssd_chunk(Re[i], te[i], Rg[i], tg[i], pts, sym)
    return out


def _turned(Q: list[np.ndarray], j: int, co: np.ndarray, si: np.ndarray, out: np.ndarray, tmp: np.ndarray) -> np.ndarray:
    """``Q[0][j] + co * Q[1][j] + si * Q[2][j]`` into ``out`` (``tmp``: scratch of its shape)."""
    np.multiply(co, Q[1][j], out=out)
    np.add(Q[0][j], out, out=out)
    np.multiply(si, Q[2][j], out=tmp)
    return np.add(out, tmp, out=out)


def _project(P: np.ndarray, K: np.ndarray) -> np.ndarray:
    """``(..., N, 3)`` camera points, ``(..., 3, 3)`` K (broadcast over ``...``) -> ``(..., N, 2)`` px."""
    q = np.einsum("...ab,...nb->...na", K, P)
    with np.errstate(divide="ignore", invalid="ignore"):
        return q[..., :2] / q[..., 2:3]


def _mspd_chunk(Re: np.ndarray, te: np.ndarray, Rg: np.ndarray, tg: np.ndarray, K: np.ndarray, pts: np.ndarray,
                sym: SymmetrySet) -> np.ndarray:
    c = sym.center
    p_est = _project(np.einsum("iab,nb->ina", Re, pts) + te[:, None], K)  # (I, N, 2)
    if sym.so3:
        g_pts = np.einsum("iab,nb->ina", Re, pts - c) + (np.einsum("iab,b->ia", Rg, c) + tg)[:, None]
        d = p_est - _project(g_pts, K)
        return np.sqrt(np.einsum("inc,inc->in", d, d).max(axis=-1))
    z = _model_terms(pts, sym)  # (K, N, 3)
    base = (np.einsum("iab,b->ia", Rg, c) + tg)[:, None, None]  # (I, 1, 1, 3)
    Kb = K[:, None]
    if sym.axis is None:
        d = p_est[:, None] - _project(np.einsum("iab,knb->ikna", Rg, z) + base, Kb)
        return np.sqrt(np.einsum("iknc,iknc->ikn", d, d).max(axis=-1)).min(axis=-1)
    u = sym.axis
    z_par = (z @ u)[..., None] * u
    # K (P0 + cos P1 + sin P2): the three terms in pixel-homogeneous coordinates, once, as
    # contiguous (I, K, N) planes; an evaluation is then a few elementwise operations.
    KR = np.einsum("iab,ibc->iac", K, Rg)
    Q = [np.moveaxis(np.einsum("iab,knb->ikna", KR, v) + w, -1, 0).copy()
         for v, w in ((z_par, np.einsum("iab,ib->ia", K, base[:, 0, 0])[:, None, None]), (z - z_par, 0.0), (np.cross(u, z), 0.0))]
    ex, ey = (np.ascontiguousarray(p_est[..., j])[:, None] for j in (0, 1))
    buf = np.empty((4, *Q[0].shape[1:]))

    def f(phi: np.ndarray) -> np.ndarray:
        # (ex - qx / qz)^2 + (ey - qy / qz)^2 with q = Q0 + cos Q1 + sin Q2, in place (the
        # same operations in the same order as the plain expression: the same bits).
        co, si = np.cos(phi)[..., None], np.sin(phi)[..., None]
        qz = _turned(Q, 2, co, si, buf[0], buf[1])
        d = []
        for j, e in ((0, ex), (1, ey)):
            q = _turned(Q, j, co, si, buf[2 + j], buf[1])
            np.divide(q, qz, out=q)
            np.subtract(e, q, out=q)
            d.append(np.multiply(q, q, out=q))
        return np.add(d[0], d[1], out=d[0]).max(axis=-1)

    # Closed-form guess: the angle best aligning the 3-D points (MSSD's sum of squares).
    a = np.einsum("iba,inb->ina", Rg, np.einsum("iab,nb->ina", Re, pts) + te[:, None] - tg[:, None]) - c
    B = -np.einsum("inc,knc->ik", a, z - z_par)
    C = -np.einsum("inc,knc->ik", a, np.cross(u, z))
    guess = np.arctan2(-C, -B)[None]
    return np.sqrt(np.maximum(_continuous_min(f, guess, Q[0].shape[1:3]), 0.0)).min(axis=-1)


def mspd(R_e: Any, t_e: Any, R_g: Any, t_g: Any, K: Any, points: Any, sym: SymmetrySet) -> np.ndarray:
    """Maximum Symmetry-Aware Projection Distance (px) of ``I`` estimates against their ground truths.

    Args:
        R_e, t_e, R_g, t_g: as for :func:`mssd`.
        K: ``(3, 3)`` or ``(I, 3, 3)`` intrinsics.
        points: ``(N, 3)`` model points (mm); all are used (projection is not convex).
        sym: the model's :class:`SymmetrySet`.

    Returns:
        ``(I,)`` float64 errors in px (not scaled to BOP's 640-px width); nan where a pose is
        not finite.
    """
    Re, te, Rg, tg = _poses(R_e, t_e, R_g, t_g)
    Ks = np.asarray(K, np.float64)
    if Ks.shape[-2:] != (3, 3):
        raise ValueError(f"K must be (3, 3) or (I, 3, 3), got shape {Ks.shape}")
    Ks = np.broadcast_to(Ks, (len(Re), 3, 3))
    pts = np.asarray(points, np.float64).reshape(-1, 3)
    out = np.full(len(Re), np.nan)
    ok = np.flatnonzero(np.isfinite(Re).all(axis=(1, 2)) & np.isfinite(te).all(axis=1) & np.isfinite(Rg).all(axis=(1, 2)) & np.isfinite(tg).all(axis=1))
    for s in _chunks(len(ok), 9 * sym.n_transforms * len(pts), _SCAN_CHUNK if sym.axis is not None else _CHUNK):
        i = ok[s]
        with np.errstate(invalid="ignore", over="ignore"):
            out[i] = _mspd_chunk(Re[i], te[i], Rg[i], tg[i], Ks[i], pts, sym)
    return out


def depth_to_distance(depth: np.ndarray, K: Any) -> np.ndarray:
    """Depth images (camera z, mm) -> distance images (distance from the camera centre, mm).

    Args:
        depth: ``(..., H, W)`` depth, 0 where missing.
        K: ``(3, 3)`` or ``(..., 3, 3)`` intrinsics.

    Returns:
        ``(..., H, W)`` float64, 0 where the depth is 0.
    """
    d = np.asarray(depth)
    Ks = np.asarray(K, np.float64)
    H, W = d.shape[-2:]
    fx, fy, cx, cy = Ks[..., 0, 0], Ks[..., 1, 1], Ks[..., 0, 2], Ks[..., 1, 2]
    ex = ((np.arange(W) - np.asarray(cx)[..., None]) / np.asarray(fx)[..., None])[..., None, :]
    ey = ((np.arange(H) - np.asarray(cy)[..., None]) / np.asarray(fy)[..., None])[..., :, None]
    return _ray_distance(ex, ey, d)


def _ray_distance(ex: np.ndarray, ey: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Distance (mm, float64) from the camera centre of depth ``d`` along rays ``(ex, ey, 1)``:
    the one formula of :func:`depth_to_distance` and :func:`_pixel_distances` (broadcast)."""
    return np.sqrt((ex * d) ** 2 + (ey * d) ** 2 + d.astype(np.float64) ** 2)


def _pixel_rays(K: np.ndarray, shape: tuple[int, int], row: np.ndarray, iy: np.ndarray, ix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``x / z`` and ``y / z`` of the rays through pixels ``(row, iy, ix)`` (as :func:`depth_to_distance` has them).

    Args:
        K: ``(I, 3, 3)`` intrinsics.
        shape: ``(H, W)`` of the images.
        row, iy, ix: ``(M,)`` the image, row and column of each pixel.

    Returns:
        ``(ex, ey)``, each ``(M,)`` float64: per image a table over the columns (rows), then a
        look-up (the same values as :func:`depth_to_distance`'s, fewer operations).
    """
    H, W = shape
    ex = (np.arange(W) - K[:, 0, 2, None]) / K[:, 0, 0, None]
    ey = (np.arange(H) - K[:, 1, 2, None]) / K[:, 1, 1, None]
    return ex.reshape(-1)[row * W + ix], ey.reshape(-1)[row * H + iy]


def _pixel_distances(depth: np.ndarray, flat: np.ndarray, ex: np.ndarray, ey: np.ndarray) -> np.ndarray:
    """:func:`depth_to_distance` at some pixels only: ``(M,)`` float64 distances (mm) of the
    pixels at ``flat`` (indices into ``depth`` raveled), whose rays are ``ex``, ``ey``
    (:func:`_pixel_rays`); the same operations, pixel by pixel, so the same values."""
    return _ray_distance(ex, ey, depth.reshape(-1)[flat])


def _visible(d_test: np.ndarray, d_model: np.ndarray, delta: float) -> np.ndarray:
    """BOP-19 visibility: the model is seen where it is not behind the scene by more than
    ``delta`` or where the scene has no depth (compared in float32, as the toolkit does)."""
    diff = d_model.astype(np.float32) - d_test.astype(np.float32, copy=False)  # (d_test may come as float32)
    return ((diff <= delta) | (d_test == 0)) & (d_model > 0)


def vsd(depth_test: Any, depth_est: Any, depth_gt: Any, K: Any, delta: float, diameter: Any,
        taus: Sequence[float] = VSD_TAUS, normalized_by_diameter: bool = True,
        cost: Literal["step", "tlinear"] = "step") -> np.ndarray:
    """Visible Surface Discrepancy of ``I`` estimates, for every tau.

    Args:
        depth_test: ``(I, H, W)`` measured depth (mm, 0 = missing) of each instance's image.
        depth_est, depth_gt: ``(I, H, W)`` depth of the model rendered at the estimated and
            the ground-truth pose (mm, 0 = background).
        K: ``(3, 3)`` or ``(I, 3, 3)`` intrinsics.
        delta: visibility tolerance (mm; :data:`VSD_DELTAS_MM`).
        diameter: the object diameter (mm), scalar or ``(I,)``.
        taus: misalignment tolerances (fractions of the diameter, or mm without normalising).
        normalized_by_diameter: divide the pixel distances by ``diameter`` (BOP-19: True).
        cost: ``"step"`` (BOP-19: a pixel costs 1 where its distance is at least tau) or
            ``"tlinear"`` (``min(1, dist / tau)``).

    Returns:
        ``(I, T)`` float64 errors in [0, 1]; 1 where neither model is visible.
    """
    dt, de, dg = (np.asarray(x) for x in (depth_test, depth_est, depth_gt))
    if dt.ndim != 3 or de.shape != dt.shape or dg.shape != dt.shape:
        raise ValueError(f"expected three (I, H, W) depth stacks of one shape, got {dt.shape}, {de.shape}, {dg.shape}")
    if cost not in ("step", "tlinear"):
        raise ValueError(f"cost must be 'step' or 'tlinear', got {cost!r}")
    n = len(dt)
    Ks = np.broadcast_to(np.asarray(K, np.float64), (n, 3, 3))
    diam = np.broadcast_to(np.asarray(diameter, np.float64), (n,))
    th = np.asarray(taus, np.float64)
    out = np.ones((n, len(th)))
    for s in _chunks(n, 8 * dt.shape[1] * dt.shape[2], _VSD_CHUNK):
        # Only pixels where a model is rendered can be visible (or cost anything): their
        # distances, 1-D, with the same operations per pixel as on whole images.
        flat = np.flatnonzero((de[s] > 0) | (dg[s] > 0))
        row, iy, ix = np.unravel_index(flat, de[s].shape)
        ex, ey = _pixel_rays(Ks[s], de.shape[1:], row, iy, ix)
        dist_t, dist_g, dist_e = (_pixel_distances(np.ascontiguousarray(x[s]), flat, ex, ey) for x in (dt, dg, de))
        t32 = dist_t.astype(np.float32)  # once for both visibility tests (the same comparisons)
        vis_g = _visible(t32, dist_g, delta)
        vis_e = _visible(t32, dist_e, delta) | (vis_g & (dist_e > 0))
        inter = vis_g & vis_e
        m = s.stop - s.start
        union = np.bincount(row[vis_g | vis_e], minlength=m)
        comp = union - np.bincount(row[inter], minlength=m)
        dists = np.abs(dist_g[inter] - dist_e[inter])
        row = row[inter]
        d = dists / diam[s][row] if normalized_by_diameter else dists
        costs: np.ndarray
        if cost == "step":
            # How many taus each pixel's distance reaches (d >= tau), then per tau the pixels
            # reaching it: a histogram per instance, summed from the top.
            reach = np.searchsorted(th, d, side="right")
            hist = np.bincount(row * (len(th) + 1) + reach, minlength=m * (len(th) + 1)).reshape(m, -1)
            costs = np.cumsum(hist[:, ::-1], axis=1)[:, ::-1][:, 1:]
        else:
            costs = np.zeros((m, len(th)))
            np.add.at(costs, row, np.minimum(d[:, None] / th, 1.0))
        with np.errstate(invalid="ignore", divide="ignore"):
            e = (costs + comp[:, None]) / union[:, None]
        out[s] = np.where(union[:, None] > 0, e, 1.0)
    return out
