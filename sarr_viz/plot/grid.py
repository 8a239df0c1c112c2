"""The paper's Fig. 2: a rotation grid in Euler-angle space coloured by one SARR component.

Panel (a) draws every pose of the grid as a dot at its Euler angles (degrees), coloured by a
SARR component through the project's one colour mapping (:mod:`sarr_viz.colors`, fixed range
[-1, 1]); the symmetry boundaries are orange lines and the class's glyph is drawn, rotated to
its pose, at a sparse subset of the dots.  Panel (b) zooms in on a symmetry boundary: similar
colours on both sides show that SARR is continuous there.

Views by rotation space:

* ``T``, ``T1``, ``T2`` (beta = 0): alpha across, gamma up.  ``T``'s alpha values 275..355 deg
  sit left of 5..85 deg (the axis runs 270 -> 360 = 0 -> 90), so neighbouring views touch.
* ``so3``: a row of beta slices (alpha across, gamma up), by default beta = -60, -30, 0, 30,
  60 deg, the principal Euler branch; values are SARR of the rotation matrices, exactly what
  :func:`sarr_viz.sarr.forward` gives for a pose read from a file.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Sequence

import numpy as np

from ..colors import BOUNDARY_COLOR, COMPONENT_LABELS, DEFAULT_CMAP, component_values, get_cmap, values_to_rgb
from ..errors import InputError
from ..grids import RotationGrid, make_grid
from ..sarr import COMPONENTS, forward
from ..symmetry import SymLike, SymmetryClass, format_kappa, resolve
from .common import (
    DEFAULT_DPI,
    check_dpi,
    check_output,
    new_figure,
    parse_size,
    plot_style,
    save_figure,
)
from .glyphs import Glyph, draw_glyphs, load_glyph

__all__ = [
    "GridView",
    "default_component",
    "symmetry_boundaries",
    "grid_view",
    "grid_figure",
    "plot_grid",
    "DEFAULT_BETAS",
]

ComponentChoice = Literal["s_alpha", "s_beta", "s_gamma", "c_alpha", "c_beta", "c_gamma", "all"]
DEFAULT_BETAS = (-60.0, -30.0, 0.0, 30.0, 60.0)
_BOUNDARY = tuple(c / 255.0 for c in BOUNDARY_COLOR)
_CONST_TOL = 1e-9


def _resolve_class(sym: SymLike | None, kappa: str | Sequence[float] | None) -> SymmetryClass:
    if sym is not None and kappa is not None:
        raise InputError("give either a class (--class) or a kappa (--kappa), not both")
    return resolve(kappa if kappa is not None else (sym if sym is not None else "II"))


def _symmetry_axis(cls: SymmetryClass) -> int:
    """The axis with the largest finite kappa > 1 (ties go to z, then y), or -1 if none."""
    best, axis = 1.0, -1
    for i in (2, 1, 0):
        k = cls.kappa[i]
        if math.isfinite(k) and k > best:
            best, axis = k, i
    return axis


def default_component(sym: SymLike, values: np.ndarray | None = None) -> str:
    """The component a figure shows when none is asked for.

    The sine of the class's symmetry axis (the axis with the largest finite kappa > 1:
    ``s_gamma`` for T-LESS II and III, ``s_beta`` for V, ``s_gamma`` for a class without one).
    If ``values`` (``(N, 2, 3)`` SARR of the grid) is given and that component is constant on
    it (``s_beta`` on ``T``, where beta = 0), the first non-constant component of
    ``s_gamma, s_alpha, s_beta, c_gamma, c_alpha, c_beta`` is used instead.
    """
    cls = resolve(sym)
    axis = _symmetry_axis(cls)
    first = f"s_{('alpha', 'beta', 'gamma')[axis if axis >= 0 else 2]}"
    if values is None:
        return first
    for name in (first, "s_gamma", "s_alpha", "s_beta", "c_gamma", "c_alpha", "c_beta"):
        v = component_values(values, name)
        if np.ptp(v) > _CONST_TOL:
            return name
    return first


def symmetry_boundaries(sym: SymLike) -> dict[int, list[float]]:
    """Where the canonic interval of each Euler angle ends, in degrees, per axis.

    ``gamma = k 360 / kappa_z`` (``k = 1 .. kappa_z - 1``) and likewise for alpha (in [0, 360))
    and beta (in (-180, 180)); the class-V fold adds alpha = 180 deg.  Continuous and trivial
    axes have none.

    Returns:
        ``{0: [...], 1: [...], 2: [...]}`` degrees for alpha, beta, gamma.
    """
    cls = resolve(sym)
    out: dict[int, list[float]] = {0: [], 1: [], 2: []}
    for axis, k in enumerate(cls.kappa):
        if not math.isfinite(k) or k <= 1:
            continue
        period = 360.0 / k
        vals = [j * period for j in range(1, int(k))]
        if axis == 1:
            vals = sorted({((v + 180.0) % 360.0) - 180.0 for v in [0.0, *vals]} - {-180.0})
        out[axis] = vals
    if cls.folds_y and 180.0 not in out[0]:
        out[0] = sorted(out[0] + [180.0])
    return out


# --------------------------------------------------------------------------------------
# What a panel shows


@dataclass
class GridView:
    """One (alpha, gamma) plane of a grid, ready to draw.

    Attributes:
        title: panel title.
        x, y: ``(N,)`` display coordinates in degrees (alpha across, gamma up).
        values: ``(N, 2, 3)`` SARR of the poses.
        R: ``(N, 3, 3)`` the poses.
        xlim, ylim: axis limits (degrees).
        xticks, xticklabels: alpha ticks (labels are the true angles in [0, 360)).
        beta: the slice's beta in degrees (None for ``T``).
        x_step, y_step: grid spacing in degrees.
        index: ``(N,)`` rows of the grid shown (to look up per-pose arrays).
    """

    title: str
    x: np.ndarray
    y: np.ndarray
    values: np.ndarray
    R: np.ndarray
    xlim: tuple[float, float]
    ylim: tuple[float, float]
    xticks: list[float]
    xticklabels: list[str]
    beta: float | None
    x_step: float
    y_step: float
    index: np.ndarray

    def __len__(self) -> int:
        return int(len(self.x))


def _step(values: np.ndarray) -> float:
    u = np.unique(np.round(values, 6))
    return float(np.min(np.diff(u))) if len(u) > 1 else 10.0


def _alpha_ticks(lo: float, hi: float) -> tuple[list[float], list[str]]:
    span = hi - lo
    every = 30.0 if span <= 200 else 60.0
    start = math.ceil(lo / every) * every
    ticks = list(np.arange(start, hi + 1e-9, every))
    return ticks, [f"{t % 360:g}" for t in ticks]


def grid_view(grid: RotationGrid, sym: SymLike, beta: float | None = None) -> GridView:
    """The (alpha, gamma) plane of a T grid, or the beta slice of an SO(3) grid.

    Args:
        grid: a structured grid (``T``, ``T1``, ``T2`` or ``so3``).
        sym: the class (for the SARR values).
        beta: for an SO(3) grid, the slice (degrees; the nearest grid value is used).

    Raises:
        InputError: the grid has no poses at that beta.
    """
    e = grid.euler_deg
    betas = np.unique(np.round(e[:, 1], 6))
    if beta is None:
        if len(betas) != 1:
            raise InputError(f"grid {grid.name} has several beta values; choose a slice")
        sel = np.arange(len(grid))
        b = float(betas[0])
    else:
        b = float(betas[np.argmin(np.abs(betas - beta))])
        sel = np.flatnonzero(np.abs(e[:, 1] - b) < 1e-6)
    e = e[sel]
    R = grid.matrices[sel]
    values = forward(R, sym)
    alpha = e[:, 0] % 360.0
    # A grid that does not span all of alpha (T, T1, T2) is shown contiguous across 0/360.
    span_all = np.ptp(alpha) > 300 and len(np.unique(np.round(alpha))) * _step(alpha) >= 359
    x = alpha if span_all else ((alpha + 180.0) % 360.0) - 180.0
    xs = _step(x)
    if span_all:
        xlim = (-xs / 2, 360.0 - xs / 2)
    else:
        lo, hi = float(x.min()), float(x.max())
        xlim = (math.floor((lo - xs / 2) / 10) * 10, math.ceil((hi + xs / 2) / 10) * 10)
    ticks, labels = _alpha_ticks(*xlim)
    y = e[:, 2] % 360.0
    ys = _step(y)
    title = grid.name if beta is None else f"$\\beta$ = {b:g}°"
    return GridView(title, x, y, values, R, xlim, (-ys / 2, 360.0 - ys / 2), ticks, labels, None if beta is None else b, xs, ys, sel)


# --------------------------------------------------------------------------------------
# Drawing


def _axes_size_pt(ax: Any) -> tuple[float, float]:
    pos = ax.get_position()
    w, h = ax.figure.get_size_inches()
    return pos.width * w * 72.0, pos.height * h * 72.0


def _pitch_pt(ax: Any, view: GridView, xlim: tuple[float, float], ylim: tuple[float, float]) -> tuple[float, float]:
    """Distance between neighbouring grid poses in points, across and up."""
    w_pt, h_pt = _axes_size_pt(ax)
    return w_pt * view.x_step / (xlim[1] - xlim[0]), h_pt * view.y_step / (ylim[1] - ylim[0])


def _dot_size(ax: Any, view: GridView, xlim: tuple[float, float], ylim: tuple[float, float], fill: float = 0.8) -> float:
    """Scatter marker area (pt^2) so neighbouring dots almost touch along the tighter axis."""
    d = fill * min(_pitch_pt(ax, view, xlim, ylim))
    return float(max(d, 1.0) ** 2)


def _scatter_poses(ax: Any, view: GridView, x: np.ndarray, y: np.ndarray, rgb: np.ndarray, xlim: tuple[float, float], ylim: tuple[float, float], fill: float) -> float:
    """One marker per pose: round dots, or cells filling the grid where dots would be specks.

    Returns:
        The dot area in pt^2 (what glyph markers are sized from).
    """
    px, py = _pitch_pt(ax, view, xlim, ylim)
    size = _dot_size(ax, view, xlim, ylim, fill)
    if min(px, py) >= 3.0 or max(px, py) < 3.0 * min(px, py):
        ax.scatter(x, y, s=size, c=rgb, marker="o", linewidths=0, zorder=2)
        return size
    # A dense, anisotropic grid (e.g. gamma every 3 deg): rectangles of the cell's shape.
    w, h = 0.92 * px, 0.92 * py
    from matplotlib.path import Path as MplPath

    rect = MplPath([(-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2), (-w / 2, -h / 2)], closed=True)
    ax.scatter(x, y, s=max(w, h) ** 2, c=rgb, marker=rect, linewidths=0, zorder=2)
    return size


def _pick(values: np.ndarray, want: int, prefer: float, margin: float = 0.0) -> np.ndarray:
    """About ``want`` evenly spaced values among the sorted unique ``values``, preferring multiples of ``prefer``.

    Values closer than ``margin`` to the smallest or largest one are left out (a glyph
    there would be cut by the axes).
    """
    u = np.unique(np.round(values, 6))
    if margin > 0 and len(u) > 2:
        u = u[(u >= u[0] + margin) & (u <= u[-1] - margin)]
    if len(u) <= want:
        return u
    stride = max(1, int(round(len(u) / want)))
    best = None
    for offset in range(stride):
        cand = u[offset::stride]
        score = np.sum(np.isclose(np.mod(cand, prefer), 0.0) | np.isclose(np.mod(cand, prefer), prefer))
        if best is None or score > best[0]:
            best = (score, cand)
    return best[1]  # type: ignore[index]


def _glyph_values(kappa: float, values: np.ndarray, want: int, margin: float, lo: float = 0.0, hi: float = 360.0) -> np.ndarray:
    """Angles for a row (or column) of glyphs along one periodic axis.

    Evenly spaced grid values that include each one's symmetric copy ``+ 360 / kappa`` (so
    equal-looking poses can be compared) and are not all where ``sin(kappa angle)``
    vanishes (which would show one colour only), about ``want`` of them, at least
    ``margin`` degrees inside ``[lo, hi]``.
    """
    period = 360.0 / kappa if math.isfinite(kappa) and kappa > 1 else 360.0
    lam = kappa if math.isfinite(kappa) else 0.0
    avail = set(np.round(np.unique(values), 6).tolist())
    best: tuple[float, np.ndarray] | None = None
    for d in (45.0, 90.0, 30.0, 60.0, 40.0, 36.0, 72.0, 24.0, 20.0):
        if period < 360.0 and period % d > 1e-9:
            continue
        for off in (0.0, d / 2):
            rows = np.arange(lo + off, hi + 1e-9, d)
            rows = np.array([r for r in rows if lo + margin <= r <= hi - margin and round(r, 6) in avail])
            if len(rows) < 2:
                continue
            if lam > 1 and np.all(np.abs(np.sin(np.radians(lam * rows))) < 0.1):
                continue
            score = abs(len(rows) - want)
            if best is None or score < best[0]:
                best = (score, rows)
    return best[1] if best is not None else _pick(values, want, 45.0, margin)


def _glyph_points(view: GridView, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Indices of the view's poses at the chosen (x, y) values."""
    mx = np.isin(np.round(view.x, 6), np.round(xs, 6))
    my = np.isin(np.round(view.y, 6), np.round(ys, 6))
    return np.flatnonzero(mx & my)


