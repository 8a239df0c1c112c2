"""The harmonic embedding ``h_G`` (SPEC §9): a unique, continuous rotation representation for every group.

For a rotation group ``G`` of an object (symmetries act on the right, SPEC §1: ``R`` and
``R @ g`` look the same) the embedding is

    h_G(R) = concat over components c of  s_c * f_c(R),  f_c(R) = sum_p w_p Y_l(R p)  (+ a ring term)

with real orthonormal spherical harmonics ``Y_l`` of band ``l`` (``2l + 1`` numbers; no
Condon-Shortley phase; order ``m = -l .. l``, ``m < 0`` the ``sin(|m| phi)`` functions).  A
component is the band-``l`` part of a weighted point set on the unit sphere; ``R @ g``
permutes the points of every component, so ``h_G(R @ g) = h_G(R)`` exactly (P2), and
``h_G`` is a polynomial in ``R`` (P4, no gimbal lock, no symmetry boundary).  It is the
orbit map ``R -> D(R) v`` of a vector ``v``, so it is injective on SO(3)/G (P1, P6) exactly
when the rotations fixing ``v`` are ``G``: the point sets below are chosen so, and the
margins are measured (``docs/harmonic.md``).

Point sets per group (in the group's frame ``F``: the standard set turned by ``F``; ``a`` is
the main axis ``F e_z``):

* ``C1``: three components of band 1 at ``F e_x``, ``F e_y``, ``F e_z``: the columns of
  ``R F`` (the whole matrix), 9 numbers; with :data:`C1_COLUMNS` ``= 2`` only the first two
  (the 6d representation, 6 numbers; the default before issue 23).
* ``C_n`` (``n >= 2``): band 1 of the axis point ``a`` (norm :data:`AXIS_WEIGHT`) and band
  ``n`` of a ring of ``n`` points about ``a``, ``2n + 4`` numbers (the ring alone is fixed
  by ``D_n``: the flips about the ring's diameters).  For odd ``n`` one band, ring plus axis
  point at band ``n`` (``2n + 1`` numbers), is also injective, but its margin is smaller and
  the nearest point of a practical lookup grid can be 90 deg off (docs/harmonic.md); with the
  band-1 axis the decoder needs no grid at all.
* ``D_n``: band ``n`` of the ring alone (fixed by exactly ``D_n``), ``2n + 1`` numbers.
* ``T``: band 3 of the tetrahedron (7); ``O``: band 4 of the octahedron ``±F e_i`` (9);
  ``I``: band 6 of the icosahedron (13).
* ``Cinf``: band 1 of ``a`` (3); ``Dinf``: band 2 of ``±a`` (5).
* ``SO3``: dimension 0 (every rotation is equivalent; ``decode`` returns the identity).

The ring of ``n`` points ``F (cos 2pi k/n, sin 2pi k/n, 0)`` enters as its band-``n``
*sectoral* part, the harmonic ``Re(((F^T x)_x + i (F^T x)_y)^n)``: for odd ``n`` that is
exactly the ring's band-``n`` sum (up to a factor); for even ``n`` the ring's sum also has a
part that depends on the axis only (``m = 0`` about ``a``), which is left out.  It is
computed in closed form from ``R F`` (Cayley-Klein powers, O(n) per rotation) rather than
by summing ``n`` harmonics of band ``n``.

Scale: every component has a fixed norm and the whole vector has ``|h_G(R)| = 1`` for every
rotation (an orbit of one vector), so a cosine loss sees targets of one length.  The
Lipschitz constant with respect to ``d_G`` (radians) is then at most the largest band (e.g.
``n`` for ``D_n``, 6 for ``I``); measured values are in ``docs/harmonic.md``.

Decoding (:func:`decode`) finds ``argmin_R |h_G(R) - y|`` for any ``y`` (network outputs are
not exactly on the image): a start pose (``C_n``: the axis from the band-1 block and the phase
from a linear fit; otherwise the best of a precomputed grid of SO(3)/G, an SO(3) grid mapped
into the fundamental region nearest the identity, cached per group), then Levenberg-Marquardt
steps ``R <- exp(omega) R`` with the exact Jacobian (``d/d omega h(exp(omega) R) = L h(R)``
with the fixed band generators ``L``).  It returns the member of the class nearest the
identity and is not differentiable (torch inputs are decoded through numpy).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cache
from typing import Any, Literal

import numpy as np
from scipy.linalg import logm
from scipy.spatial.transform import Rotation

from ._backend import cat as _concat
from ._backend import check_rotations as _check_rot
from ._backend import complex_of, const_like, einsum, is_tensor, namespace, project_so3
from ._backend import stack as _stack
from .groups import RotationGroup, group_distance, nearest_to_identity
from .symmetry import SymLike, resolve_group

__all__ = [
    "AXIS_WEIGHT",
    "C1_COLUMNS",
    "Component",
    "EmbeddingInfo",
    "component_names",
    "decode",
    "dim",
    "distance_ratios",
    "embedding_info",
    "encode",
    "real_sph_harm",
]

# C_n: norm of the band-1 axis block (the ring block has sqrt(1 - w^2)); chosen for the
# injectivity margin (0.3: margin 0.20, 0.5: 0.32, 0.7: 0.45, 0.8: 0.52 but Lipschitz falls
# towards the margin of the phase about the axis; docs/harmonic.md).
AXIS_WEIGHT = 0.7
# C1 (no symmetry): how many columns of ``R F`` the embedding keeps, one band-1 component each:
# 3 (the whole matrix, 9 numbers) or 2 (the 6d representation, 6 numbers).  Both hold P1, P2,
# P4 and P6 on SO(3); 3 was measured better on the cpu preset (AR_C 63.6 +- 1.1 against
# 59.4 +- 1.9 over 3 seeds, class I 30.5 against 21.4: docs/harmonic.md).  Set it before the
# first encode of C1 (plans are cached per value); checkpoints and compare runs record it.
C1_COLUMNS: Literal[2, 3] = 3
_CHUNK = 32768  # rotations per block in encode/decode (bounds the temporaries)
# Decoding grid: SO(3) points mapped into one fundamental region, about _GRID_DENSITY / |G| of
# them (spacing about 8 deg, so the nearest one in embedding space is within ~20 deg), at
# most _GRID_POINTS; 256 for the 2-dimensional quotients of Cinf and Dinf.
_GRID_POINTS = 1024
_GRID_DENSITY = 8000
_GRID_CONTINUOUS = 256
_LOOKUP_ROWS = 8192
_MAX_PLANS = 128


# --------------------------------------------------------------------------------------
# Real spherical harmonics (numpy and torch)


_HORNER_MAX_BAND = 12  # up to here Horner on the polynomial coefficients (error < 1e-12); beyond, the stable recurrence


def _recurrence_coefficients(j: int, m: int) -> tuple[float, float]:
    """``(a, b)`` of ``Qbar_j^m = a z Qbar_{j-1}^m - b Qbar_{j-2}^m`` (fully normalised, j >= m + 2)."""
    a = math.sqrt((4 * j * j - 1) / (j * j - m * m))
    b = math.sqrt(((j - 1) ** 2 - m * m) * (2 * j + 1) / ((2 * j - 3) * (j * j - m * m)))
    return a, b


@cache
def _start_values(deg: int) -> tuple[float, ...]:
    """``Qbar_m^m`` for ``m = 0..deg`` (the normalised ``P_m^m / sin^m``, no Condon-Shortley phase)."""
    out = [1.0 / math.sqrt(4.0 * math.pi)]
    for m in range(1, deg + 1):
        out.append(out[-1] * math.sqrt((2 * m + 1) / (2 * m)))
    return tuple(out)


@cache
def _legendre_polynomials(deg: int) -> tuple[np.ndarray, ...]:
    """Per ``m = 0..deg``: the coefficients (in ``z^2``, highest first) of ``Qbar_deg^m / z^((deg-m) % 2)``."""
    P = np.polynomial.polynomial
    out = []
    for m, c in enumerate(_start_values(deg)):
        q2, q1 = np.zeros(1), np.array([c])
        if deg > m:
            q2, q1 = q1, P.polymulx(q1) * math.sqrt(2 * m + 3)
        for j in range(m + 2, deg + 1):
            a, b = _recurrence_coefficients(j, m)
            q2, q1 = q1, P.polysub(a * P.polymulx(q1), b * q2)
        out.append(np.asarray(q1[(deg - m) % 2 :: 2][::-1], dtype=np.float64))
    return tuple(out)


def _legendre_q(deg: int, z: Any) -> list:
    """``[Qbar_deg^m(z) for m = 0..deg]``: normalised associated Legendre functions over ``sin^m``."""
    out = []
    if deg <= _HORNER_MAX_BAND:
        z2 = z * z
        for m, coef in enumerate(_legendre_polynomials(deg)):
            q = z * 0.0 + float(coef[0])
            for c in coef[1:]:
                q = q * z2 + float(c)
            out.append(q * z if (deg - m) % 2 else q)
        return out
    for m, c in enumerate(_start_values(deg)):
        q2, q1 = None, z * 0.0 + c
        if deg > m:
            q2, q1 = q1, z * (c * math.sqrt(2 * m + 3))
        for j in range(m + 2, deg + 1):
            a, b = _recurrence_coefficients(j, m)
            q2, q1 = q1, (a * z) * q1 - b * q2
        out.append(q1)
    return out


def _sh_xyz(deg: int, x: Any, y: Any, z: Any, w: Any = None) -> Any:
    """Band-``deg`` real harmonics of points ``(x, y, z)`` (same shapes ``S``) -> ``(*S, 2 deg + 1)``.

    ``Y_{deg,+-m} = sqrt 2 Qbar_deg^m(z) Re/Im (x + i y)^m``: a polynomial in the coordinates (no
    angles, no division), smooth everywhere and exact at the poles; orthonormal on the
    unit sphere.  With weights ``w`` (``(k,)``, the first axis of ``S``) the weighted sum over
    that axis comes back instead, ``(*S[1:], 2 deg + 1)``.
    """
    q = _legendre_q(deg, z)
    re, im = [x], [y]
    for _ in range(deg - 1):
        re.append(re[-1] * x - im[-1] * y)
        im.append(re[-2] * y + im[-1] * x)
    s2 = math.sqrt(2.0)
    terms = [(s2 * q[m]) * im[m - 1] for m in range(deg, 0, -1)] + [q[0]]
    terms += [(s2 * q[m]) * re[m - 1] for m in range(1, deg + 1)]
    if w is not None:
        return _stack([w @ t for t in terms], -1)
    return _stack(terms, -1)


def real_sph_harm(deg: int, points: Any) -> Any:
    """Real orthonormal spherical harmonics of band ``deg`` at ``(..., 3)`` points -> ``(..., 2 deg + 1)``.

    Order ``m = -deg .. deg``: ``Y_{deg,m} = sqrt 2 Nbar_deg^m P_deg^m(z) cos(m phi)`` for ``m > 0``,
    ``sqrt 2 Nbar P_deg^|m| sin(|m| phi)`` for ``m < 0``, ``Nbar P_deg(z)`` for ``m = 0``
    (orthonormal on the unit sphere, no Condon-Shortley phase; scipy's ``sph_harm_y`` times
    ``(-1)^m`` and made real).  Evaluated as a polynomial in the coordinates (no angles), so
    it is smooth everywhere, poles included; points off the unit sphere get that
    polynomial's value, not the normalised harmonic.  numpy or torch (differentiable).
    """
    if int(deg) != deg or deg < 0:
        raise ValueError(f"band deg must be a non-negative integer, got {deg!r}")
    if tuple(points.shape[-1:]) != (3,):
        raise ValueError(f"expected (..., 3) points, got shape {tuple(points.shape)}")
    P = namespace(points).asarray(points)
    return _sh_xyz(int(deg), P[..., 0], P[..., 1], P[..., 2])


# --------------------------------------------------------------------------------------
# The sectoral (ring) harmonic in closed form


def _sectoral_raw(n: int, c0: Any, c1: Any) -> Any:
    """Coordinates of ``Re((x . z)^n)``, ``z = c0 + i c1``, in a spinor basis -> ``(2n + 1, ...)``.

    ``c0``, ``c1`` are ``(..., 3)``: the first two columns of ``R F``.  With the Cayley-Klein
    parameters ``alpha^2 = A``, ``beta^2 = B``, ``alpha beta = C`` (linear in ``R F``),
    ``(x . z)^n = sum_m alpha^(n+m) beta^(n-m) S_n^m(x)`` with solid harmonics ``S_n^m`` of
    norm ``sqrt(binom(2n, n+m))`` and ``conj S^m = (-1)^m S^-m``; the real part's coordinates
    in the orthonormal basis built from ``S^0``, ``Re S^m``, ``Im S^m`` follow.
    :func:`_ring_basis` turns them into real-harmonic coordinates.
    """
    A = complex_of((c0[..., 0] + c1[..., 1]) * 0.5, (c1[..., 0] - c0[..., 1]) * 0.5)
    B = complex_of((c1[..., 1] - c0[..., 0]) * 0.5, -(c1[..., 0] + c0[..., 1]) * 0.5)
    C = complex_of(c0[..., 2] * 0.5, c1[..., 2] * 0.5)
    pa, pb, pc = _powers(A, n), _powers(B, n), _powers(C, n)  # [a^1 .. a^n]
    out = [pc[-1].real * math.sqrt(math.comb(2 * n, n))]
    im = []
    for m in range(1, n + 1):
        c = pc[n - m - 1] if m < n else None  # C^(n-m)
        cp = pa[m - 1] if c is None else pa[m - 1] * c  # alpha^(n+m) beta^(n-m)
        cm = pb[m - 1] if c is None else pb[m - 1] * c  # alpha^(n-m) beta^(n+m)
        d = cp - cm.conj() if m % 2 else cp + cm.conj()
        k = math.sqrt(math.comb(2 * n, n + m) / 2.0)
        out.append(d.real * k)
        im.append(d.imag * -k)
    return _stack(out + im, 0)


def _powers(a: Any, n: int) -> list:
    """``[a^1, .., a^n]``."""
    out = [a]
    for _ in range(n - 1):
        out.append(out[-1] * a)
    return out


@cache
def _ring_basis(n: int) -> np.ndarray:
    """``(2n + 1, 2n + 1)`` map from :func:`_sectoral_raw` coordinates to real-harmonic ones.

    Fitted once per band: the real-harmonic coefficients of ``Re((x . z)^n)`` (least squares
    on sphere points; exact, the function lies in band ``n``) against the raw coordinates,
    over random rotations.  Scaled so the sectoral block of the identity has norm 1.
    """
    rng = np.random.default_rng(12345 + n)
    Rs = Rotation.random(4 * n + 16, random_state=rng).as_matrix()
    raw = _sectoral_raw(n, Rs[..., 0], Rs[..., 1]).T  # (M, 2n+1)
    X = _fibonacci_sphere(8 * n + 24)
    Yx = real_sph_harm(n, X)  # (K, 2n+1)
    zc = Rs[..., 0] + 1j * Rs[..., 1]  # (M, 3)
    vals = np.real((X @ zc.T) ** n)  # (K, M)
    coef, *_ = np.linalg.lstsq(Yx, vals, rcond=None)  # (2n+1, M)
    Q = coef @ np.linalg.pinv(raw.T)
    ident = Q @ _sectoral_raw(n, np.eye(3)[:, 0], np.eye(3)[:, 1])
    return Q / np.linalg.norm(ident)


def _fibonacci_sphere(k: int) -> np.ndarray:
    i = np.arange(k) + 0.5
    z = 1.0 - 2.0 * i / k
    phi = i * math.pi * (3.0 - math.sqrt(5.0))
    s = np.sqrt(1.0 - z * z)
    return np.stack([s * np.cos(phi), s * np.sin(phi), z], -1)


# --------------------------------------------------------------------------------------
# Point sets per group


@dataclass(frozen=True, eq=False)
class Component:
    """One band-``l`` block of the embedding: ``scale * (sum_p w_p Y_l(R p) + ring_weight * ring)``.

    Attributes:
        band: the band ``l`` (the block has ``2l + 1`` numbers).
        points: ``(k, 3)`` unit vectors in the model frame (may be empty).
        weights: ``(k,)`` their weights.
        ring: ``(3, 3)`` frame ``F`` of a ring of ``band`` points about ``F e_z`` (its
            sectoral band-``l`` part, see the module docstring), or None.
        ring_weight: the ring term's weight (its block at the identity has norm 1).
        scale: factor making the block's norm the component's share of ``|h| = 1``.
    """

    band: int
    points: np.ndarray
    weights: np.ndarray
    ring: np.ndarray | None = None
    ring_weight: float = 0.0
    scale: float = 1.0

    @property
    def size(self) -> int:
        return 2 * self.band + 1

    def ring_points(self) -> np.ndarray:
        """``(band, 3)`` points of the ring (empty without a ring)."""
        if self.ring is None:
            return np.zeros((0, 3))
        ang = 2.0 * math.pi * np.arange(self.band) / self.band
        return np.stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)], -1) @ self.ring.T


@dataclass(frozen=True, eq=False)
class EmbeddingInfo:
    """What :func:`encode` computes for one group (for analysis, plots and colours).

    Attributes:
        group: the group.
        components: the blocks, in output order.
        dim: total length of the embedding.
        names: one name per output number (``"l4 m-2"``; ``"l1#2 m0"`` where a band repeats).
    """

    group: RotationGroup
    components: tuple[Component, ...]
    dim: int
    names: tuple[str, ...]
    slices: tuple[slice, ...] = field(default=())

    @property
    def bands(self) -> tuple[int, ...]:
        return tuple(c.band for c in self.components)

    @property
    def points(self) -> list[np.ndarray]:
        """Per component: its points followed by its ring's points, ``(k, 3)``."""
        return [np.concatenate([c.points, c.ring_points()]) for c in self.components]

    @property
    def weights(self) -> list[np.ndarray]:
        """Per component: weights matching :attr:`points` (a ring point gets ``ring_weight / n``)."""
        out = []
        for c in self.components:
            ring = np.full(c.band if c.ring is not None else 0, c.ring_weight / max(c.band, 1))
            out.append(np.concatenate([c.weights, ring]))
        return out


