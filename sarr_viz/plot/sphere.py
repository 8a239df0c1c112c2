"""A representation component over the sphere of viewing directions (no matplotlib).

For a fixed in-plane angle ``psi`` (:mod:`sarr_viz.plot.orbit` defines direction and in-plane
angle), every direction ``d`` on a longitude/latitude grid gives one pose
``Q(d, psi)`` (:func:`~sarr_viz.plot.orbit.pose_from_direction`); :func:`sphere_map` encodes
those poses with a representation and finds where its canonic angles jump (the symmetry
boundaries) and where the Euler angles meet gimbal lock.

A representation is pluggable (:mod:`sarr_viz.plot.representation`, re-exported here): a
:class:`Representation` is an ``encode`` function with its component names, and
:func:`register_representation` adds a factory ``symmetry -> Representation`` under a name
(``"sarr"`` and ``"harmonic"`` ship).  A representation without canonic angles (a continuous
embedding) has no boundaries to draw.

Two slices ``psi`` and ``psi + 360/n`` about an n-fold shown axis hold symmetric copies of
each other's poses (``Q(d, psi) g = Q(d, psi + 360/n)``), so a unique representation draws
the same map on both.  The slice itself is discontinuous at the poles of the map (north is
undefined there), so colours may swirl around the top and bottom points whatever the
representation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..groups import RotationGroup
from .orbit import AxisChoice, pose_from_direction, shown_axis
from .representation import (  # noqa: F401  (re-exported: where the registry was first published)
    Representation,
    RepresentationFactory,
    harmonic_representation,
    pick_component,
    register_representation,
    representation,
    representation_names,
    sarr_representation,
    value_range,
)

__all__ = [
    "Representation",
    "RepresentationFactory",
    "SphereMap",
    "register_representation",
    "representation",
    "representation_names",
    "sarr_representation",
    "sphere_map",
    "default_inplane",
    "jump_edges",
    "pick_component",
    "value_range",
]


# --------------------------------------------------------------------------------------
# The map


@dataclass
class SphereMap:
    """A representation over a longitude/latitude grid of directions at one in-plane angle.

    Attributes:
        lon_edges, lat_edges: ``(W + 1,)``, ``(H + 1,)`` cell edges in radians.
        R: ``(H, W, 3, 3)`` the poses at the cell centres.
        values: ``(H, W, C)`` the representation of each pose.
        boundaries: ``(S, 2, 2)`` cell edges (``[[lon, lat], [lon, lat]]``, radians) between
            neighbouring cells whose canonic angles jump; empty without canonic angles.
        gimbal: ``(P, 2)`` ``(lon, lat)`` of the cells nearest gimbal lock (beta = +-90 deg).
        inplane_deg: the in-plane angle.
        axis_label: the shown model axis (``"z"``).
        representation: what was encoded.
    """

    lon_edges: np.ndarray
    lat_edges: np.ndarray
    R: np.ndarray
    values: np.ndarray
    boundaries: np.ndarray
    gimbal: np.ndarray
    inplane_deg: float
    axis_label: str
    representation: Representation


def default_inplane(group: RotationGroup, axis: AxisChoice | str = "main") -> tuple[float, float]:
    """Two in-plane angles (degrees) to compare: 0 and ``360 / n`` for an n-fold shown axis (else 0 and 180)."""
    a, _, _ = shown_axis(group, axis)
    n = group.fold_about(a.tolist())
    return (0.0, 360.0 / n) if math.isfinite(n) and n > 1 else (0.0, 180.0)


def _circ(x: np.ndarray) -> np.ndarray:
    """Distance to 0 on the circle (radians), in [0, pi]."""
    return np.abs(np.mod(x + math.pi, 2.0 * math.pi) - math.pi)


def jump_edges(canonic: np.ndarray, raw: np.ndarray, tol: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """Cell edges where canonic angles jump, on an ``(H, W)`` grid that wraps in longitude.

    A neighbour pair jumps where some canonic angle changes on the circle by more than the
    raw angle it folds (plus ``tol`` radians): inside a canonic interval both change alike.

    Args:
        canonic, raw: ``(H, W, 3)`` canonic and raw Euler angles (radians).

    Returns:
        ``(across, up)``: ``(H, W)`` booleans for the edge between column ``j`` and ``j + 1``
        (the last column's with the first), and ``(H - 1, W)`` for rows ``i`` and ``i + 1``.
    """
    if canonic.shape != raw.shape or canonic.ndim != 3:
        raise ValueError(f"expected two (H, W, 3) angle arrays of one shape, got {canonic.shape} and {raw.shape}")

    def jumps(c1: np.ndarray, c0: np.ndarray, r1: np.ndarray, r0: np.ndarray) -> np.ndarray:
        return np.any(_circ(c1 - c0) > _circ(r1 - r0) + tol, axis=-1)

    across = jumps(np.roll(canonic, -1, axis=1), canonic, np.roll(raw, -1, axis=1), raw)
    up = jumps(canonic[1:], canonic[:-1], raw[1:], raw[:-1])
    return across, up


def _edge_segments(across: np.ndarray, up: np.ndarray, lon_e: np.ndarray, lat_e: np.ndarray) -> np.ndarray:
    """The jumping edges as ``(S, 2, 2)`` segments in (lon, lat) radians."""
    i, j = np.nonzero(across)
    x = lon_e[j + 1]  # the last column's edge with the first is the seam at +pi
    seg_a = np.stack([np.stack([x, lat_e[i]], -1), np.stack([x, lat_e[i + 1]], -1)], axis=1)
    i, j = np.nonzero(up)
    y = lat_e[i + 1]
    seg_u = np.stack([np.stack([lon_e[j], y], -1), np.stack([lon_e[j + 1], y], -1)], axis=1)
    return np.concatenate([seg_a.reshape(-1, 2, 2), seg_u.reshape(-1, 2, 2)])


def _gimbal_cells(R: np.ndarray, lon: np.ndarray, lat: np.ndarray, step: float) -> np.ndarray:
    """``(lon, lat)`` nearest gimbal lock: local maxima of ``|sin beta| = |R_02|`` within two cells of 1.

    Cells that tie (a gimbal-lock direction on a cell corner) are merged into their mean.
    """
    from scipy.ndimage import label, maximum_filter

    s = np.abs(R[..., 0, 2])
    peak = (s >= maximum_filter(s, size=3, mode=("nearest", "wrap")) - 1e-12) & (s > math.cos(2.0 * step))
    lab, n = label(peak, structure=np.ones((3, 3)))
    out: list[tuple[float, float]] = []
    for k in range(1, n + 1):
        p = (float(lon[lab == k].mean()), float(lat[lab == k].mean()))
        if abs(p[1]) > math.pi / 2 - 2.0 * step:  # next to a pole every longitude is the same point
            p = (0.0, math.copysign(math.pi / 2, p[1]))
        if p not in out:
            out.append(p)
    return np.array(out, dtype=np.float64).reshape(-1, 2)


def sphere_map(
    group: RotationGroup, repr_name: str = "sarr", inplane_deg: float = 0.0, axis: AxisChoice | str = "main", step_deg: float = 1.5
) -> SphereMap:
    """Encode the poses ``Q(d, psi)`` over a grid of directions ``d`` (see the module docstring).

    Args:
        group: the symmetry (:func:`sarr_viz.symmetry.resolve_group` of a class, kappa or group spec).
        repr_name: a registered representation (:func:`representation_names`).
        inplane_deg: the in-plane angle ``psi`` in degrees.
        axis: the shown model axis (:func:`~sarr_viz.plot.orbit.shown_axis`).
        step_deg: cell size in degrees (``180 / step`` rows, ``360 / step`` columns).

    Raises:
        InputError: a bad step or angle, an unknown representation or axis.
        SymmetryError: a group the representation cannot express.
    """
    if not (math.isfinite(step_deg) and 0.25 <= step_deg <= 15.0 and abs(180.0 / step_deg - round(180.0 / step_deg)) < 1e-9):
        raise InputError(f"sphere map step must divide 180 degrees and lie in [0.25, 15], got {step_deg:g}")
    if not math.isfinite(inplane_deg):
        raise InputError(f"in-plane angle must be finite, got {inplane_deg!r}")
    rep = representation(repr_name, group)
    a, b, label = shown_axis(group, axis)
    lon_e = np.linspace(-math.pi, math.pi, int(round(360.0 / step_deg)) + 1)
    lat_e = np.linspace(-math.pi / 2, math.pi / 2, int(round(180.0 / step_deg)) + 1)
    lon, lat = np.meshgrid(0.5 * (lon_e[1:] + lon_e[:-1]), 0.5 * (lat_e[1:] + lat_e[:-1]))
    d = np.stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)], axis=-1)
    R = pose_from_direction(d, np.full(lon.shape, math.radians(inplane_deg)), a, b)
    values = np.asarray(rep.encode(R), dtype=np.float64)
    segs = np.zeros((0, 2, 2))
    if rep.canonic_angles is not None:
        canonic_of, raw_of = rep.canonic_angles
        segs = _edge_segments(*jump_edges(canonic_of(R), raw_of(R)), lon_e, lat_e)
    gimbal = _gimbal_cells(R, lon, lat, math.radians(step_deg))
    return SphereMap(lon_e, lat_e, R, values, segs, gimbal, float(inplane_deg), label, rep)