def _style_axes(ax: Any, view: GridView, xlim: tuple[float, float], ylim: tuple[float, float], y_every: float) -> None:
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ticks = [t for t in view.xticks if xlim[0] <= t <= xlim[1]]
    ax.set_xticks(ticks, [f"{t % 360:g}" for t in ticks])
    lo = math.ceil(ylim[0] / y_every) * y_every
    yt = np.arange(lo, ylim[1] + 1e-9, y_every)
    ax.set_yticks(yt, [f"{t % 360:g}" for t in yt])
    ax.set_xlabel(r"$\alpha$ (deg)")
    ax.set_ylabel(r"$\gamma$ (deg)")
    ax.set_facecolor("#f4f4f4")
    for side in ("top", "right"):
        ax.spines[side].set_visible(True)


def _y_every(cls: SymmetryClass, span: float) -> float:
    """Gamma tick spacing: fine in a zoom, on the symmetry period where that reads well."""
    if span <= 70:
        return 10.0
    if span <= 100:
        return 15.0
    if span <= 200:
        return 30.0
    kz = cls.kappa[2]
    if math.isfinite(kz) and kz in (2, 4):
        return 90.0
    return 45.0 if not (math.isfinite(kz) and kz in (3, 6)) else 60.0


def _boundary_lines(ax: Any, bounds: dict[int, list[float]], xlim: tuple[float, float], ylim: tuple[float, float], view: GridView) -> list[str]:
    """Draw boundary lines inside the limits; return the axes (``"alpha"``, ``"gamma"``) drawn.

    Many boundaries (a high kappa) get thin lines so they do not hide the dots.
    """
    drawn: list[str] = []
    ys = [yy for g in bounds[2] for yy in (g, g - 360.0, g + 360.0) if ylim[0] < yy < ylim[1]]
    xs = [xx for a in bounds[0] for xx in (a, a - 360.0, a + 360.0) if xlim[0] < xx < xlim[1]]
    for vals, line, name in ((ys, ax.axhline, "gamma"), (xs, ax.axvline, "alpha")):
        lw = 1.6 if len(vals) <= 6 else 0.6
        for v in vals:
            line(v, color=_BOUNDARY, lw=lw, zorder=2.5)
        if vals:
            drawn.append(name)
    return drawn