def _orbit(group: RotationGroup, u: np.ndarray) -> np.ndarray:
    """Distinct images ``g u`` of a unit vector under a finite group, ``(k, 3)``."""
    pts: list[np.ndarray] = []
    for p in np.einsum("gij,j->gi", group.elements, u):
        if all(np.linalg.norm(p - q) > 1e-6 for q in pts):
            pts.append(p)
    return np.array(pts)


def _antipodal_half(P: np.ndarray) -> np.ndarray:
    """One of each ``±p`` pair (for even bands, where ``Y(-p) = Y(p)``)."""
    keep: list[np.ndarray] = []
    for p in P:
        if all(np.linalg.norm(p + q) > 1e-6 for q in keep):
            keep.append(p)
    return np.array(keep)


def _polyhedral(group: RotationGroup) -> list[Component]:
    """``T``, ``O``, ``I``: the orbit of a highest-fold axis (tetrahedron, octahedron, icosahedron)."""
    band = {"T": 3, "O": 4, "I": 6}[group.kind]
    u = group.rotation_axes()[0][0]
    P = _orbit(group, u)
    if band % 2 == 0:
        P = _antipodal_half(P)
        return [Component(band, P, np.full(len(P), 2.0))]
    return [Component(band, P, np.ones(len(P)))]


