"""``sarr-viz plot curves``: the paper's Fig. 1 argument as line plots.

For one class, three 1-D sweeps turn the object about its own x, y and z axis,
``R(theta) = R_base @ R_axis(theta)`` (a symmetry acts the same way, on the right), and four
rows show what each representation makes of them:

1. the plain trigonometric representation (sin, cos of the Euler angles): continuous but not
   unique -- symmetric copies ``theta`` and ``theta + 360/kappa`` get different values;
2. the canonic Euler angles ``alpha|C, beta|C, gamma|C`` (degrees): unique, but they jump at
   the symmetry boundary;
3. the trigonometric representation of the canonic angles (trig|C): unique, same jumps;
4. SARR: unique (period ``360/kappa``) and continuous across the boundary.

Jumps (a sample-to-sample change far above what the curve's smooth part allows) break the
line and are marked in red; each panel says whether its curves are continuous.  The sweep
about y passes gimbal lock (beta = +-90 deg, shaded grey), where the Euler angles jump and
so, in general, does every representation built on them (SARR too, unless the class's
symmetry folds the jump away, as for kappa 2,2,inf).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..errors import InputError
from ..sarr import canonicalize_euler, euler_to_matrix, forward, matrix_to_euler
from ..symmetry import SymLike, SymmetryClass, resolve
from .common import (
    AXIS_COLORS,
    AXIS_SYMBOLS,
    DEFAULT_DPI,
    check_dpi,
    check_output,
    new_figure,
    parse_size,
    plot_style,
    save_figure,
)
from .grid import BOUNDARY_RGB as _BOUNDARY
from .panels import class_title, resolve_class

__all__ = ["Sweep", "sweep", "find_jumps", "curves_figure", "plot_curves", "ROWS"]

ROWS = ("trig", "euler_c", "trig_c", "sarr")
_ROW_TITLES = {
    "trig": "trigonometric (sin, cos of the Euler angles)",
    "euler_c": "canonic Euler angles |C (deg)",
    "trig_c": "trigonometric |C (sin, cos of the canonic angles)",
    "sarr": "SARR",
}
_JUMP = "#d62728"


@dataclass
class Sweep:
    """A 1-D sweep about one object axis and its representations.

    Attributes:
        axis: 0, 1, 2 for x, y, z.
        theta_deg: ``(M,)`` sweep angles in degrees, ``[0, 360)``.
        R: ``(M, 3, 3)`` poses ``R_base @ R_axis(theta)``.
        curves: row name -> ``(M, 6)`` values (sin a, sin b, sin g, cos a, cos b, cos g;
            for ``euler_c`` columns 0-2 hold the angles in degrees and 3-5 are nan).
        gimbal: ``(M,)`` poses within a degree of gimbal lock.
    """

    axis: int
    theta_deg: np.ndarray
    R: np.ndarray
    curves: dict[str, np.ndarray]
    gimbal: np.ndarray


def _axis_matrices(axis: int, theta: np.ndarray) -> np.ndarray:
    e = np.zeros((len(theta), 3))
    e[:, axis] = theta
    return euler_to_matrix(e)  # a single-axis Euler rotation is that axis's rotation


def sweep(sym: SymLike, axis: int, base_deg: Sequence[float] = (0.0, 0.0, 0.0), step_deg: float | None = None) -> Sweep:
    """Turn ``R_base`` about object axis ``axis`` through a full turn and evaluate each row.

    Args:
        sym: class or kappa.
        axis: 0, 1 or 2 (x, y, z).
        base_deg: Euler angles (degrees) of ``R_base``.
        step_deg: sample spacing (default fine enough that a smooth curve changes by well
            under the jump threshold between samples: ``min(0.5, 2 / largest finite kappa)``).

    Returns:
        :class:`Sweep`.
    """
    cls = resolve(sym)
    kmax = max([k for k in cls.kappa if math.isfinite(k)] + [1.0])
    step = step_deg or min(0.5, 2.0 / kmax)
    if not (0 < step <= 10):
        raise InputError(f"sweep step must lie in (0, 10] degrees, got {step}")
    theta = np.arange(0.0, 360.0, step)
    base = euler_to_matrix(np.radians(np.asarray(base_deg, dtype=np.float64)))
    R = base @ _axis_matrices(axis, np.radians(theta))
    e = matrix_to_euler(R)
    ec = canonicalize_euler(e, cls)
    trig = np.concatenate([np.sin(e), np.cos(e)], axis=1)
    trig_c = np.concatenate([np.sin(ec), np.cos(ec)], axis=1)
    S = forward(R, cls).reshape(-1, 6)
    euler_c = np.concatenate([np.degrees(ec), np.full((len(theta), 3), np.nan)], axis=1)
    gimbal = np.abs(np.abs(np.degrees(e[:, 1])) - 90.0) < 1.0
    return Sweep(axis, theta, R, {"trig": trig, "euler_c": euler_c, "trig_c": trig_c, "sarr": S}, gimbal)


def find_jumps(values: np.ndarray, threshold: float) -> np.ndarray:
    """Indices ``i`` where ``|values[i+1] - values[i]| > threshold`` (nan-safe), for ``(M,)`` values."""
    d = np.abs(np.diff(np.asarray(values, dtype=np.float64)))
    return np.flatnonzero(np.nan_to_num(d, nan=0.0) > threshold)


def _with_breaks(x: np.ndarray, y: np.ndarray, jumps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Insert nan after each jump so matplotlib does not draw the vertical connector."""
    if len(jumps) == 0:
        return x, y
    xi = np.insert(x, jumps + 1, np.nan)
    yi = np.insert(y, jumps + 1, np.nan)
    return xi, yi