def _draw_view(
    ax: Any,
    view: GridView,
    comp: str,
    cmap: str,
    cls: SymmetryClass,
    glyph: Glyph | None,
    xlim: tuple[float, float] | None = None,
    ylim: tuple[float, float] | None = None,
    glyph_xy: tuple[np.ndarray, np.ndarray] | None = None,
    dot_fill: float = 0.8,
    glyph_fill: float = 0.42,
    glyph_max_dots: float | None = None,
    label_glyphs: bool = False,
) -> list[str]:
    """Dots, boundary, glyphs of one view in ``ax``; returns the boundary legend texts."""
    xlim = xlim or view.xlim
    ylim = ylim or view.ylim
    y_disp = view.y.copy()
    if ylim[0] < 0:  # a zoom across gamma = 0 shows 330..355 as -30..-5
        y_disp = np.where(y_disp >= ylim[0] + 360.0 - 1e-6, y_disp - 360.0, y_disp)
    inside = (view.x >= xlim[0]) & (view.x <= xlim[1]) & (y_disp >= ylim[0]) & (y_disp <= ylim[1])
    v = component_values(view.values, comp)
    rgb = values_to_rgb(v[inside], cmap) / 255.0
    _style_axes(ax, view, xlim, ylim, _y_every(cls, ylim[1] - ylim[0]))
    size = _scatter_poses(ax, view, view.x[inside], y_disp[inside], rgb, xlim, ylim, dot_fill)
    drawn = _boundary_lines(ax, symmetry_boundaries(cls), xlim, ylim, view)
    if np.ptp(v) <= _CONST_TOL:
        ax.text(
            0.5, 0.5, f"{COMPONENT_LABELS[comp]} = {round(float(v.mean()), 6) + 0.0:g} everywhere on this grid",
            transform=ax.transAxes, ha="center", va="center", fontsize=8.5,
            bbox=dict(boxstyle="round,pad=0.3", fc="white", ec="0.6", alpha=0.9), zorder=6,
        )
    if glyph is not None and glyph_xy is not None:
        idx = _glyph_points(view, *glyph_xy)
        y_idx = y_disp[idx]
        keep = (view.x[idx] >= xlim[0]) & (view.x[idx] <= xlim[1]) & (y_idx >= ylim[0]) & (y_idx <= ylim[1])
        idx, y_idx = idx[keep], y_idx[keep]
        if len(idx):
            w_pt, h_pt = _axes_size_pt(ax)
            gx = np.unique(np.round(view.x[idx], 6))
            gy = np.unique(np.round(y_idx, 6))
            pitch_x = w_pt * (np.min(np.diff(gx)) if len(gx) > 1 else (xlim[1] - xlim[0])) / (xlim[1] - xlim[0])
            pitch_y = h_pt * (np.min(np.diff(gy)) if len(gy) > 1 else (ylim[1] - ylim[0])) / (ylim[1] - ylim[0])
            radius = glyph_fill * min(pitch_x, pitch_y)
            if glyph_max_dots is not None:  # in a zoom, glyphs span a few dots only
                radius = min(radius, glyph_max_dots * math.sqrt(size) / dot_fill)
            draw_glyphs(ax, glyph, view.R[idx], np.stack([view.x[idx], y_idx], axis=1), radius, zorder=3)
            # The glyph's own pose, on top of it, with its colour.
            # The glyph's pose as a dot of its colour on top (small where the glyph is large).
            mark = max(size * 1.6, 9.0) if glyph_max_dots is None else size * 0.45
            ax.scatter(
                view.x[idx], y_idx, s=mark, c=values_to_rgb(v[idx], cmap) / 255.0,
                marker="o", edgecolors="black", linewidths=0.6, zorder=4,
            )
            if label_glyphs:
                mid = 0.5 * (ylim[0] + ylim[1])
                for xx, yy, val in zip(view.x[idx], y_idx, v[idx]):
                    up = yy > mid  # label on the side away from the boundary in the middle
                    ax.annotate(
                        f"{COMPONENT_LABELS[comp]} = {val:+.2f}", (xx, yy), xytext=(0.0, (radius + 1.0) * (1 if up else -1)),
                        textcoords="offset points", ha="center", va="bottom" if up else "top", fontsize=7.5, zorder=6,
                        bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.85),
                    )
    return drawn


