"""Inspect one pose: its angles, SARR values, canonic pose and a rendered depth image.

Used by the explorer's inspect panel when a glyph or a grid point is clicked; the
functions are plain numpy and usable without a server.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..colors import values_to_rgb
from ..sarr import COMPONENTS, canonicalize_euler, component_index, euler_to_matrix, forward_from_euler
from ..symmetry import SymLike, resolve, visual_distance

__all__ = ["PoseInfo", "pose_info", "pose_markdown", "depth_image", "depth_to_rgb"]


@dataclass(frozen=True)
class PoseInfo:
    """What the inspect panel shows for one grid pose.

    Attributes:
        index: row in the grid.
        euler_deg: ``(3,)`` the pose's intrinsic XYZ angles in degrees (as on the grid).
        sarr: ``(2, 3)`` SARR values (rows sines, cosines; columns alpha, beta, gamma).
        canonic_deg: ``(3,)`` canonic angles in degrees, each in ``[0, 360/kappa)``.
        R, R_canonic: ``(3, 3)`` raw and canonic rotations.
        d_G_deg: visual distance between them in degrees (0 where P1 holds).
    """

    index: int
    euler_deg: np.ndarray
    sarr: np.ndarray
    canonic_deg: np.ndarray
    R: np.ndarray
    R_canonic: np.ndarray
    d_G_deg: float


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


def pose_markdown(info: PoseInfo, sym: SymLike) -> str:
    """A compact Markdown table of one pose for the GUI panel."""
    cls = resolve(sym)
    a, b, g = info.euler_deg
    ca, cb, cg = info.canonic_deg
    vals = " · ".join(f"{name} {info.sarr[component_index(name)]:+.3f}" for name in COMPONENTS)
    ok = "✓" if info.d_G_deg < 1e-3 else f"⚠ {info.d_G_deg:.2f}°"
    return (
        f"**pose #{info.index}** ({cls.name}, κ = {cls.kappa_str})\n\n"
        f"| | α | β | γ |\n|---|---|---|---|\n"
        f"| raw (deg) | {a:.1f} | {b:.1f} | {g:.1f} |\n"
        f"| canonic (deg) | {ca:.1f} | {cb:.1f} | {cg:.1f} |\n\n"
        f"SARR: {vals}\n\n"
        f"d_G(raw, canonic) = {info.d_G_deg:.2g}° {ok}"
    )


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
    from ..render import fit_distance, get_renderer

    renderer = get_renderer(size, size)
    dist = fit_distance(mesh, renderer.K, size, fill=0.85)
    depth = renderer.render_depth(mesh, np.asarray(R, np.float64), np.array([0.0, 0.0, dist]))
    return depth, depth_to_rgb(depth, cmap)


def side_by_side(left: np.ndarray, right: np.ndarray, gap: int = 4) -> np.ndarray:
    """Two ``(H, W, 3)`` images next to each other with a white gap."""
    h = max(left.shape[0], right.shape[0])
    pad = np.full((h, gap, 3), 255, np.uint8)
    return np.concatenate([left, pad, right], axis=1)
