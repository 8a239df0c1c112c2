"""The paper's Fig. 2: a rotation grid in Euler-angle space coloured by one SARR component.

Panel (a) draws every pose of the grid as a dot at its Euler angles (degrees), coloured by a
SARR component through the project's one colour mapping (:mod:`sarr_viz.colors`, fixed range
[-1, 1]); the symmetry boundaries are orange lines and the class's glyph is drawn, rotated to
its pose, at a sparse subset of the dots.  Panel (b) zooms in on a symmetry boundary: similar
colours on both sides show that SARR is continuous there.

With ``repr_name="harmonic"`` the poses are coloured by one component of the harmonic
embedding (:mod:`sarr_viz.harmonic`) on a colour range symmetric about 0; it has no symmetry
boundaries, and it also draws groups that no kappa expresses (``T``, ``I``, a tilted frame).

What the panels show (poses, values, limits, boundaries, glyph spots, the zoom window) is
computed in :mod:`sarr_viz.plot.panels`; this module only draws it.  Its public drawing
helpers :func:`frame_panel` and :func:`draw_boundaries` serve the check figure too.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..colors import BOUNDARY_COLOR, DEFAULT_CMAP, get_cmap, values_to_rgb
from ..symmetry import SymLike
from .common import DEFAULT_DPI, check_dpi, check_output, new_figure, parse_size, plot_style, save_figure
from .glyphs import Glyph, draw_glyphs, group_glyph, load_glyph
from .panels import (
    DEFAULT_BETAS,
    ComponentChoice,
    EulerPanel,
    EulerSubject,
    GridPanels,
    as_subject,
    boundary_positions,
    boundary_text,
    check_component,
    default_component,
    euler_subject,
    glyph_points,
    glyph_values,
    grid_panels,
    is_constant,
    middle_panel,
    pick_values,
    shown_range,
    symmetry_boundaries,
    y_tick_step,
    zoom_window,
)
from .representation import pick_component

__all__ = [
    "default_component",
    "symmetry_boundaries",
    "grid_figure",
    "plot_grid",
    "frame_panel",
    "draw_boundaries",
    "DEFAULT_BETAS",
]

BOUNDARY_RGB = (BOUNDARY_COLOR[0] / 255.0, BOUNDARY_COLOR[1] / 255.0, BOUNDARY_COLOR[2] / 255.0)
Limits = tuple[float, float]
Sym = EulerSubject | SymLike


@dataclass(frozen=True)
class _Colours:
    """How values become colours in one figure: a colormap on a fixed range."""

    cmap: str
    vrange: tuple[float, float]

    def rgb(self, v: np.ndarray) -> np.ndarray:
        """``(..., 3)`` RGB in [0, 1] (:func:`sarr_viz.colors.values_to_rgb`)."""
        return values_to_rgb(v, self.cmap, *self.vrange) / 255.0


# --------------------------------------------------------------------------------------
# Axes, dots and boundary lines (also used by plot check)


def _axes_size_pt(ax: Any) -> tuple[float, float]:
    pos = ax.get_position()
    w, h = ax.figure.get_size_inches()
    return pos.width * w * 72.0, pos.height * h * 72.0


def _pitch_pt(ax: Any, panel: EulerPanel, xlim: Limits, ylim: Limits) -> tuple[float, float]:
    """Distance between neighbouring grid poses in points, across and up."""
    w_pt, h_pt = _axes_size_pt(ax)
    return w_pt * panel.x_step / (xlim[1] - xlim[0]), h_pt * panel.y_step / (ylim[1] - ylim[0])


def _dot_size(ax: Any, panel: EulerPanel, xlim: Limits, ylim: Limits, fill: float = 0.8) -> float:
    """Scatter marker area (pt^2) so neighbouring dots almost touch along the tighter axis."""
    d = fill * min(_pitch_pt(ax, panel, xlim, ylim))
    return float(max(d, 1.0) ** 2)


def _style_axes(ax: Any, panel: EulerPanel, xlim: Limits, ylim: Limits, y_every: float) -> None:
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ticks = [t for t in panel.xticks if xlim[0] <= t <= xlim[1]]
    ax.set_xticks(ticks, [f"{t % 360:g}" for t in ticks])
    lo = math.ceil(ylim[0] / y_every) * y_every
    yt = np.arange(lo, ylim[1] + 1e-9, y_every)
    ax.set_yticks(yt, [f"{t % 360:g}" for t in yt])
    ax.set_xlabel(r"$\alpha$ (deg)")
    ax.set_ylabel(r"$\gamma$ (deg)")
    ax.set_facecolor("#f4f4f4")
    for side in ("top", "right"):
        ax.spines[side].set_visible(True)


def frame_panel(ax: Any, panel: EulerPanel, cls: Sym, fill: float = 0.8) -> float:
    """Set up ``ax`` for a whole panel (limits, degree ticks, labels) and size its dots.

    Call after the figure's layout is fixed (the dot size depends on the axes' size).

    Returns:
        The scatter marker area in pt^2 at which neighbouring poses almost touch.
    """
    _style_axes(ax, panel, panel.xlim, panel.ylim, y_tick_step(cls, 360.0))
    return _dot_size(ax, panel, panel.xlim, panel.ylim, fill)


def draw_boundaries(ax: Any, cls: Sym, xlim: Limits, ylim: Limits) -> list[str]:
    """Draw the symmetry boundaries of a class (or those of a subject) inside the limits (orange lines).

    Many boundaries (a high kappa) get thin lines so they do not hide the dots.

    Returns:
        The angles (``"gamma"``, ``"alpha"``) that have a line, for the legend.
    """
    lines = boundary_positions(as_subject(cls).bounds, xlim, ylim)
    drawn: list[str] = []
    for name, draw in (("gamma", ax.axhline), ("alpha", ax.axvline)):
        vals = lines[name]
        lw = 1.6 if len(vals) <= 6 else 0.6
        for v in vals:
            draw(v, color=BOUNDARY_RGB, lw=lw, zorder=2.5)
        if vals:
            drawn.append(name)
    return drawn


def _scatter_poses(ax: Any, panel: EulerPanel, x: np.ndarray, y: np.ndarray, rgb: np.ndarray, xlim: Limits, ylim: Limits, fill: float) -> float:
    """One marker per pose: round dots, or cells filling the grid where dots would be specks.

    Returns:
        The dot area in pt^2 (what glyph markers are sized from).
    """
    px, py = _pitch_pt(ax, panel, xlim, ylim)
    size = _dot_size(ax, panel, xlim, ylim, fill)
    if min(px, py) >= 3.0 or max(px, py) < 3.0 * min(px, py):
        ax.scatter(x, y, s=size, c=rgb, marker="o", linewidths=0, zorder=2)
        return size
    # A dense, anisotropic grid (e.g. gamma every 3 deg): rectangles of the cell's shape.
    w, h = 0.92 * px, 0.92 * py
    from matplotlib.path import Path as MplPath

    rect = MplPath([(-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2), (-w / 2, -h / 2)], closed=True)
    ax.scatter(x, y, s=max(w, h) ** 2, c=rgb, marker=rect, linewidths=0, zorder=2)
    return size


# --------------------------------------------------------------------------------------
# One panel


@dataclass(frozen=True)
class _Look:
    """What every panel of one figure shares: the subject, its colours and the glyph."""

    subject: EulerSubject
    colours: _Colours
    glyph: Glyph | None


def _constant_note(ax: Any, label: str, v: np.ndarray) -> None:
    ax.text(
        0.5, 0.5, f"{label} = {round(float(v.mean()), 6) + 0.0:g} everywhere on this grid",
        transform=ax.transAxes, ha="center", va="center", fontsize=8.5,
        bbox=dict(boxstyle="round,pad=0.3", fc="white", ec="0.6", alpha=0.9), zorder=6,
    )


def _glyph_radius(ax: Any, panel: EulerPanel, idx: np.ndarray, y_idx: np.ndarray, xlim: Limits, ylim: Limits, glyph_fill: float) -> float:
    """Glyph radius in points: ``glyph_fill`` of the spacing between neighbouring glyphs."""
    w_pt, h_pt = _axes_size_pt(ax)
    gx = np.unique(np.round(panel.x[idx], 6))
    gy = np.unique(np.round(y_idx, 6))
    pitch_x = w_pt * (np.min(np.diff(gx)) if len(gx) > 1 else (xlim[1] - xlim[0])) / (xlim[1] - xlim[0])
    pitch_y = h_pt * (np.min(np.diff(gy)) if len(gy) > 1 else (ylim[1] - ylim[0])) / (ylim[1] - ylim[0])
    return float(glyph_fill * min(pitch_x, pitch_y))


def _label_glyphs(ax: Any, label: str, xs: np.ndarray, ys: np.ndarray, vals: np.ndarray, ylim: Limits, radius: float) -> None:
    mid = 0.5 * (ylim[0] + ylim[1])
    for xx, yy, val in zip(xs, ys, vals):
        up = yy > mid  # label on the side away from the boundary in the middle
        ax.annotate(
            f"{label} = {val:+.2f}", (xx, yy), xytext=(0.0, (radius + 1.0) * (1 if up else -1)),
            textcoords="offset points", ha="center", va="bottom" if up else "top", fontsize=7.5, zorder=6,
            bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.85),
        )


def _draw_glyphs(
    ax: Any, panel: EulerPanel, v: np.ndarray, comp: str, look: _Look, glyph_xy: tuple[np.ndarray, np.ndarray],
    y_disp: np.ndarray, xlim: Limits, ylim: Limits, dot: tuple[float, float], glyph_fill: float, glyph_max_dots: float | None, label: bool,
) -> None:
    """The glyphs at the chosen poses, each with a dot of its pose's colour on top."""
    assert look.glyph is not None
    size, dot_fill = dot
    idx = glyph_points(panel, *glyph_xy)
    y_idx = y_disp[idx]
    keep = (panel.x[idx] >= xlim[0]) & (panel.x[idx] <= xlim[1]) & (y_idx >= ylim[0]) & (y_idx <= ylim[1])
    idx, y_idx = idx[keep], y_idx[keep]
    if not len(idx):
        return
    radius = _glyph_radius(ax, panel, idx, y_idx, xlim, ylim, glyph_fill)
    if glyph_max_dots is not None:  # in a zoom, glyphs span a few dots only
        radius = min(radius, glyph_max_dots * math.sqrt(size) / dot_fill)
    draw_glyphs(ax, look.glyph, panel.R[idx], np.stack([panel.x[idx], y_idx], axis=1), radius, zorder=3)
    # The glyph's pose as a dot of its colour on top (small where the glyph is large).
    mark = max(size * 1.6, 9.0) if glyph_max_dots is None else size * 0.45
    ax.scatter(panel.x[idx], y_idx, s=mark, c=look.colours.rgb(v[idx]), marker="o", edgecolors="black", linewidths=0.6, zorder=4)
    if label:
        _label_glyphs(ax, panel.representation.label(comp), panel.x[idx], y_idx, v[idx], ylim, radius)