def _colorbar(fig: Any, axes: Any, cmap: str, label: str) -> Any:
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    sm = ScalarMappable(norm=Normalize(-1.0, 1.0), cmap=get_cmap(cmap))
    cb = fig.colorbar(sm, ax=axes, shrink=0.92, pad=0.015, aspect=28)
    cb.set_ticks([-1.0, -0.5, 0.0, 0.5, 1.0])
    cb.set_label(label)
    return cb


def _zoom_panel(ax: Any, view: GridView, cls: SymmetryClass, comp: str, cmap: str, glyph: Glyph | None) -> str:
    """Draw the zoom on a symmetry boundary into ``ax``; returns where it looks, for the title.

    Gamma is centred on the first gamma boundary (else on the wrap 0 = 360 deg), six grid
    steps either way; a full-turn alpha axis (SO(3)) is likewise centred on the first alpha
    boundary (else 90 deg).  Glyphs sit three steps either side of the centre line, with
    their values printed, so the reader sees near-identical poses with near-identical values.
    """
    b = symmetry_boundaries(cls)
    ys, xs = view.y_step, view.x_step
    g = b[2][0] if b[2] else 0.0
    ylim = (g - 6 * ys - ys / 2, g + 6 * ys + ys / 2)
    where = [f"$\\gamma$ = {g:.4g}°" if b[2] else "$\\gamma$ = 0° = 360°"]
    full_turn = view.xlim[1] - view.xlim[0] > 300
    if full_turn:
        a_in = [a for a in b[0] if view.xlim[0] < a < view.xlim[1]]
        a = a_in[0] if a_in else 90.0
        xlim = (a - 6 * xs - xs / 2, a + 6 * xs + xs / 2)
        if a_in:
            where.append(f"$\\alpha$ = {a:.4g}°")
    else:
        xlim = view.xlim
    cols = np.unique(np.round(view.x[(view.x >= xlim[0]) & (view.x <= xlim[1])], 6))
    gx = cols[np.linspace(1, len(cols) - 2, 3).round().astype(int)] if len(cols) >= 5 else cols
    rows = np.array([g - 3 * ys, g + 3 * ys]) % 360.0
    avail = np.unique(view.y)
    gy = avail[np.argmin(np.abs(avail[None, :] - rows[:, None]), axis=1)]  # boundaries off the grid (kappa 23)
    _draw_view(
        ax, view, comp, cmap, cls, glyph, xlim=xlim, ylim=ylim, glyph_xy=(gx, gy),
        dot_fill=0.75, glyph_max_dots=1.5, label_glyphs=True,
    )
    return ("near " if b[2] or len(where) > 1 else "across ") + ", ".join(where)