def _jump_threshold(row: str) -> float:
    return 45.0 if row == "euler_c" else 0.35


def _period_marks(cls: SymmetryClass, axis: int) -> list[float]:
    k = cls.kappa[axis]
    if not math.isfinite(k) or k <= 1:
        return []
    return [j * 360.0 / k for j in range(1, int(k))] if k <= 24 else []


def _pair(cls: SymmetryClass, axis: int) -> tuple[float, float] | None:
    """Two sweep angles that give identical-looking poses (None on an axis without symmetry)."""
    k = cls.kappa[axis]
    if k <= 1:
        return None
    period = 180.0 if not math.isfinite(k) else 360.0 / k
    first = 0.3 * period if math.isfinite(k) else 60.0
    return first, first + period


def _draw_curves(ax: Any, sw: Sweep, row: str) -> tuple[int, list[float]]:
    """The six curves of one row with breaks and red dots at jumps; returns the jump count and angles."""
    vals = sw.curves[row]
    thr = _jump_threshold(row)
    n_jumps = 0
    jump_at: list[float] = []
    for j in range(6):
        y = vals[:, j]
        if not np.isfinite(y).any():
            continue
        jumps = find_jumps(y, thr)
        n_jumps += len(jumps)
        jump_at += sw.theta_deg[jumps].tolist()
        xx, yy = _with_breaks(sw.theta_deg, y, jumps)
        ax.plot(xx, yy, color=AXIS_COLORS[j % 3], ls="-" if j < 3 else "--", lw=1.3, zorder=3)
        if len(jumps):
            ax.scatter(sw.theta_deg[jumps], y[jumps], s=14, color=_JUMP, zorder=4)
            ax.scatter(sw.theta_deg[jumps + 1], y[jumps + 1], s=14, facecolors="white", edgecolors=_JUMP, zorder=4)
    return n_jumps, jump_at


def _draw_marks(ax: Any, sw: Sweep, vals: np.ndarray, cls: SymmetryClass, pair: tuple[float, float] | None) -> None:
    """Symmetry boundaries (orange), gimbal lock (grey bands) and the two identical-looking poses (diamonds)."""
    for m in _period_marks(cls, sw.axis):
        ax.axvline(m, color=_BOUNDARY, lw=1.3, zorder=2)
    if sw.gimbal.any():
        g = sw.theta_deg[sw.gimbal]
        for centre in np.unique(np.round(g / 10.0) * 10.0):
            ax.axvspan(centre - 2.0, centre + 2.0, color="0.85", zorder=1)
    if pair is None:
        return
    for p in pair:
        ax.axvline(p, color="0.4", lw=0.8, ls=":", zorder=2)
        i = int(np.argmin(np.abs(sw.theta_deg - p)))
        for j in range(6):
            if np.isfinite(vals[i, j]):
                ax.scatter([sw.theta_deg[i]], [vals[i, j]], marker="D", s=16, color=AXIS_COLORS[j % 3], edgecolors="black", linewidths=0.5, zorder=5)


def _verdict(ax: Any, n_jumps: int, jump_at: list[float], uniq: bool | None) -> None:
    """The panel's verdict in its lower right corner: continuous or where it jumps, unique or not."""
    verdict = "continuous" if n_jumps == 0 else f"jumps at θ = {_list_deg(jump_at)}"
    if uniq is not None:
        verdict += ", unique" if uniq else ", not unique"
    ok = n_jumps == 0 and uniq is not False
    ax.text(
        0.99, 0.03, verdict, transform=ax.transAxes, ha="right", va="bottom", fontsize=7.5,
        color="#1b7e1b" if ok else _JUMP, zorder=6,
        bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="none", alpha=0.85),
    )