def _draw_view(
    ax: Any,
    panel: EulerPanel,
    comp: str,
    look: _Look,
    xlim: Limits | None = None,
    ylim: Limits | None = None,
    glyph_xy: tuple[np.ndarray, np.ndarray] | None = None,
    dot_fill: float = 0.8,
    glyph_fill: float = 0.42,
    glyph_max_dots: float | None = None,
    label_glyphs: bool = False,
) -> list[str]:
    """Dots, boundary, glyphs of one panel in ``ax``; returns the boundary legend texts."""
    xlim = xlim or panel.xlim
    ylim = ylim or panel.ylim
    y_disp = panel.y.copy()
    if ylim[0] < 0:  # a zoom across gamma = 0 shows 330..355 as -30..-5
        y_disp = np.where(y_disp >= ylim[0] + 360.0 - 1e-6, y_disp - 360.0, y_disp)
    inside = (panel.x >= xlim[0]) & (panel.x <= xlim[1]) & (y_disp >= ylim[0]) & (y_disp <= ylim[1])
    v = panel.component(comp)
    rgb = look.colours.rgb(v[inside])
    _style_axes(ax, panel, xlim, ylim, y_tick_step(look.subject, ylim[1] - ylim[0]))
    size = _scatter_poses(ax, panel, panel.x[inside], y_disp[inside], rgb, xlim, ylim, dot_fill)
    drawn = draw_boundaries(ax, look.subject, xlim, ylim)
    if is_constant(v):
        _constant_note(ax, panel.representation.label(comp), v)
    if look.glyph is not None and glyph_xy is not None:
        _draw_glyphs(ax, panel, v, comp, look, glyph_xy, y_disp, xlim, ylim, (size, dot_fill), glyph_fill, glyph_max_dots, label_glyphs)
    return drawn