def _class_title(cls: SymmetryClass) -> str:
    name = cls.name if not cls.name.startswith("custom:") else "custom class"
    return f"{name} ($\\kappa$ = {format_kappa(cls.kappa)})"


def grid_figure(
    sym: SymLike | None = None,
    component: ComponentChoice | str | None = None,
    space: str | None = None,
    step: float | None = None,
    kappa: str | Sequence[float] | None = None,
    mesh: str | os.PathLike | None = None,
    cmap: str = DEFAULT_CMAP,
    size: str | tuple[float, float] | None = None,
    dpi: float = DEFAULT_DPI,
    glyphs: bool = True,
    betas: Sequence[float] | None = None,
) -> Any:
    """Build the Fig. 2 figure (see the module docstring).

    Args:
        sym: class name (``"II"`` = T-LESS II, ``"itodd:IX"``, ``"CUB_XY"``) or kappa; default II.
        component: ``s_alpha`` ... ``c_gamma``, ``"all"`` (2 x 3 panels, one per component) or
            None (:func:`default_component`).
        space: ``T``, ``T1``, ``T2`` or ``so3``; default the class's own space.
        step: grid step in degrees (gamma step for T, default 5; SO(3) step, default 10).
        kappa: a kappa such as ``"1,1,6"`` instead of ``sym``.
        mesh: a mesh file drawn as the glyph instead of the class's asset.
        cmap: colormap name (:data:`sarr_viz.colors.COLORMAPS`).
        size: figure size, ``"10x4.4"`` inches or ``"1500x660px"``; default depends on the layout.
        dpi: resolution of raster output.
        glyphs: draw the glyph at a sparse subset of poses.
        betas: SO(3) only: the beta slices in degrees (default :data:`DEFAULT_BETAS`).

    Returns:
        ``matplotlib.figure.Figure`` (Agg canvas).

    Raises:
        InputError / SymmetryError: unknown class, component, space, colormap or bad size.
    """
    cls = _resolve_class(sym, kappa)
    dpi = check_dpi(dpi)
    get_cmap(cmap)
    if component is not None and component != "all" and component not in COMPONENTS:
        raise InputError(f"unknown component {component!r}; choose from {', '.join(COMPONENTS)} or all")
    space = (space or cls.space).strip()
    so3 = space.lower() in ("so3", "so(3)")
    glyph = load_glyph(cls, mesh) if glyphs else None
    gstep = step or _fine_gamma_step(cls, 10.0 if so3 else 5.0)
    if so3:
        astep = step or 10.0
        if astep <= 0 or abs(360.0 / astep - round(360.0 / astep)) > 1e-9:
            raise InputError(f"SO(3) grid step must divide 360 degrees, got {astep:g}")
        slices = list(betas) if betas else list(DEFAULT_BETAS)
        for b in slices:
            if not (math.isfinite(b) and -180.0 <= b < 180.0):
                raise InputError(f"beta slice {b:g} deg is outside [-180, 180)")
        views = [grid_view(_beta_slice(b, astep, gstep), cls, b) for b in slices]
        steps = f"every {astep:g}°" if gstep == astep else f"$\\alpha$ every {astep:g}°, $\\gamma$ every {gstep:g}°"
        where = f"SO(3) (Euler grid {steps})"
        grid_name = "SO(3)"
    else:
        if betas:
            raise InputError("--beta applies to the so3 space only")
        grid = make_grid(space, gstep)
        if not grid.blocks or grid.name not in ("T", "T1", "T2"):
            raise InputError(f"unknown rotation space {space!r} for this figure; choose T, T1, T2 or so3")
        views = [grid_view(grid, cls)]
        where = f"the rotation grid {grid.name} ({len(grid)} poses" + (f", $\\gamma$ every {gstep:g}°)" if gstep != 5.0 else ")")
        grid_name = grid.name
    note = _alias_note(cls, gstep)
    comp = component or default_component(cls, np.concatenate([v.values for v in views]))
    with plot_style():
        if comp == "all":
            fig = _all_components(cls, views, cmap, glyph, size, dpi, where, note)
        elif so3:
            fig = _so3_figure(cls, views, comp, cmap, glyph, size, dpi, where, note)
        else:
            fig = _t_figure(cls, views[0], comp, cmap, glyph, size, dpi, where, grid_name, note)
    return fig


