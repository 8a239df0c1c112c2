"""Inspect one pose: its angles, SARR values, canonic pose, why it fails a property, images.

Used by the explorer's inspect panel when a glyph or a grid point is clicked, and by the
fixed inset at the top of the panel (the selected and canonic poses, or an instance's
ground truth and prediction, rendered with their axes); the functions are plain numpy
(and pyrender for the images) and usable without a server.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Sequence

import numpy as np
from PIL import Image, ImageDraw

from .. import harmonic
from ..analysis import CheckResult, violation_masks
from ..colors import values_to_rgb
from ..groups import group_distance, nearest_to_identity
from ..render import fit_distance, get_renderer
from ..sarr import COMPONENTS, canonicalize_euler, component_index, euler_to_matrix, forward_from_euler, matrix_to_euler
from ..symmetry import SymLike, resolve, rotation_angle, symmetry_group, visual_distance
from .choice import SymChoice

__all__ = [
    "PoseInfo",
    "pose_info",
    "choice_pose_info",
    "pose_markdown",
    "explain_violation",
    "depth_image",
    "depth_to_rgb",
    "pose_inset",
    "side_by_side",
]

# Poses closer than this (degrees of d_G) look identical; SARR values further apart than
# P2_TOL differ (the tolerances of ``sarr_viz.analysis.check``).
TWIN_DEG = 1e-4
P2_TOL = 1e-6
AXIS_RGB = ((220, 40, 40), (30, 160, 50), (40, 80, 230))


@dataclass(frozen=True)
class PoseInfo:
    """What the inspect panel shows for one pose.

    Attributes:
        index: row in the grid (-1 for a pose off the grid, e.g. picked on the sphere).
        euler_deg: ``(3,)`` the pose's intrinsic XYZ angles in degrees (as on the grid).
        sarr: ``(2, 3)`` SARR values (rows sines, cosines; columns alpha, beta, gamma); None
            for a group without a kappa.
        canonic_deg: ``(3,)`` canonic angles in degrees, each in ``[0, 360/kappa)`` (no
            kappa: the angles of the orbit member nearest the identity).
        R, R_canonic: ``(3, 3)`` raw and canonic rotations.
        d_G_deg: visual distance between them in degrees (0 where P1 holds).
        harmonic: ``(d,)`` the harmonic embedding (None where not computed); ``harmonic_names``.
        group: the group in one line (type, order, axes); ``order``: ``|G|`` as text.
        label: where the pose comes from (``"pose #12"``, ``"sphere direction #40, ψ = 30°"``).
    """

    index: int
    euler_deg: np.ndarray
    sarr: np.ndarray | None
    canonic_deg: np.ndarray
    R: np.ndarray
    R_canonic: np.ndarray
    d_G_deg: float
    harmonic: np.ndarray | None = None
    harmonic_names: tuple[str, ...] = ()
    group: str = ""
    order: str = ""
    label: str = ""

    @property
    def title(self) -> str:
        return self.label or f"pose #{self.index}"


def pose_info(euler: np.ndarray, sym: SymLike, index: int = -1) -> PoseInfo:
    """The inspect data of one pose given as ``(3,)`` Euler angles in radians."""
    e = np.asarray(euler, dtype=np.float64)
    if e.shape != (3,):
        raise ValueError(f"expected (3,) Euler angles, got shape {e.shape}")
    cls = resolve(sym)
    S = forward_from_euler(e, cls)
    ce = canonicalize_euler(e, cls)
    R = euler_to_matrix(e)
    Rc = euler_to_matrix(ce)
    d = float(np.degrees(visual_distance(R, Rc, cls)))
    return PoseInfo(int(index), np.degrees(e), np.asarray(S), np.degrees(ce), R, Rc, d)


def choice_pose_info(choice: SymChoice, R: np.ndarray, euler: np.ndarray | None = None, index: int = -1, label: str = "") -> PoseInfo:
    """The inspect data of one pose ``R`` (``(3, 3)``) under any symmetry.

    With a kappa: :func:`pose_info` (SARR, the canonic pose), from ``euler`` where given (a
    grid pose's own angles).  Without: no SARR; the "canonic" pose is the orbit member
    nearest the identity (:func:`sarr_viz.groups.nearest_to_identity`).  Both add the
    harmonic embedding, the group and ``|G|``.
    """
    R = np.asarray(R, np.float64).reshape(3, 3)
    e = np.asarray(euler, np.float64) if euler is not None else np.asarray(matrix_to_euler(R))
    if choice.cls is not None:
        info = pose_info(e, choice.cls, index)
    else:
        Rc = nearest_to_identity(R, choice.group)
        d = float(np.degrees(group_distance(R, Rc, choice.group)))
        info = PoseInfo(int(index), np.degrees(e), None, np.degrees(np.asarray(matrix_to_euler(Rc))), R, Rc, d)
    h = np.asarray(harmonic.encode(info.R, choice.group)) if choice.harmonic else None
    return replace(info, harmonic=h, harmonic_names=choice.harmonic, group=choice.group.describe(), order=choice.order_text, label=label)


def _harmonic_line(info: PoseInfo, shown: int = 9) -> str:
    if info.harmonic is None or not len(info.harmonic):
        return ""
    vals = " · ".join(f"{n.removeprefix('h:')} {v:+.3f}" for n, v in list(zip(info.harmonic_names, info.harmonic))[:shown])
    more = f" … ({len(info.harmonic)} in all)" if len(info.harmonic) > shown else ""
    return f"harmonic: {vals}{more}\n\n"


def pose_markdown(info: PoseInfo, sym: SymLike | SymChoice) -> str:
    """A compact Markdown table of one pose for the GUI panel."""
    name, kappa = (sym.name, None if sym.cls is None else sym.cls.kappa_str) if isinstance(sym, SymChoice) else (resolve(sym).name, resolve(sym).kappa_str)
    a, b, g = info.euler_deg
    ca, cb, cg = info.canonic_deg
    cb = float(np.mod(cb + 180.0, 360.0) - 180.0)  # beta as the box shows it, in [-180, 180): -140, not 220
    canon = "canonic" if info.sarr is not None else "nearest the identity"
    head = f"κ = {kappa}" if kappa is not None else "no kappa: no SARR"
    sarr = "" if info.sarr is None else "SARR: " + " · ".join(f"{n} {info.sarr[component_index(n)]:+.3f}" for n in COMPONENTS) + "\n\n"
    ok = "✓" if info.d_G_deg < 1e-3 else f"⚠ {info.d_G_deg:.2f}°"
    return (
        f"**{info.title}** ({name}, {head})\n\n"
        f"| | α | β | γ |\n|---|---|---|---|\n"
        f"| raw (deg) | {a:.1f} | {b:.1f} | {g:.1f} |\n"
        f"| {canon} (deg) | {ca:.1f} | {cb:.1f} | {cg:.1f} |\n\n"
        f"{sarr}{_harmonic_line(info)}"
        f"d_G(raw, {canon}) = {info.d_G_deg:.2g}° {ok}"
    )


def _angles(e_deg: np.ndarray) -> str:
    return "(" + ", ".join(f"{v:.1f}" for v in np.asarray(e_deg, np.float64)) + ")°"


def _sarr_gap(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Largest absolute component difference of ``(..., 2, 3)`` SARR arrays."""
    return np.abs(np.asarray(A) - np.asarray(B)).reshape(*np.shape(A)[:-2], 6).max(axis=-1)


def _p2_reason(R: np.ndarray, euler: np.ndarray, index: int, d_deg: np.ndarray, sym: Any) -> str:
    """Why pose ``index`` fails P2: the visually identical pose whose SARR differs most."""
    S_i = forward_from_euler(euler[index], sym)
    twins = np.flatnonzero(d_deg < TWIN_DEG)
    twins = twins[twins != index]
    if len(twins):
        gap = _sarr_gap(forward_from_euler(euler[twins], sym), S_i)
        k = int(np.argmax(gap))
        if gap[k] > P2_TOL:
            j = int(twins[k])
            return (
                f"**P2 fails**: grid pose #{j} {_angles(np.degrees(euler[j]))} looks identical "
                f"(d_G = {d_deg[j]:.1g}°) but its SARR differs by **{gap[k]:.3f}** (largest component)"
            )
    # The partner is off the grid: R @ g for an element g of the symmetry group.
    G = symmetry_group(sym).sample(12)
    G = G[rotation_angle(G) > 1e-9]
    Rg = R[index] @ G
    gap = _sarr_gap(forward_from_euler(matrix_to_euler(Rg), sym), S_i)
    k = int(np.argmax(gap))
    return (
        f"**P2 fails**: R·g with g a {math.degrees(float(rotation_angle(G[k]))):.0f}° turn of the symmetry group, "
        f"Euler {_angles(np.degrees(matrix_to_euler(Rg[k])))}, looks identical but its SARR differs by **{gap[k]:.3f}**"
    )


def _p4_reason(result: CheckResult, euler: np.ndarray, index: int, d_deg: np.ndarray, step_deg: float, sym: Any) -> str:
    """Why pose ``index`` fails P4: its Lipschitz estimate, the limit, the steepest neighbour."""
    L = float(result.p4.lipschitz[index])
    text = f"**P4 fails**: local Lipschitz estimate L = **{L:.3g}**, above the limit {result.p4.lipschitz_limit:.3g}"
    if bool(result.p4.jump[index]):
        text += " (a jump: SARR changes by more than 1e-3 under a 1e-6 rad turn)"
    partner = int(result.p4.partner[index])
    if partner >= 0:  # the pair the check took L from (not another neighbour)
        j = partner
        gap_j = float(np.linalg.norm(forward_from_euler(euler[j], sym) - forward_from_euler(euler[index], sym))) if result.representation == "sarr" else math.nan
        shown = f"|ΔSARR| = {gap_j:.3f}, " if math.isfinite(gap_j) else ""
        return text + f"; L comes from the pair with grid pose #{j} {_angles(np.degrees(euler[j]))}: d_G = {d_deg[j]:.2f}°, {shown}ratio {L:.3g}"
    return text + "; L comes from a small turn at this pose (the check's 1e-6 rad turns), not from a grid neighbour"


def explain_violation(result: CheckResult, index: int, step_deg: float) -> str | None:
    """Why a grid pose fails P2 or P4 in a check (Markdown), or None where both hold.

    P2: the grid pose (or the pose ``R @ g`` off the grid) that looks identical (``d_G``
    below 1e-4 deg) but has the most different SARR.  P4: the local Lipschitz estimate
    and limit of the check, and the pair it comes from (a grid neighbour or a small turn).  Gimbal-lock poses are named as such.

    Args:
        result: the check of the grid (``result.grid`` holds the poses).
        index: the pose (row of ``result.grid.euler``).
        step_deg: the grid step (degrees) that bounds the neighbourhood searched.
    """
    p2, p4 = violation_masks(result)
    i = int(index)
    gimbal = bool(np.asarray(result.gimbal)[i])
    if not (p2[i] or p4[i] or gimbal):
        return None
    sym = result.sym
    R = np.asarray(result.grid.matrices)
    euler = np.asarray(result.grid.euler)
    d_deg = np.degrees(visual_distance(R[i], R, sym))
    lines = []
    if p2[i]:
        lines.append(_p2_reason(R, euler, i, d_deg, sym))
    if p4[i]:
        lines.append(_p4_reason(result, euler, i, d_deg, step_deg, sym))
    if gimbal:
        lines.append("at gimbal lock (β = ±90°): every Euler-based representation is discontinuous here, so P4 is not judged")
    return "\n\n".join(lines)


def depth_to_rgb(depth: np.ndarray, cmap: str = "viridis", background: tuple[int, int, int] = (255, 255, 255)) -> np.ndarray:
    """Colour a ``(H, W)`` depth image (mm, 0 = background): near bright, far dark."""
    d = np.asarray(depth, dtype=np.float64)
    if d.ndim != 2:
        raise ValueError(f"expected a (H, W) depth image, got shape {d.shape}")
    valid = d > 0
    out = np.empty((*d.shape, 3), np.uint8)
    out[:] = background
    if valid.any():
        lo, hi = float(d[valid].min()), float(d[valid].max())
        span = hi - lo if hi > lo else 1.0
        # Near (small z) maps to the top of the colormap.
        u = 1.0 - (d[valid] - lo) / span
        out[valid] = values_to_rgb(u, cmap, vmin=0.0, vmax=1.0)
    return out


def depth_image(mesh: Any, R: np.ndarray, size: int = 160, cmap: str = "viridis") -> tuple[np.ndarray, np.ndarray]:
    """Render the mesh at rotation ``R`` (camera looking down +z at the object centre).

    Returns:
        ``(depth_mm (size, size) float32, rgb (size, size, 3) uint8)``.  Raises
        :class:`sarr_viz.render.RenderError` where offscreen rendering is unavailable.
    """
    renderer = get_renderer(size, size)
    dist = fit_distance(mesh, renderer.K, size, fill=0.85)
    depth = renderer.render_depth(mesh, np.asarray(R, np.float64), np.array([0.0, 0.0, dist]))
    return depth, depth_to_rgb(depth, cmap)


def side_by_side(left: np.ndarray, right: np.ndarray, gap: int = 4) -> np.ndarray:
    """Two ``(H, W, 3)`` images next to each other with a white gap."""
    h = max(left.shape[0], right.shape[0])
    pad = np.full((h, gap, 3), 255, np.uint8)
    return np.concatenate([left, pad, right], axis=1)


def _draw_axes(img: np.ndarray, R: np.ndarray, t: np.ndarray, K: np.ndarray, length: float, label: str) -> np.ndarray:
    """The object's x, y, z axes (red, green, blue) drawn over a render, and a caption."""
    pil = Image.fromarray(img)
    draw = ImageDraw.Draw(pil)

    def project(p: np.ndarray) -> tuple[float, float]:
        q = K @ p
        return (float(q[0] / q[2]), float(q[1] / q[2]))

    o = project(t)
    for k in np.argsort(-(R[2] * length)):  # far axes first, so near ones stay on top
        end = project(t + R[:, k] * length)
        draw.line([o, end], fill=AXIS_RGB[int(k)], width=3)
    draw.text((4, 3), label, fill=(20, 20, 20))
    return np.asarray(pil)


def pose_inset(mesh: Any, poses: Sequence[tuple[str, np.ndarray, Sequence[int]]], size: int = 150) -> np.ndarray:
    """Shaded renders of one mesh in several poses, side by side, each with its axes.

    The camera looks down +z at the object centre (the pose's ``R`` maps model to camera
    coordinates, as in BOP), so the inset shows each pose as a camera would see it,
    whatever the 3D view's camera does.

    Args:
        mesh: ``trimesh.Trimesh`` (mm).
        poses: ``(caption, R (3, 3), rgb)`` per tile.
        size: tile side in pixels.

    Returns:
        ``(size, n * size + gaps, 3)`` uint8.  Raises :class:`sarr_viz.render.RenderError`
        where offscreen rendering is unavailable.
    """
    renderer = get_renderer(size, size)
    d = fit_distance(mesh, renderer.K, size, fill=0.72)
    t = np.array([0.0, 0.0, d])
    r = float(np.sqrt((np.asarray(mesh.vertices, np.float64) ** 2).sum(axis=1).max()))
    tiles = []
    for caption, R, rgb in poses:
        R = np.asarray(R, np.float64)
        img = renderer.render_color([(mesh, R, t, (*rgb, 255))], ambient=0.45)
        tiles.append(_draw_axes(img, R, t, renderer.K, 0.95 * r, caption))
    out = tiles[0]
    for tile in tiles[1:]:
        out = side_by_side(out, tile)
    return out