def _colorbar(fig: Any, axes: Any, look: _Look, label: str) -> Any:
    """The colour bar: ticks every quarter of a fixed range (SARR's -1, -0.5, ..., 1), else matplotlib's."""
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    sm = ScalarMappable(norm=Normalize(*look.colours.vrange), cmap=get_cmap(look.colours.cmap))
    cb = fig.colorbar(sm, ax=axes, shrink=0.92, pad=0.015, aspect=28)
    fixed = look.subject.rep.value_range
    if fixed is not None:
        cb.set_ticks(list(np.linspace(fixed[0], fixed[1], 5)))
    cb.set_label(label)
    return cb


def _zoom_panel(ax: Any, panel: EulerPanel, comp: str, look: _Look) -> str:
    """Draw the zoom on a symmetry boundary (:func:`~sarr_viz.plot.panels.zoom_window`) into ``ax``.

    Returns:
        Where it looks, for the title.
    """
    z = zoom_window(panel, look.subject)
    _draw_view(ax, panel, comp, look, xlim=z.xlim, ylim=z.ylim, glyph_xy=(z.glyph_x, z.glyph_y), dot_fill=0.75, glyph_max_dots=1.5, label_glyphs=True)
    return z.where


def _legend(fig: Any, look: _Look, drawn: list[str]) -> None:
    from matplotlib.lines import Line2D

    handles, labels = [], []
    text = boundary_text(look.subject, list(dict.fromkeys(drawn)))
    if text:
        handles.append(Line2D([], [], color=BOUNDARY_RGB, lw=1.6))
        labels.append(f"symmetry boundary {text}")
    elif look.subject.rep.canonic_angles is None:
        handles.append(Line2D([], [], color="none"))
        labels.append(f"no symmetry boundaries: the {look.subject.rep.title} has none (continuous everywhere)")
    if look.glyph is not None:
        handles.append(Line2D([], [], ls="", marker="o", mfc="0.7", mec="black", mew=0.6, ms=6))
        labels.append("object drawn in that pose (camera view)")
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncols=len(handles), frameon=False)