def _fine_gamma_step(cls: SymmetryClass, default: float) -> float:
    """The default gamma step, refined so a symmetry period spans at least four rows (no aliasing)."""
    kz = cls.kappa[2]
    if not math.isfinite(kz) or kz <= 1:
        return default
    quarter = 360.0 / kz / 4.0
    for s in (10.0, 5.0, 3.0, 2.0, 1.0, 0.5):
        if s <= default and s <= quarter + 1e-9:
            return s
    return 0.5


def _alias_note(cls: SymmetryClass, gamma_step: float) -> str:
    """A warning for the title when the grid cannot resolve the gamma period (Nyquist)."""
    kz = cls.kappa[2]
    if math.isfinite(kz) and kz > 1 and gamma_step > 360.0 / kz / 2.0:
        return f"grid step {gamma_step:g}° is coarser than half the symmetry period {360.0 / kz:.4g}°: colours alias (use a smaller --step)"
    return ""


def _beta_slice(beta: float, step: float, gamma_step: float) -> RotationGrid:
    """One beta slice of the SO(3) Euler grid: alpha every ``step``, gamma every ``gamma_step``."""
    from ..grids import euler_grid

    return euler_grid(alpha=(0.0, 360.0, step), beta=(beta, beta + step, step), gamma=(0.0, 360.0, gamma_step), name=f"so3 beta={beta:g}")


