"""Headless figures (matplotlib, Agg): the paper's Fig. 2 grid, curves, checks, orbits on the sphere, recalls, overlays.

Every figure has a ``*_figure(...) -> matplotlib.figure.Figure`` builder and a
``plot_*(out, ...) -> Path`` that checks the output path first and saves deterministically
(see :mod:`sarr_viz.plot.common`).  Importing this package is light: matplotlib is imported
when a figure is built.
"""

from __future__ import annotations

from .common import FORMATS, output_format, save_figure
from .grid import default_component, grid_figure, plot_grid, symmetry_boundaries

__all__ = [
    "FORMATS",
    "output_format",
    "save_figure",
    "default_component",
    "grid_figure",
    "plot_grid",
    "symmetry_boundaries",
]