# --------------------------------------------------------------------------------------
# Layouts


def _suptitle(look: _Look, label: str, where: str, note: str, tail: str = "") -> str:
    return f"{look.subject.rep.title} component {label} of {look.subject.title} on {where}{tail}" + (f"\n{note}" if note else "")


def _t_figure(look: _Look, panel: EulerPanel, comp: str, size: Any, dpi: float, gp: GridPanels) -> Any:
    fig = new_figure(parse_size(size, dpi, (10.0, 4.6)), dpi)
    ax_a, ax_b = fig.subplots(1, 2, width_ratios=[1.35, 1.0])
    label = panel.representation.label(comp)
    fig.suptitle(_suptitle(look, label, gp.where, gp.note))
    _colorbar(fig, [ax_a, ax_b], look, f"{label}  (same colour = same value)")
    fig.get_layout_engine().execute(fig)  # fix the axes' size before sizing dots and glyphs
    gx = pick_values(panel.x, 6, 15.0)
    gy = glyph_values(look.subject.folds[2], panel.y, 7, margin=20.0)
    drawn = _draw_view(ax_a, panel, comp, look, glyph_xy=(gx, gy))
    ax_a.set_title(f"(a) {label} at every pose of {gp.grid_name}")
    if panel.xlim[0] < 0 < panel.xlim[1]:
        for text, xx in (("$T_2$", panel.xlim[0] + 0.25 * (0 - panel.xlim[0])), ("$T_1$", 0.5 * panel.xlim[1])):
            ax_a.text(xx, 1.005, text, transform=ax_a.get_xaxis_transform(), ha="center", va="bottom", fontsize=8, color="0.35")
        ax_a.axvline(0.0, color="0.55", lw=0.6, ls=":", zorder=1)
    where = _zoom_panel(ax_b, panel, comp, look)
    ax_b.set_title(f"(b) zoom {where}: colours change smoothly")
    _legend(fig, look, drawn)
    return fig