def _t_figure(cls: SymmetryClass, view: GridView, comp: str, cmap: str, glyph: Glyph | None, size: Any, dpi: float, where: str, grid_name: str, note: str) -> Any:
    fig = new_figure(parse_size(size, dpi, (10.0, 4.6)), dpi)
    ax_a, ax_b = fig.subplots(1, 2, width_ratios=[1.35, 1.0])
    label = COMPONENT_LABELS[comp]
    fig.suptitle(f"SARR component {label} of {_class_title(cls)} on {where}" + (f"\n{note}" if note else ""))
    _colorbar(fig, [ax_a, ax_b], cmap, f"{label}  (same colour = same value)")
    fig.get_layout_engine().execute(fig)  # fix the axes' size before sizing dots and glyphs
    gx = _pick(view.x, 6, 15.0)
    gy = _glyph_values(cls.kappa[2], view.y, 7, margin=20.0)
    drawn = _draw_view(ax_a, view, comp, cmap, cls, glyph, glyph_xy=(gx, gy))
    ax_a.set_title(f"(a) {label} at every pose of {grid_name}")
    if view.xlim[0] < 0 < view.xlim[1]:
        for text, xx in (("$T_2$", view.xlim[0] + 0.25 * (0 - view.xlim[0])), ("$T_1$", 0.5 * view.xlim[1])):
            ax_a.text(xx, 1.005, text, transform=ax_a.get_xaxis_transform(), ha="center", va="bottom", fontsize=8, color="0.35")
        ax_a.axvline(0.0, color="0.55", lw=0.6, ls=":", zorder=1)
    where = _zoom_panel(ax_b, view, cls, comp, cmap, glyph)
    ax_b.set_title(f"(b) zoom {where}: colours change smoothly")
    _legend(fig, cls, drawn, glyph is not None)
    return fig


def boundary_text(sym: SymLike, axes: Sequence[str] = ("alpha", "gamma")) -> str:
    """Legend text for the boundaries on the given axes, e.g. ``γ = 90°, 180°, 270°`` or ``γ = k·15.65°``."""
    b = symmetry_boundaries(sym)
    parts = []
    for name in axes:
        axis = ("alpha", "beta", "gamma").index(name)
        vals = b[axis]
        if not vals:
            continue
        sym_tex = f"$\\{name}$"
        if len(vals) <= 3:
            parts.append(f"{sym_tex} = " + ", ".join(f"{v:.4g}°" for v in vals))
        else:
            parts.append(f"{sym_tex} = k·{vals[0]:.4g}°")
    return "; ".join(parts)


def _legend(fig: Any, cls: SymmetryClass, drawn: list[str], glyphs: bool) -> None:
    from matplotlib.lines import Line2D

    handles, labels = [], []
    text = boundary_text(cls, list(dict.fromkeys(drawn)))
    if text:
        handles.append(Line2D([], [], color=_BOUNDARY, lw=1.6))
        labels.append(f"symmetry boundary {text}")
    if glyphs:
        handles.append(Line2D([], [], ls="", marker="o", mfc="0.7", mec="black", mew=0.6, ms=6))
        labels.append("object drawn in that pose (camera view)")
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncols=len(handles), frameon=False)