def _components(group: RotationGroup) -> list[Component]:
    """The point sets of the module docstring, before scaling."""
    F = group.frame
    a = F[:, 2].copy()
    none = np.zeros((0, 3))
    if group.kind == "SO3":
        return []
    if group.kind == "Cinf":
        assert group.axis is not None
        return [Component(1, group.axis[None].copy(), np.ones(1))]
    if group.kind == "Dinf":
        assert group.axis is not None
        return [Component(2, group.axis[None].copy(), np.full(1, 2.0))]
    if group.kind in ("T", "O", "I"):
        return _polyhedral(group)
    n = int(group.n or 1)
    if group.kind == "C" and n == 1:
        if C1_COLUMNS not in (2, 3):
            raise ValueError(f"harmonic.C1_COLUMNS must be 2 or 3, got {C1_COLUMNS!r}")
        return [Component(1, F[:, k][None].copy(), np.ones(1)) for k in range(C1_COLUMNS)]
    if group.kind == "D":
        return [Component(n, none, np.zeros(0), F.copy(), 1.0)]
    return [Component(1, a[None], np.ones(1)), Component(n, none, np.zeros(0), F.copy(), 1.0)]


def _block_norm(c: Component) -> float:
    return float(np.linalg.norm(_component_block(c, np.eye(3)[None])))


