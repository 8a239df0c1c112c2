"""Component -> colour: the one mapping used by the viser app and the matplotlib figures.

SARR components lie in [-1, 1]; they are mapped through a matplotlib colormap with the
fixed range [-1, 1] so that equal colours mean equal values in every view (the harmonic
embedding's components too: it has unit norm, so each lies in [-1, 1]).  A signed
component needs a colormap whose two ends differ: cyclic maps (``twilight``, ``hsv``) give
-1 and +1 one colour and are refused for it (:func:`check_signed_cmap`).  An *angle* (the
in-plane angle of the orbit views) is the opposite case: it needs a cyclic map, so 0 and
2 pi look alike (:func:`angle_to_rgb`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .errors import InputError
from .sarr import COMPONENTS, component_index

__all__ = [
    "COLORMAPS",
    "DEFAULT_CMAP",
    "COMPONENT_LABELS",
    "component_values",
    "values_to_rgb",
    "angle_to_rgb",
    "angle_to_rgba",
    "HUE_CMAP",
    "get_cmap",
    "check_signed_cmap",
    "colorbar_image",
    "colorbar_with_ticks",
    "ERROR_CMAP",
    "ERROR_RANGE_DEG",
    "GT_COLOR",
    "PRED_COLOR",
    "CANONIC_COLOR",
    "BOUNDARY_COLOR",
]

DEFAULT_CMAP = "turbo"
# The cyclic colormap of in-plane angles (the orbit views: ``plot so3`` and the explorer's sphere).
HUE_CMAP = "hsv"
# Colormaps offered for the signed SARR components: none cyclic (-1 and +1 must differ).
COLORMAPS = ("turbo", "viridis", "plasma", "coolwarm", "RdBu_r", "cividis", "gray")
# Rotational errors (degrees) in the predictions overlay: dark = small, yellow = at or above the top.
ERROR_CMAP = "viridis"
ERROR_RANGE_DEG = (0.0, 45.0)
# Ends of a colormap closer than this (RGB in [0, 1], Euclidean) count as one colour.
_CYCLIC_END_DISTANCE = 0.15
COMPONENT_LABELS = {
    "s_alpha": r"$s_\alpha$",
    "s_beta": r"$s_\beta$",
    "s_gamma": r"$s_\gamma$",
    "c_alpha": r"$c_\alpha$",
    "c_beta": r"$c_\beta$",
    "c_gamma": r"$c_\gamma$",
}
# Overlay colours (RGB 0-255): ground truth green, prediction blue (the paper's Fig. 6).
GT_COLOR = (40, 180, 60)
PRED_COLOR = (40, 90, 230)
CANONIC_COLOR = (240, 160, 30)
BOUNDARY_COLOR = (255, 140, 0)


def get_cmap(name: str = DEFAULT_CMAP) -> Any:
    """The matplotlib colormap object (raises InputError naming the choices)."""
    import matplotlib

    try:
        return matplotlib.colormaps[name]
    except KeyError:
        raise InputError(f"unknown colormap {name!r}; try one of {', '.join(COLORMAPS)}") from None


def check_signed_cmap(name: str) -> None:
    """Raise InputError if a colormap cannot show a signed value: its -1 and +1 ends look
    alike (a cyclic map such as ``twilight``)."""
    cm = get_cmap(name)
    ends = np.asarray(cm([0.0, 1.0]))[:, :3]
    if float(np.linalg.norm(ends[0] - ends[1])) < _CYCLIC_END_DISTANCE:
        raise InputError(
            f"colormap {name!r} is cyclic: it maps -1 and +1 to one colour, so a signed SARR component "
            f"cannot be read; use one of {', '.join(COLORMAPS)}"
        )


def component_values(sarr_values: np.ndarray, component: str) -> np.ndarray:
    """One named component (``"s_gamma"``...) of ``(..., 2, 3)`` SARR arrays -> ``(...)``."""
    if component not in COMPONENTS:
        raise InputError(f"unknown component {component!r}; choose from {', '.join(COMPONENTS)}")
    row, col = component_index(component)
    return np.asarray(sarr_values)[..., row, col]


def values_to_rgb(values: np.ndarray, cmap: str = DEFAULT_CMAP, vmin: float = -1.0, vmax: float = 1.0) -> np.ndarray:
    """Map values to ``(..., 3)`` uint8 RGB through ``cmap`` on the fixed range [vmin, vmax]."""
    cm = get_cmap(cmap)
    v = np.asarray(values, dtype=np.float64)
    u = np.clip((v - vmin) / (vmax - vmin), 0.0, 1.0)
    u = np.where(np.isfinite(u), u, 0.5)
    # Sample the colormap once into a 256-entry table: fast for 10^5+ points.
    lut = (cm(np.linspace(0.0, 1.0, 256))[:, :3] * 255.0 + 0.5).astype(np.uint8)
    return lut[np.round(u * 255).astype(np.int64)]


def angle_to_rgba(psi: np.ndarray, cmap: str = HUE_CMAP) -> np.ndarray:
    """Angles ``psi`` (radians, ``(...)``) -> ``(..., 4)`` RGBA floats on a cyclic colormap.

    ``psi`` is taken modulo ``2 pi`` and mapped linearly onto the whole colormap, so 0 and
    ``2 pi`` get one colour (the colormap should be cyclic, e.g. ``hsv``).  The one in-plane
    hue of the orbit figures and the explorer.
    """
    u = np.mod(np.asarray(psi, dtype=np.float64), 2.0 * math.pi) / (2.0 * math.pi)
    return np.asarray(get_cmap(cmap)(u), dtype=np.float64)


def angle_to_rgb(psi: np.ndarray, cmap: str = HUE_CMAP) -> np.ndarray:
    """:func:`angle_to_rgba` as ``(..., 3)`` uint8 RGB (the explorer's colours)."""
    return (angle_to_rgba(psi, cmap)[..., :3] * 255.0 + 0.5).astype(np.uint8)


def colorbar_image(cmap: str = DEFAULT_CMAP, width: int = 256, height: int = 16) -> np.ndarray:
    """A horizontal colour bar (``height x width x 3`` uint8), -1 on the left, +1 on the right."""
    row = values_to_rgb(np.linspace(-1.0, 1.0, width), cmap)
    return np.repeat(row[None], height, axis=0)


def colorbar_with_ticks(
    cmap: str = DEFAULT_CMAP,
    label: str = "",
    ticks: tuple[float, ...] = (-1.0, -0.5, 0.0, 0.5, 1.0),
    width_px: int = 320,
    height_px: int = 64,
    vrange: tuple[float, float] = (-1.0, 1.0),
) -> np.ndarray:
    """A horizontal colour bar from -1 to +1 (or ``vrange``) with tick marks and labels, as an image.

    Drawn by matplotlib (no pyplot, so it is safe in server threads).

    Args:
        cmap: colormap name.
        label: text under the bar (e.g. the component).
        ticks: tick values in ``vrange``.
        width_px, height_px: image size.
        vrange: the values at the bar's ends.

    Returns:
        ``(height_px, width_px, 3)`` uint8 RGB.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colorbar import ColorbarBase
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure

    dpi = 100
    fig = Figure(figsize=(width_px / dpi, height_px / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.04, 0.52, 0.92, 0.38))
    bar = ColorbarBase(ax, cmap=get_cmap(cmap), norm=Normalize(*vrange), orientation="horizontal", ticks=list(ticks))
    bar.ax.tick_params(labelsize=8, length=4, width=1)
    fmt = "{:+g}" if vrange[0] < 0 else "{:g}"
    bar.ax.set_xticklabels([fmt.format(t).replace("+0", "0").replace("-", "−") for t in ticks])
    if label:
        bar.set_label(label, fontsize=8, labelpad=1)
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    return np.ascontiguousarray(rgba[..., :3])
