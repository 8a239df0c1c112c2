"""Component -> colour: the one mapping used by the viser app and the matplotlib figures.

SARR components lie in [-1, 1]; they are mapped through a matplotlib colormap with the
fixed range [-1, 1] so that equal colours mean equal values in every view.
"""

from __future__ import annotations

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
    "get_cmap",
    "colorbar_image",
    "GT_COLOR",
    "PRED_COLOR",
    "CANONIC_COLOR",
    "BOUNDARY_COLOR",
]

DEFAULT_CMAP = "turbo"
COLORMAPS = ("turbo", "viridis", "plasma", "coolwarm", "RdBu_r", "twilight", "cividis", "gray")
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


def colorbar_image(cmap: str = DEFAULT_CMAP, width: int = 256, height: int = 16) -> np.ndarray:
    """A horizontal colour bar (``height x width x 3`` uint8), -1 on the left, +1 on the right."""
    row = values_to_rgb(np.linspace(-1.0, 1.0, width), cmap)
    return np.repeat(row[None], height, axis=0)