def _shares(group: RotationGroup, n_comp: int) -> list[float]:
    """Each component's norm; squares sum to 1."""
    if group.kind == "C" and group.n is not None and group.n > 1:
        w = AXIS_WEIGHT
        return [w, math.sqrt(1.0 - w * w)]
    return [1.0 / math.sqrt(n_comp)] * n_comp if n_comp else []


def _names(components: list[Component]) -> tuple[str, ...]:
    bands = [c.band for c in components]
    out = []
    for i, c in enumerate(components):
        tag = f"l{c.band}"
        if bands.count(c.band) > 1:
            tag += f"#{bands[: i + 1].count(c.band)}"
        out += [f"{tag} m{m}" for m in range(-c.band, c.band + 1)]
    return tuple(out)


# --------------------------------------------------------------------------------------
# The plan of one group: components, generators, decoding grid (cached)


@dataclass(frozen=True, eq=False)
class _Plan:
    info: EmbeddingInfo
    generators: np.ndarray  # (3, d, d): d/dt h(exp(t e_k) R) = generators[k] @ h(R)
    grid: np.ndarray | None = None  # (M, 3, 3) rotations nearest the identity in their class
    grid_h: np.ndarray | None = None  # (M, d) float32 embeddings of the grid


_PLANS: dict[tuple, _Plan] = {}