def _middle_view(views: list[GridView], cls: SymmetryClass) -> GridView:
    """The slice to zoom into: off any beta boundary, nearest beta = 30 deg."""
    bb = symmetry_boundaries(cls)[1]
    off = [v for v in views if not any(abs((v.beta or 0.0) - b) < 1e-6 for b in bb)] or views
    return min(off, key=lambda v: abs((v.beta or 0.0) - 30.0))


def _so3_figure(cls: SymmetryClass, views: list[GridView], comp: str, cmap: str, glyph: Glyph | None, size: Any, dpi: float, where: str, note: str) -> Any:
    n = len(views)
    ncols = min(3, n + 1)
    nrows = math.ceil((n + 1) / ncols)
    fig = new_figure(parse_size(size, dpi, (4.0 * ncols + 0.8, 3.6 * nrows + 0.6)), dpi)
    axes = np.atleast_1d(fig.subplots(nrows, ncols)).ravel()
    label = COMPONENT_LABELS[comp]
    fig.suptitle(f"SARR component {label} of {_class_title(cls)} on {where}, slices of constant $\\beta$" + (f"\n{note}" if note else ""))
    for ax in axes[n + 1 :]:
        ax.set_visible(False)
    _colorbar(fig, list(axes[: n + 1]), cmap, f"{label}  (same colour = same value)")
    fig.get_layout_engine().execute(fig)
    drawn: list[str] = []
    bb = symmetry_boundaries(cls)[1]
    letters = "abcdefghijklmnopqrstuvwxyz"
    for i, (ax, view) in enumerate(zip(axes, views)):
        gx = _glyph_values(cls.kappa[0], view.x, 4, margin=20.0)
        gy = _glyph_values(cls.kappa[2], view.y, 4, margin=20.0)
        drawn += _draw_view(ax, view, comp, cmap, cls, glyph, glyph_xy=(gx, gy))
        on_b = any(abs(view.beta - b) < 1e-6 for b in bb) if view.beta is not None else False
        ax.set_title(f"({letters[i]}) " + view.title + (" (on a $\\beta$ boundary)" if on_b else ""))
    zv = _middle_view(views, cls)
    ax = axes[n]
    where = _zoom_panel(ax, zv, cls, comp, cmap, glyph)
    ax.set_title(f"({letters[n]}) {zv.title}, zoom {where}")
    _legend(fig, cls, drawn, glyph is not None)
    return fig


def _all_components(cls: SymmetryClass, views: list[GridView], cmap: str, glyph: Glyph | None, size: Any, dpi: float, where: str, note: str) -> Any:
    so3 = views[0].beta is not None
    view = _middle_view(views, cls) if so3 else views[0]
    fig = new_figure(parse_size(size, dpi, (12.0, 7.6)), dpi)
    axes = fig.subplots(2, 3, sharex=True, sharey=True)
    if so3:
        where = f"{where}, slice $\\beta$ = {view.beta:g}°"
    fig.suptitle(f"All six SARR components of {_class_title(cls)} on {where}" + (f"\n{note}" if note else ""))
    _colorbar(fig, axes.ravel().tolist(), cmap, "component value")
    fig.get_layout_engine().execute(fig)
    gx = _pick(view.x, 4, 30.0, margin=10.0) if not so3 else _glyph_values(cls.kappa[0], view.x, 3, margin=30.0)
    gy = _glyph_values(cls.kappa[2], view.y, 4, margin=30.0)
    drawn: list[str] = []
    for r, row in enumerate(("s", "c")):
        for c in range(3):
            ax = axes[r, c]
            comp = f"{row}_{('alpha', 'beta', 'gamma')[c]}"
            drawn += _draw_view(ax, view, comp, cmap, cls, glyph, glyph_xy=(gx, gy), dot_fill=0.85, glyph_fill=0.3)
            ax.set_title(COMPONENT_LABELS[comp], fontsize=11)
            if r == 0:
                ax.set_xlabel("")
            if c > 0:
                ax.set_ylabel("")
    _legend(fig, cls, drawn, glyph is not None)
    return fig


def plot_grid(out: str | os.PathLike, **kwargs: Any) -> Path:
    """Build :func:`grid_figure` (same keyword arguments) and save it to ``out`` (png, pdf, svg).

    The output path is checked first, so a bad path fails before any work; the file is
    written atomically and byte-identically on every run.
    """
    check_output(out)
    fig = grid_figure(**kwargs)
    return save_figure(fig, out)
