"""``sarr-viz plot check``: where SARR is unique (P2) and continuous (P4) on a grid.

Draws the per-pose results of :func:`sarr_viz.analysis.check` in the same Euler-angle views
as the Fig. 2 figure (:mod:`sarr_viz.plot.grid`): the top row marks poses whose SARR differs
from that of a visually identical pose (P2 fails there), the bottom row colours each pose by
its local Lipschitz estimate ``|dSARR| / d_G`` (P4; log scale, the bound P4 is held to marked
on the colour bar) and crosses out the poses where the jump test found a discontinuity.
Poses at or next to gimbal lock, where every Euler-based representation is discontinuous,
are drawn grey-ringed.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..analysis import check
from ..colors import get_cmap
from ..errors import InputError
from ..symmetry import SymLike
from .common import DEFAULT_DPI, check_dpi, check_output, new_figure, parse_size, plot_style, save_figure
from .grid import draw_boundaries, frame_panel
from .panels import EulerPanel, boundary_text, class_title, euler_panel, resolve_class

__all__ = ["check_figure", "plot_check", "DEFAULT_CHECK_BETAS"]

DEFAULT_CHECK_BETAS = (-90.0, -45.0, 0.0, 45.0, 90.0)
_OK = "#5cb85c"
_BAD = "#d62728"
_GIMBAL = "#9e9e9e"


def _fmt(x: float) -> str:
    if not math.isfinite(x):
        return "n/a"
    return f"{x:.2g}" if abs(x) < 0.01 or abs(x) >= 1000 else f"{x:.3g}"


def _summary(res: Any) -> str:
    q = res.status
    parts = [
        f"P1 max {_fmt(res.p1.max_deg)}° ({q('P1')})",
        f"P2 {res.p2.violations} of {res.p2.pairs_checked} pairs differ ({q('P2')})",
        f"P3 max {_fmt(res.p3.max_deg)}° ({q('P3')})",
        f"P4 L max {_fmt(res.p4.lipschitz_max)} vs bound {_fmt(res.p4.lipschitz_limit)}, "
        f"{int((res.p4.jump & ~res.gimbal).sum())} jumps off gimbal lock ({q('P4')})",
    ]
    return "  ·  ".join(parts[:3]) + "\n" + parts[3]


def _snap_betas(avail: np.ndarray, wanted: Sequence[float]) -> list[float]:
    """Nearest grid beta for each wanted value (ties towards 0), duplicates dropped."""
    out: list[float] = []
    for w in wanted:
        d = np.abs(avail - w)
        cand = avail[np.isclose(d, d.min())]
        b = float(cand[np.argmin(np.abs(cand))])
        if b not in out:
            out.append(b)
    return out


def check_figure(
    sym: SymLike | None = None,
    space: str | None = None,
    step: float | None = None,
    kappa: str | Sequence[float] | None = None,
    betas: Sequence[float] | None = None,
    size: str | tuple[float, float] | None = None,
    dpi: float = DEFAULT_DPI,
    result: Any = None,
    group: str | None = None,
) -> Any:
    """Build the P2/P4 figure.

    Args:
        sym, kappa, group: the class (default T-LESS II), as for :func:`sarr_viz.plot.grid.grid_figure`.
        space: ``T``, ``T1``, ``T2`` or ``so3`` (default the class's space).
        step: grid step in degrees.
        betas: SO(3) only: the beta slices (default :data:`DEFAULT_CHECK_BETAS`, snapped to
            the grid; +-90 deg show gimbal lock).
        size, dpi: figure size (``"14x6"`` inches or ``"2100x900px"``) and resolution.
        result: a ready :class:`sarr_viz.analysis.CheckResult` (else it is computed).

    Returns:
        ``matplotlib.figure.Figure``.
    """
    dpi = check_dpi(dpi)
    if result is None:
        cls = resolve_class(sym, kappa, group)
        result = check(cls, space or cls.space, step=step)
    cls = result.sym
    grid = result.grid
    if not grid.blocks:
        raise InputError(f"plot check draws structured grids (T, T1, T2, so3), not {grid.name}")
    so3 = grid.name.startswith("so3")
    if so3:
        avail = np.unique(np.round(grid.euler_deg[:, 1], 6))
        panels = [euler_panel(grid, cls, b) for b in _snap_betas(avail, betas or DEFAULT_CHECK_BETAS)]
    else:
        if betas:
            raise InputError("--beta applies to the so3 space only")
        panels = [euler_panel(grid, cls)]
    with plot_style():
        return _draw(result, panels, so3, size, dpi)


def _lipschitz_norm(res: Any) -> Any:
    """The log colour scale of the local Lipschitz estimates, wide enough to show the P4 bound."""
    from matplotlib.colors import LogNorm

    L = np.asarray(res.p4.lipschitz, dtype=np.float64)
    finite = L[np.isfinite(L) & (L > 0)]
    vmax = max(float(finite.max()) if finite.size else 1.0, res.p4.lipschitz_limit * 1.5 if math.isfinite(res.p4.lipschitz_limit) else 1.0)
    vmin = max(min(float(finite.min()) if finite.size else 0.1, 0.5), vmax * 1e-3)
    return LogNorm(vmin=vmin, vmax=vmax)


def _lipschitz_colorbar(fig: Any, axes: list[Any], norm: Any, limit: float) -> None:
    import matplotlib

    sm = matplotlib.cm.ScalarMappable(norm=norm, cmap=get_cmap("viridis"))
    cb = fig.colorbar(sm, ax=axes, shrink=0.95, pad=0.015, aspect=20)
    nice = [v * 10.0**e for e in range(-3, 5) for v in (1.0, 2.0, 5.0)]
    shown = [t for t in nice if norm.vmin <= t <= norm.vmax]
    cb.set_ticks(shown, labels=[f"{t:g}" for t in shown])
    cb.minorticks_off()
    cb.set_label("local Lipschitz |ΔSARR| / $d_G$ (red: the P4 bound)")
    if math.isfinite(limit) and norm.vmin < limit < norm.vmax:
        cb.ax.axhline(limit, color="white", lw=2.4)
        cb.ax.axhline(limit, color=_BAD, lw=1.4)


def _p2_panel(ax: Any, res: Any, panel: EulerPanel, s: float) -> None:
    """Green where SARR is unique, red where it is not, grey at gimbal lock."""
    idx = panel.index
    bad, gim = np.asarray(res.p2.bad)[idx], np.asarray(res.gimbal)[idx]
    colors = np.where(bad, _BAD, np.where(gim, _GIMBAL, _OK))
    ax.scatter(panel.x, panel.y, s=s, c=list(colors), linewidths=0, zorder=2)


def _p4_panel(ax: Any, res: Any, panel: EulerPanel, s: float, norm: Any) -> None:
    """The local Lipschitz estimate per pose, gimbal lock ringed grey, jumps crossed red."""
    idx = panel.index
    L = np.asarray(res.p4.lipschitz, dtype=np.float64)[idx]
    gim, jump = np.asarray(res.gimbal)[idx], np.asarray(res.p4.jump)[idx]
    c = get_cmap("viridis")(norm(np.where(np.isfinite(L) & (L > 0), L, norm.vmin)))
    c[~np.isfinite(L)] = (1.0, 1.0, 1.0, 1.0)
    ax.scatter(panel.x, panel.y, s=s, c=c, linewidths=0, zorder=2)
    if gim.any():
        ax.scatter(panel.x[gim], panel.y[gim], s=s * 1.8, facecolors="none", edgecolors=_GIMBAL, linewidths=0.6, zorder=2.2)
    if jump.any():
        ax.scatter(panel.x[jump], panel.y[jump], s=s * 1.3, marker="x", c=_BAD, linewidths=0.9, zorder=3)


def _check_legend(fig: Any, res: Any, drawn: list[str], so3: bool) -> None:
    from matplotlib.lines import Line2D

    n_bad, n_gim, n_jump = int(res.p2.bad.sum()), int(res.gimbal.sum()), int(res.p4.jump.sum())
    handles = [
        Line2D([], [], ls="", marker="o", mfc=_OK, mec="none", ms=6),
        Line2D([], [], ls="", marker="o", mfc=_BAD, mec="none", ms=6),
        Line2D([], [], ls="", marker="o", mfc=_GIMBAL, mec="none", ms=6),
        Line2D([], [], ls="", marker="x", mec=_BAD, mew=1.2, ms=6),
    ]
    labels = [
        "unique (SARR equal for every symmetric copy)",
        f"not unique ({n_bad} poses)",
        f"at/next to gimbal lock ({n_gim} poses)",
        f"discontinuity found by the jump test ({n_jump} poses)",
    ]
    if drawn:
        handles.append(Line2D([], [], color="#ff8c00", lw=1.6))
        labels.append(f"symmetry boundary {boundary_text(res.sym, list(dict.fromkeys(drawn)))}")
    fig.legend(handles, labels, loc="outside lower center", ncols=3 if so3 else 2, frameon=False)


def _draw(res: Any, panels: list[EulerPanel], so3: bool, size: Any, dpi: float) -> Any:
    cls, grid = res.sym, res.grid
    n = len(panels)
    default = (3.0 * n + 1.6, 6.4) if so3 else (10.0, 4.8)
    fig = new_figure(parse_size(size, dpi, default), dpi)
    if so3:
        axes = np.asarray(fig.subplots(2, n, sharex=True, sharey=True)).reshape(2, n)
    else:
        axes = np.asarray(fig.subplots(1, 2)).reshape(2, 1)
    where = f"SO(3) (Euler grid every {grid.name.split('@')[-1]}°)" if so3 else f"{grid.name} ({len(grid)} poses)"
    fig.suptitle(f"Where SARR holds for {class_title(cls)} on {where}\n{_summary(res)}", fontsize=10)
    norm = _lipschitz_norm(res)
    _lipschitz_colorbar(fig, list(axes[1]) if so3 else [axes[1, 0]], norm, res.p4.lipschitz_limit)
    fig.get_layout_engine().execute(fig)
    drawn: list[str] = []
    for j, panel in enumerate(panels):
        for row in (0, 1):
            ax = axes[row, j]
            s = frame_panel(ax, panel, cls)
            if row == 0:
                _p2_panel(ax, res, panel, s)
            else:
                _p4_panel(ax, res, panel, s, norm)
            drawn += draw_boundaries(ax, cls, panel.xlim, panel.ylim)
            ax.set_title(("P2 uniqueness" if row == 0 else "P4 continuity") + (f", {panel.title}" if so3 else ""))
            if so3 and row == 0:
                ax.set_xlabel("")
            if so3 and j > 0:
                ax.set_ylabel("")
    _check_legend(fig, res, drawn, so3)
    return fig


def plot_check(out: str | os.PathLike, **kwargs: Any) -> Path:
    """Build :func:`check_figure` (same keyword arguments) and save it (png, pdf, svg)."""
    check_output(out)
    return save_figure(check_figure(**kwargs), out)