def _group_key(group: RotationGroup) -> tuple:
    axis = None if group.axis is None else tuple(np.round(group.axis, 12))
    c1 = C1_COLUMNS if group.kind == "C" and group.n == 1 else None
    return (group.kind, group.n, tuple(np.round(group.frame, 12).ravel()), axis, len(group.elements), c1)


def _plan_for(group: SymLike) -> _Plan:
    g = resolve_group(group, prefer="group")
    key = _group_key(g)
    plan = _PLANS.get(key)
    if plan is None:
        if len(_PLANS) >= _MAX_PLANS:
            _PLANS.pop(next(iter(_PLANS)))
        plan = _PLANS[key] = _build_plan(g)
    return plan


def _build_plan(group: RotationGroup) -> _Plan:
    raw = _components(group)
    shares = _shares(group, len(raw))
    comps = []
    for c, share in zip(raw, shares):
        comps.append(Component(c.band, c.points, c.weights, c.ring, c.ring_weight, share / _block_norm(c)))
    slices, start = [], 0
    for c in comps:
        slices.append(slice(start, start + c.size))
        start += c.size
    info = EmbeddingInfo(group, tuple(comps), start, _names(comps), tuple(slices))
    gens = np.zeros((3, start, start))
    for c, s in zip(comps, slices):
        gens[:, s, s] = _band_generators(c.band)
    return _Plan(info, gens)


@cache
def _band_generators(deg: int) -> np.ndarray:
    """``(3, 2l+1, 2l+1)``: ``Y_l(exp(t [e_k]x) p) = expm(t L_k) Y_l(p)`` in this basis.

    From the representation matrix of a small turn about each axis (least squares on
    sphere points, exact since ``Y_l(Q p)`` lies in band ``deg``) and its matrix logarithm.
    """
    X = _fibonacci_sphere(6 * deg + 12)
    Y = real_sph_harm(deg, X).T  # (2l+1, K)
    pinv = np.linalg.pinv(Y)
    t = 1.0 / (deg + 1)
    out = np.zeros((3, 2 * deg + 1, 2 * deg + 1))
    for k in range(3):
        Q = Rotation.from_rotvec(t * np.eye(3)[k]).as_matrix()
        D = real_sph_harm(deg, X @ Q.T).T @ pinv
        L = np.real(logm(D)) / t
        out[k] = 0.5 * (L - L.T)  # exactly antisymmetric (orthogonal representation)
    return out


# --------------------------------------------------------------------------------------
# Encoding


def _component_block(c: Component, R: Any) -> Any:
    """The unscaled block of ``c`` for ``(B, 3, 3)`` rotations -> ``(B, 2l + 1)``."""
    block = None
    if len(c.points):
        P = const_like(c.points.T, R)  # (3, k)
        x, y, z = einsum("bij,jk->ikb", R, P)  # (k, B) each: points first, for the weighted sum
        block = _sh_xyz(c.band, x, y, z, const_like(c.weights, R))
    if c.ring is not None:
        RF = R @ const_like(c.ring[:, :2], R)  # (B, 3, 2)
        ring = (const_like(_ring_basis(c.band), R) @ _sectoral_raw(c.band, RF[..., 0], RF[..., 1])).T
        ring = ring * c.ring_weight
        block = ring if block is None else block + ring
    assert block is not None
    return block