def _so3_figure(look: _Look, panels: list[EulerPanel], comp: str, size: Any, dpi: float, gp: GridPanels) -> Any:
    n = len(panels)
    ncols = min(3, n + 1)
    nrows = math.ceil((n + 1) / ncols)
    fig = new_figure(parse_size(size, dpi, (4.0 * ncols + 0.8, 3.6 * nrows + 0.6)), dpi)
    axes = np.atleast_1d(fig.subplots(nrows, ncols)).ravel()
    label = panels[0].representation.label(comp)
    fig.suptitle(_suptitle(look, label, gp.where, gp.note, ", slices of constant $\\beta$"))
    for ax in axes[n + 1 :]:
        ax.set_visible(False)
    _colorbar(fig, list(axes[: n + 1]), look, f"{label}  (same colour = same value)")
    fig.get_layout_engine().execute(fig)
    drawn: list[str] = []
    folds, bb = look.subject.folds, look.subject.bounds[1]
    letters = "abcdefghijklmnopqrstuvwxyz"
    for i, (ax, panel) in enumerate(zip(axes, panels)):
        gx = glyph_values(folds[0], panel.x, 4, margin=20.0)
        gy = glyph_values(folds[2], panel.y, 4, margin=20.0)
        drawn += _draw_view(ax, panel, comp, look, glyph_xy=(gx, gy))
        on_b = any(abs(panel.beta - b) < 1e-6 for b in bb) if panel.beta is not None else False
        ax.set_title(f"({letters[i]}) " + panel.title + (" (on a $\\beta$ boundary)" if on_b else ""))
    zp = middle_panel(panels, look.subject)
    where = _zoom_panel(axes[n], zp, comp, look)
    axes[n].set_title(f"({letters[n]}) {zp.title}, zoom {where}")
    _legend(fig, look, drawn)
    return fig