def _style_curve_axes(ax: Any, row: str, r: int, c: int, cls: SymmetryClass) -> None:
    if row == "euler_c":
        ax.set_ylim(-10, 370)
        ax.set_yticks([0, 90, 180, 270, 360])
    else:
        ax.set_ylim(-1.15, 1.15)
        ax.set_yticks([-1, 0, 1])
    ax.set_xlim(0, 360)
    ax.set_xticks(range(0, 361, 90))
    ax.grid(True, color="0.92", lw=0.6, zorder=0)
    if r == 0:
        name = "xyz"[c]
        ax.set_title(f"turn about the object's {name} axis ($\\kappa_{name}$ = {_k(cls.kappa[c])})", fontsize=10)
    if c == 0:
        ax.set_ylabel(_ROW_TITLES[row].replace(" (", "\n("), fontsize=8.5)
    if r == len(ROWS) - 1:
        ax.set_xlabel(r"$\theta$ (deg)")


def _curves_legend(fig: Any) -> None:
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=AXIS_COLORS[i], lw=2.0) for i in range(3)]
    labels = [f"${AXIS_SYMBOLS[i]}$" for i in range(3)]
    handles += [Line2D([], [], color="0.2", ls="-", lw=1.3), Line2D([], [], color="0.2", ls="--", lw=1.3)]
    labels += ["solid: sin, $s$ or the angle", "dashed: cos, $c$"]
    handles += [
        Line2D([], [], color=_BOUNDARY, lw=1.3),
        Line2D([], [], ls="", marker="D", mfc="0.7", mec="black", ms=5),
        Line2D([], [], ls="", marker="o", mfc=_JUMP, mec=_JUMP, ms=5),
        Line2D([], [], color="0.85", lw=6),
    ]
    labels += ["symmetry boundary θ = k·360/κ", "two identical-looking poses", "jump", "gimbal lock (β = ±90°)"]
    fig.legend(handles, labels, loc="outside lower center", ncols=5, frameon=False)


def curves_figure(
    sym: SymLike | None = None,
    kappa: str | Sequence[float] | None = None,
    base_deg: Sequence[float] = (0.0, 0.0, 0.0),
    step_deg: float | None = None,
    size: str | tuple[float, float] | None = None,
    dpi: float = DEFAULT_DPI,
    group: str | None = None,
) -> Any:
    """Build the curves figure (see the module docstring).

    Args:
        sym, kappa, group: the class (default T-LESS II), as for :func:`sarr_viz.plot.grid.grid_figure`.
        base_deg: Euler angles (degrees) of the pose the sweeps start from.
        step_deg: sample spacing of the sweeps.
        size, dpi: figure size (``"12x10"`` inches or pixels ``"1800x1500px"``) and resolution.

    Returns:
        ``matplotlib.figure.Figure``.
    """
    cls = resolve_class(sym, kappa, group)
    dpi = check_dpi(dpi)
    base = tuple(float(b) for b in base_deg)
    if len(base) != 3 or not all(math.isfinite(b) for b in base):
        raise InputError(f"base pose must be three finite Euler angles in degrees, got {base_deg!r}")
    sweeps = [sweep(cls, ax, base, step_deg) for ax in range(3)]
    with plot_style():
        fig = new_figure(parse_size(size, dpi, (12.0, 10.0)), dpi)
        axes = fig.subplots(len(ROWS), 3, sharex=True)
        base_txt = "identity" if not any(base) else f"Euler ({base[0]:g}, {base[1]:g}, {base[2]:g})°"
        fig.suptitle(
            f"Representations of {class_title(cls)} along full turns about each object axis "
            f"(R = R$_{{base}}$ R$_{{axis}}$($\\theta$), R$_{{base}}$ = {base_txt})"
        )
        for c, sw in enumerate(sweeps):
            pair = _pair(cls, c)
            for r, row in enumerate(ROWS):
                ax = axes[r, c]
                n_jumps, jump_at = _draw_curves(ax, sw, row)
                _draw_marks(ax, sw, sw.curves[row], cls, pair)
                _verdict(ax, n_jumps, jump_at, _unique_at_pair(sw.curves[row], sw.theta_deg, pair))
                _style_curve_axes(ax, row, r, c, cls)
        _curves_legend(fig)
    return fig


def _k(k: float) -> str:
    return "∞" if math.isinf(k) else f"{int(k)}"


def _list_deg(values: list[float]) -> str:
    u = sorted({round(v) for v in values})
    text = ", ".join(f"{v:g}°" for v in u[:3])
    return text + (" ..." if len(u) > 3 else "")


def _unique_at_pair(vals: np.ndarray, theta: np.ndarray, pair: tuple[float, float] | None) -> bool | None:
    if pair is None:
        return None
    i, j = (int(np.argmin(np.abs(theta - p))) for p in pair)
    a, b = vals[i], vals[j]
    ok = np.isfinite(a) & np.isfinite(b)
    return bool(np.allclose(a[ok], b[ok], atol=1e-6))


def plot_curves(out: str | os.PathLike, **kwargs: Any) -> Path:
    """Build :func:`curves_figure` (same keyword arguments) and save it (png, pdf, svg)."""
    check_output(out)
    return save_figure(curves_figure(**kwargs), out)