def _encode_flat(plan: _Plan, R: Any) -> Any:
    """``(B, 3, 3) -> (B, d)`` in ``R``'s kind and dtype."""
    blocks = [_component_block(c, R) * c.scale for c in plan.info.components]
    if not blocks:
        return R[..., 0, :0] * 0.0  # (B, 0)
    return _concat(blocks, -1)


def encode(R: Any, group: SymLike) -> Any:
    """The harmonic embedding ``h_G(R)``: ``(..., 3, 3) -> (..., dim(group))``.

    Args:
        R: rotations (model to camera, SPEC §1), numpy or torch.  Matrices a little off SO(3)
            give a nearby value (``h`` is a polynomial in ``R``); nothing is re-orthonormalised.
        group: anything :func:`sarr_viz.symmetry.resolve_group` accepts with ``prefer="group"``
            (``"O"``, ``"D6@0.1,0.2,0.3"``, a kappa ``"1,1,inf"``, a class name, a
            ``RotationGroup``).

    Returns:
        ``h_G(R)`` with ``|h_G(R)| = 1`` for rotations, ``h_G(R @ g) = h_G(R)`` for ``g`` in
        ``G``.  numpy: float64 (float32 for float32 input); torch: the input's dtype and
        device, differentiable (finite gradients everywhere).
    """
    _check_rot(R)
    plan = _plan_for(group)
    if is_tensor(R):
        import torch

        Rt = R if R.is_floating_point() else R.to(torch.float64)
        flat = Rt.reshape(-1, 3, 3)
        parts = [_encode_flat(plan, flat[i : i + _CHUNK]) for i in range(0, max(len(flat), 1), _CHUNK)]
        out = parts[0] if len(parts) == 1 else torch.cat(parts, 0)
        return out.reshape(*R.shape[:-2], plan.info.dim)
    Rn = np.asarray(R)
    dtype = np.float32 if Rn.dtype in (np.float32, np.float16) else np.float64
    flat = np.asarray(Rn, dtype=np.float64).reshape(-1, 3, 3)
    out = np.empty((len(flat), plan.info.dim))
    for i in range(0, len(flat), _CHUNK):
        out[i : i + _CHUNK] = _encode_flat(plan, flat[i : i + _CHUNK])
    return out.reshape(*Rn.shape[:-2], plan.info.dim).astype(dtype, copy=False)


def dim(group: SymLike) -> int:
    """Length of :func:`encode`'s output for ``group`` (0 for ``SO3``)."""
    return _plan_for(group).info.dim


def embedding_info(group: SymLike) -> EmbeddingInfo:
    """Point sets, weights, bands, scales and component names of ``group``'s embedding."""
    return _plan_for(group).info


def component_names(group: SymLike) -> list[str]:
    """One name per embedding number, e.g. ``["l4 m-4", ..., "l4 m4"]`` for ``O``."""
    return list(_plan_for(group).info.names)


# --------------------------------------------------------------------------------------
# Decoding


def _so3_grid(n: int) -> np.ndarray:
    """``n`` nearly uniform rotations (a super-Fibonacci spiral of unit quaternions), ``(n, 3, 3)``."""
    s = np.arange(n) + 0.5
    r, r2 = np.sqrt(s / n), np.sqrt(1.0 - s / n)
    a = 2.0 * math.pi * s / math.sqrt(2.0)
    b = 2.0 * math.pi * s / 1.533751168755204288118041  # the root of psi^4 = psi + 4
    q = np.stack([r * np.sin(a), r * np.cos(a), r2 * np.sin(b), r2 * np.cos(b)], -1)
    return Rotation.from_quat(q).as_matrix()


def _with_grid(plan: _Plan) -> _Plan:
    """The plan with its lookup grid (built on first use; cached)."""
    if plan.grid is not None:
        return plan
    group = plan.info.group
    m = _GRID_CONTINUOUS if not group.is_finite else min(_GRID_POINTS, math.ceil(_GRID_DENSITY / group.order))
    grid = nearest_to_identity(_so3_grid(m), group)
    full = _Plan(plan.info, plan.generators, grid, _encode_flat(plan, grid).astype(np.float32))
    _PLANS[_group_key(group)] = full
    return full


def _lookup(plan: _Plan, y: np.ndarray) -> np.ndarray:
    """For ``(B, d)`` targets the grid rotation with the closest embedding, ``(B, 3, 3)``.

    Every grid embedding has the same norm, so the closest one has the largest dot product
    (one float32 matrix product per block of rows).
    """
    assert plan.grid is not None and plan.grid_h is not None
    idx = np.empty(len(y), dtype=np.int64)
    for i in range(0, len(y), _LOOKUP_ROWS):
        idx[i : i + _LOOKUP_ROWS] = np.argmax(y[i : i + _LOOKUP_ROWS].astype(np.float32) @ plan.grid_h.T, axis=1)
    return plan.grid[idx]