_COUNTS = ("no", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten", "eleven", "twelve")


def _all_components(look: _Look, panels: list[EulerPanel], size: Any, dpi: float, gp: GridPanels) -> Any:
    """Every component in its own panel (SARR: 2 x 3, rows s and c), one shared colour bar."""
    so3 = panels[0].beta is not None
    panel = middle_panel(panels, look.subject) if so3 else panels[0]
    rep = panel.representation
    ncols = math.ceil(math.sqrt(rep.dim))
    nrows = math.ceil(rep.dim / ncols)
    fig = new_figure(parse_size(size, dpi, (4.0 * ncols, 3.8 * nrows)), dpi)
    axes = fig.subplots(nrows, ncols, sharex=True, sharey=True, squeeze=False)
    where = f"{gp.where}, slice $\\beta$ = {panel.beta:g}°" if so3 else gp.where
    count = _COUNTS[rep.dim] if rep.dim < len(_COUNTS) else str(rep.dim)
    on = " on " if ncols >= 3 else "\non "  # a narrow figure breaks the title
    fig.suptitle(f"All {count} {rep.title} components of {look.subject.title}{on}{where}" + (f"\n{gp.note}" if gp.note else ""))
    for ax in axes.ravel()[rep.dim :]:
        ax.set_visible(False)
    _colorbar(fig, axes.ravel()[: rep.dim].tolist(), look, "component value")
    fig.get_layout_engine().execute(fig)
    folds = look.subject.folds
    gx = pick_values(panel.x, 4, 30.0, margin=10.0) if not so3 else glyph_values(folds[0], panel.x, 3, margin=30.0)
    gy = glyph_values(folds[2], panel.y, 4, margin=30.0)
    drawn: list[str] = []
    for k, comp in enumerate(rep.components):
        r, c = divmod(k, ncols)
        ax = axes[r, c]
        drawn += _draw_view(ax, panel, comp, look, glyph_xy=(gx, gy), dot_fill=0.85, glyph_fill=0.3)
        ax.set_title(rep.label(comp), fontsize=11)
        if k + ncols < rep.dim:  # a panel below shares the x axis
            ax.set_xlabel("")
        if c > 0:
            ax.set_ylabel("")
    _legend(fig, look, drawn)
    return fig


def _glyph(subject: EulerSubject, mesh: str | os.PathLike | None) -> Glyph | None:
    """The mesh file's glyph, else the class's, else a shipped mesh with exactly the group's symmetry (None if none)."""
    if mesh is not None or subject.cls is not None:
        return load_glyph(subject.cls, mesh)
    return group_glyph(subject.group)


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
    group: str | None = None,
    repr_name: str = "sarr",
) -> Any:
    """Build the Fig. 2 figure (see the module docstring).

    Args:
        sym: class name (``"II"`` = T-LESS II, ``"itodd:IX"``, ``"CUB_XY"``) or kappa; default II.
        component: a component of the representation (SARR: ``s_alpha`` ... ``c_gamma``; harmonic:
            :func:`sarr_viz.harmonic.component_names`, e.g. ``"l4 m-2"``), ``"all"`` (one panel
            per component) or None (SARR: :func:`~sarr_viz.plot.panels.default_component`; else
            the representation's default, or the first component that varies).
        space: ``T``, ``T1``, ``T2`` or ``so3``; default the class's own space (``so3`` for a group
            without a kappa).
        step: grid step in degrees (gamma step for T, default 5; SO(3) step, default 10).
        kappa: a kappa such as ``"1,1,6"`` instead of ``sym``.
        mesh: a mesh file drawn as the glyph instead of the class's asset.
        cmap: colormap name (:data:`sarr_viz.colors.COLORMAPS`).
        size: figure size, ``"10x4.4"`` inches or ``"1500x660px"``; default depends on the layout.
        dpi: resolution of raster output.
        glyphs: draw the glyph at a sparse subset of poses.
        betas: SO(3) only: the beta slices in degrees (default :data:`DEFAULT_BETAS`).
        group: a group spec (``"D6"``, ``"T"``) instead of ``sym``; for SARR it must be some
            ``G(kappa)``.
        repr_name: the representation that colours the poses: ``"sarr"`` (fixed range [-1, 1],
            symmetry boundaries drawn) or ``"harmonic"`` (a range symmetric about 0 from the
            values, no boundaries, any group but ``SO3``); any registered name.

    Returns:
        ``matplotlib.figure.Figure`` (Agg canvas).

    Raises:
        InputError / SymmetryError: unknown class, component, space, colormap or representation,
            or bad size; for SARR a group without a kappa (the message points to
            ``--repr harmonic`` and ``sarr-viz plot so3``).
    """
    subject = euler_subject(sym, kappa, group, repr_name)
    dpi = check_dpi(dpi)
    get_cmap(cmap)
    check_component(component, subject.rep)
    glyph = _glyph(subject, mesh) if glyphs else None
    gp = grid_panels(subject, space, step, betas)
    comp = "all" if component == "all" else pick_component(subject.rep, np.concatenate([p.values for p in gp.panels]), component)
    look = _Look(subject, _Colours(cmap, shown_range(gp.panels, comp)), glyph)
    with plot_style():
        if comp == "all":
            return _all_components(look, gp.panels, size, dpi, gp)
        if gp.so3:
            return _so3_figure(look, gp.panels, comp, size, dpi, gp)
        return _t_figure(look, gp.panels[0], comp, size, dpi, gp)


def plot_grid(out: str | os.PathLike, **kwargs: Any) -> Path:
    """Build :func:`grid_figure` (same keyword arguments) and save it to ``out`` (png, pdf, svg).

    The output path is checked first, so a bad path fails before any work; the file is
    written atomically and byte-identically on every run.
    """
    check_output(out)
    fig = grid_figure(**kwargs)
    return save_figure(fig, out)
