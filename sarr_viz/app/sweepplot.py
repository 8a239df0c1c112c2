"""The upload panel's small plot of ``detect --sweep``: the detected group against the tolerance.

:func:`sarr_viz.geometry.detect.tolerance_sweep` returns one step per group, loosest first,
each with the range of tolerances (fractions of the diameter) it is the answer for.  The plot
draws each step as a horizontal segment over its range (log tolerance axis), higher for a larger
group (``inf`` at the top), labelled with the group type; a user reads off at which tolerance a
near-symmetric mesh gains or loses a symmetry.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

__all__ = ["sweep_image", "sweep_caption", "group_rank"]


def group_rank(steps: Sequence[dict]) -> dict[str, int]:
    """Height of each group type in the plot: by order, continuous groups above every finite one
    (``Cinf`` below ``Dinf`` below ``SO3``), ties by name."""
    cont = {"Cinf": 0, "Dinf": 1, "SO3": 2}

    def key(g: dict) -> tuple:
        order = g["order"]
        return (1, cont.get(g["type"], 3), g["type"]) if order == "inf" else (0, float(order), g["type"])

    groups = {s["group"]["type"]: s["group"] for s in steps}
    return {t: i for i, t in enumerate(sorted(groups, key=lambda t: key(groups[t])))}


def sweep_image(steps: Sequence[dict], width_px: int = 320, height_px: int = 190) -> np.ndarray:
    """The sweep as an RGB image (matplotlib's Agg canvas, no pyplot: safe in server threads).

    Args:
        steps: :func:`~sarr_viz.geometry.detect.tolerance_sweep`'s list (``group`` with ``type``
            and ``order``, ``from_fraction``, ``to_fraction``); empty gives an empty plot.
        width_px, height_px: image size.

    Returns:
        ``(height_px, width_px, 3)`` uint8.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    dpi = 100
    fig = Figure(figsize=(width_px / dpi, height_px / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.2, 0.24, 0.76, 0.66))
    rank = group_rank(steps)
    for s in steps:
        lo, hi, y = float(s["from_fraction"]), float(s["to_fraction"]), rank[s["group"]["type"]]
        lo = min(lo, hi / 1.05)  # a step that holds at one tolerance only: a short mark
        ax.plot([lo, hi], [y, y], lw=3, color="tab:blue", solid_capstyle="butt")
        ax.text(math.sqrt(lo * hi), y, s["group"]["type"], ha="center", va="bottom", fontsize=7)
    for a, b in zip(steps, steps[1:]):  # where the group changes
        ax.plot([b["to_fraction"]] * 2, [rank[a["group"]["type"]], rank[b["group"]["type"]]], lw=0.8, ls=":", color="grey")
    ax.set_xscale("log")
    ax.set_yticks(range(len(rank)), list(rank), fontsize=7)
    ax.set_ylim(-0.6, max(len(rank) - 0.4, 0.6))
    ax.tick_params(axis="x", labelsize=7)
    ax.set_xlabel("tolerance (fraction of the diameter)", fontsize=7)
    ax.set_title("detected group vs tolerance", fontsize=8)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def sweep_caption(steps: Sequence[dict[str, Any]]) -> str:
    """One line under the plot: each group with the tolerance it holds down to (mm)."""
    return "; ".join(f"{s['group']['type']} down to {s['from_mm']:.3g} mm" for s in steps)