def _band1_direction(block: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """The unit vector ``p`` whose band-1 harmonics ``Y_1(p) ~ (p_y, p_z, p_x)`` best match ``block``."""
    p = block[:, [2, 0, 1]]
    n = np.linalg.norm(p, axis=1, keepdims=True)
    return np.where(n > 1e-12, p / np.maximum(n, 1e-300), fallback)


def _turns_to(a: np.ndarray, b: np.ndarray, perp: np.ndarray) -> np.ndarray:
    """The smallest rotations taking unit ``a`` (3,) to unit ``b`` (B, 3); a half-turn about ``perp`` if opposite."""
    v = np.cross(a, b)
    c = b @ a
    K = np.zeros((len(b), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    K = K - K.transpose(0, 2, 1)
    opposite = c < -1.0 + 1e-12
    R = np.eye(3) + K + (K @ K) / np.where(opposite, 1.0, 1.0 + c)[:, None, None]
    R[opposite] = 2.0 * np.outer(perp, perp) - np.eye(3)
    return R


def _initial_cyclic(plan: _Plan, y: np.ndarray) -> np.ndarray:
    """Start rotations for ``C_n`` without a grid, ``(B, 3, 3)`` (exact for ``y`` on the image).

    ``C1``: the two band-1 blocks are ``R F e_x``, ``R F e_y`` (Gram-Schmidt); with three, the
    nearest rotation to the three columns (exact, SVD).  ``C_n``: the
    band-1 block gives the axis ``R a``; a turn ``phi`` about the model axis moves the ring
    block along ``cos(n phi) u + sin(n phi) v`` (``u``, ``v`` two encodings), a linear fit.
    """
    info = plan.info
    F = info.group.frame
    s0, s1 = info.slices[0], info.slices[1]
    if info.group.n == 1 and len(info.slices) == 3:
        # Three columns (C1_COLUMNS = 3): the blocks are R F / sqrt(3); the nearest rotation to
        # that matrix (SVD, det +1) is argmin |h - y| itself (orthogonal Procrustes).
        return project_so3(np.stack([y[:, s][:, [2, 0, 1]] for s in info.slices], 2)) @ F.T
    e1 = _band1_direction(y[:, s0], F[:, 0])
    if info.group.n == 1:
        e2 = _band1_direction(y[:, s1], F[:, 1])
        e2 = e2 - (e2 * e1).sum(1, keepdims=True) * e1
        n2 = np.linalg.norm(e2, axis=1, keepdims=True)
        e2 = np.where(n2 > 1e-12, e2 / np.maximum(n2, 1e-300), np.cross(e1, F[:, 2]))
        return np.stack([e1, e2, np.cross(e1, e2)], 2) @ F.T
    n = int(info.group.n or 1)
    R0 = _turns_to(F[:, 2], e1, F[:, 0])

    def turned(phi: np.ndarray) -> np.ndarray:
        Rz = np.zeros((len(phi), 3, 3))
        Rz[:, 0, 0] = Rz[:, 1, 1] = np.cos(phi)
        Rz[:, 1, 0] = np.sin(phi)
        Rz[:, 0, 1] = -Rz[:, 1, 0]
        Rz[:, 2, 2] = 1.0
        return R0 @ (F @ Rz @ F.T)

    u = _encode_flat(plan, R0)[:, s1]
    v = -_encode_flat(plan, turned(np.full(len(y), -math.pi / (2 * n))))[:, s1]
    t = y[:, s1]
    uu, vv, uv = (u * u).sum(1), (v * v).sum(1), (u * v).sum(1)
    uy, vy = (u * t).sum(1), (v * t).sum(1)
    det = uu * vv - uv * uv + 1e-300
    c, s = (vv * uy - uv * vy) / det, (uu * vy - uv * uy) / det
    return turned(np.arctan2(s, c) / n)


# A row's refinement ends after a step below this (rad): its error is then ~ step^2.
_STEP_DONE = 1e-6


def _solve_sym3(a: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Solve ``A x = g`` for symmetric positive ``(B, 3, 3)`` ``A`` given as its 6 entries, ``(B, 3)``.

    ``a`` is ``(6, B)``: ``a00, a11, a22, a01, a02, a12``; the adjugate formula (no LAPACK
    call per matrix).
    """
    a00, a11, a22, a01, a02, a12 = a
    c00 = a11 * a22 - a12 * a12
    c01 = a02 * a12 - a01 * a22
    c02 = a01 * a12 - a02 * a11
    c11 = a00 * a22 - a02 * a02
    c12 = a01 * a02 - a00 * a12
    c22 = a00 * a11 - a01 * a01
    det = a00 * c00 + a01 * c01 + a02 * c02
    g0, g1, g2 = g[:, 0], g[:, 1], g[:, 2]
    x = np.stack([c00 * g0 + c01 * g1 + c02 * g2, c01 * g0 + c11 * g1 + c12 * g2, c02 * g0 + c12 * g1 + c22 * g2], 1)
    return x / det[:, None]


def _refine(plan: _Plan, y: np.ndarray, R: np.ndarray, iterations: int) -> np.ndarray:
    """Levenberg-Marquardt on ``|h(R) - y|^2`` with steps ``R <- exp(omega) R``, ``(B, 3, 3)``.

    The Jacobian is exact: ``d h(exp(omega) R) / d omega_k = L_k h(R)``.  A tiny damping keeps
    the step finite along directions that do not change ``h`` (continuous groups).  A row
    stops once its step is below :data:`_STEP_DONE` (Gauss-Newton converges quadratically on
    the image, so the error after that step is of the order of its square, far below it).
    """
    d = plan.info.dim
    Lt = np.ascontiguousarray(plan.generators.transpose(2, 0, 1).reshape(d, 3 * d))  # h @ Lt = (J_0, J_1, J_2)
    R = R.copy()
    active = np.arange(len(R))
    for _ in range(iterations):
        Ra = R[active]
        h = _encode_flat(plan, Ra)
        r = h - y[active]
        J = (h @ Lt).reshape(len(h), 3, d)  # rows: the Jacobian's columns L_k h
        JtJ = J @ J.transpose(0, 2, 1)  # batched matmul: faster than einsum here
        a = np.stack([JtJ[:, 0, 0], JtJ[:, 1, 1], JtJ[:, 2, 2], JtJ[:, 0, 1], JtJ[:, 0, 2], JtJ[:, 1, 2]])
        g = np.einsum("bkd,bd->bk", J, r)
        damp = 1e-9 * (a[0] + a[1] + a[2]) + 1e-300
        a[:3] += damp
        step = -_solve_sym3(a, g)
        R[active] = Rotation.from_rotvec(step).as_matrix() @ Ra
        active = active[np.abs(step).max(1) > _STEP_DONE]
        if not len(active):
            break
    return R


def decode(y: Any, group: SymLike, iterations: int = 10) -> Any:
    """The rotation whose embedding is closest to ``y``: ``(..., dim) -> (..., 3, 3)``.

    ``argmin_R |h_G(R) - y|`` by a start pose (a grid lookup over SO(3)/G; for ``C_n`` the
    axis from the band-1 block and the phase from a linear fit) and Levenberg-Marquardt
    steps.  ``y`` need not lie on the embedding's image, and its length does not matter
    (``|h_G| = 1``, so the closest point is the one with the largest ``h . y``).

    Args:
        y: embeddings, numpy or torch.  Non-finite rows give NaN matrices.
        group: as for :func:`encode`.
        iterations: the most refinement steps (it stops earlier once converged).

    Returns:
        Rotations, the member of each class nearest the identity (for ``SO3`` the identity).
        float64 numpy; torch input gives a tensor of its dtype and device, computed through
        numpy under ``no_grad``: decoding is **not differentiable**.
    """
    if tuple(y.shape[-1:]) == () or len(y.shape) < 1:
        raise ValueError(f"expected (..., d) embeddings, got shape {tuple(y.shape)}")
    plan = _plan_for(group)
    d = plan.info.dim
    if y.shape[-1] != d:
        raise ValueError(f"expected (..., {d}) embeddings for group {plan.info.group.spec()}, got shape {tuple(y.shape)}")
    if is_tensor(y):
        import torch

        with torch.no_grad():
            out = decode(y.detach().cpu().double().numpy(), plan.info.group, iterations)
        dtype = y.dtype if y.is_floating_point() else torch.float64
        return torch.as_tensor(out, dtype=dtype, device=y.device)
    yn = np.asarray(y, dtype=np.float64)
    flat = yn.reshape(math.prod(yn.shape[:-1]), d)
    out = np.full((len(flat), 3, 3), np.nan)
    ok = np.all(np.isfinite(flat), axis=1)
    # |h| = 1 on the whole image, so argmin |h - y| = argmax h . y: the length of y does not
    # matter, and on the unit sphere the fit has a small residual (Gauss-Newton converges fast).
    norm = np.linalg.norm(np.where(ok[:, None], flat, 0.0), axis=1, keepdims=True)
    flat = np.where(norm > 0, flat / np.where(norm > 0, norm, 1.0), flat)
    if d == 0:
        out[:] = np.eye(3)
    elif ok.any():
        cyclic = plan.info.group.kind == "C"
        plan = plan if cyclic else _with_grid(plan)
        idx = np.nonzero(ok)[0]
        for i in range(0, len(idx), _CHUNK):
            sel = idx[i : i + _CHUNK]
            start = _initial_cyclic(plan, flat[sel]) if cyclic else _lookup(plan, flat[sel])
            R = _refine(plan, flat[sel], start, iterations)
            out[sel] = nearest_to_identity(R, plan.info.group)
    return out.reshape(*yn.shape[:-1], 3, 3)


def distance_ratios(R1: Any, R2: Any, group: SymLike) -> np.ndarray:
    """``|h_G(R1) - h_G(R2)| / d_G(R1, R2)`` for pairs of ``(..., 3, 3)`` rotations (numpy).

    ``d_G`` in radians (SPEC §4); NaN where ``d_G < 1e-9`` (equivalent poses).  The injectivity
    margin (P6) is the minimum over pairs, the Lipschitz constant (P4) the maximum over close
    pairs.
    """
    g = resolve_group(group, prefer="group")
    R1 = np.asarray(R1, dtype=np.float64)
    R2 = np.asarray(R2, dtype=np.float64)
    d = np.asarray(group_distance(R1, R2, g))
    dh = np.linalg.norm(encode(R1, g) - encode(R2, g), axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(d > 1e-9, dh / np.where(d > 1e-9, d, 1.0), np.nan)
