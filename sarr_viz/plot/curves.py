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

``repr_name="harmonic"`` adds a fifth row, the harmonic embedding (:mod:`sarr_viz.harmonic`,
one line per component): unique and continuous everywhere, gimbal lock included.  Its jump
test is the embedding's own bound: a curve with Lipschitz constant ``L`` (the largest band)
sampled every ``s`` radians changes by at most ``L s`` between samples.  A group that no
kappa expresses (``T``, ``I``) has no canonic rows: it draws the plain trigonometric row and
the embedding.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..errors import InputError
from ..groups import RotationGroup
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
from .panels import class_title, euler_subject, resolve_class
from .representation import Representation

__all__ = ["Sweep", "sweep", "find_jumps", "curves_figure", "plot_curves", "ROWS", "JUMP_THRESHOLDS"]

ROWS = ("trig", "euler_c", "trig_c", "sarr")
_ROW_TITLES = {
    "trig": "trigonometric (sin, cos of the Euler angles)",
    "euler_c": "canonic Euler angles |C (deg)",
    "trig_c": "trigonometric |C (sin, cos of the canonic angles)",
    "sarr": "SARR",
}
# A sample-to-sample change above this is a jump (degrees for euler_c); a representation with
# a Lipschitz bound uses that bound instead (:func:`sweep`).
JUMP_THRESHOLDS = {"trig": 0.35, "euler_c": 45.0, "trig_c": 0.35, "sarr": 0.35}
_CLASS_ROWS = ("euler_c", "trig_c", "sarr")
_JUMP = "#d62728"


@dataclass
class Sweep:
    """A 1-D sweep about one object axis and its representations.

    Attributes:
        axis: 0, 1, 2 for x, y, z.
        theta_deg: ``(M,)`` sweep angles in degrees, ``[0, 360)``.
        R: ``(M, 3, 3)`` poses ``R_base @ R_axis(theta)``.
        curves: row name -> ``(M, 6)`` values (sin a, sin b, sin g, cos a, cos b, cos g;
            for ``euler_c`` columns 0-2 hold the angles in degrees and 3-5 are nan), or
            ``(M, d)`` for an extra representation's row (its name, e.g. ``"harmonic"``).
        gimbal: ``(M,)`` poses within a degree of gimbal lock.
        thresholds: row name -> the sample-to-sample change above which the row jumps
            (:data:`JUMP_THRESHOLDS`; ``L * step`` for a representation with Lipschitz bound ``L``).
    """

    axis: int
    theta_deg: np.ndarray
    R: np.ndarray
    curves: dict[str, np.ndarray]
    gimbal: np.ndarray
    thresholds: dict[str, float] = field(default_factory=dict)


def _axis_matrices(axis: int, theta: np.ndarray) -> np.ndarray:
    e = np.zeros((len(theta), 3))
    e[:, axis] = theta
    return euler_to_matrix(e)  # a single-axis Euler rotation is that axis's rotation


def _folds(sym: SymLike | RotationGroup) -> tuple[float, ...]:
    """Turns about x, y, z: a group's fold about each axis, a class's kappa."""
    if isinstance(sym, RotationGroup):
        return tuple(sym.kappa_subgroup())
    return tuple(resolve(sym).kappa)


def _class_rows(e: np.ndarray, R: np.ndarray, cls: SymmetryClass) -> dict[str, np.ndarray]:
    """The canonic Euler angles, trig|C and SARR of poses ``R`` with Euler angles ``e`` (radians)."""
    ec = canonicalize_euler(e, cls)
    trig_c = np.concatenate([np.sin(ec), np.cos(ec)], axis=1)
    euler_c = np.concatenate([np.degrees(ec), np.full((len(e), 3), np.nan)], axis=1)
    return {"euler_c": euler_c, "trig_c": trig_c, "sarr": forward(R, cls).reshape(-1, 6)}


def sweep(
    sym: SymLike | RotationGroup,
    axis: int,
    base_deg: Sequence[float] = (0.0, 0.0, 0.0),
    step_deg: float | None = None,
    rows: Sequence[str] = ROWS,
    extra: Representation | None = None,
) -> Sweep:
    """Turn ``R_base`` about object axis ``axis`` through a full turn and evaluate each row.

    Args:
        sym: class or kappa; a group (or group spec) where only ``trig`` and ``extra`` are asked for.
        axis: 0, 1 or 2 (x, y, z).
        base_deg: Euler angles (degrees) of ``R_base``.
        step_deg: sample spacing (default fine enough that a smooth curve changes by well
            under the jump threshold between samples: ``min(0.5, 2 / largest finite kappa)``,
            the group's largest finite fold for a group).
        rows: which of :data:`ROWS` to evaluate (the canonic rows and SARR need a class).
        extra: another representation, evaluated as the row ``extra.name`` after ``rows``.

    Returns:
        :class:`Sweep`.
    """
    folds = _folds(sym)
    kmax = max([k for k in folds if math.isfinite(k)] + [1.0])
    step = step_deg or min(0.5, 2.0 / kmax)
    if not (0 < step <= 10):
        raise InputError(f"sweep step must lie in (0, 10] degrees, got {step}")
    theta = np.arange(0.0, 360.0, step)
    base = euler_to_matrix(np.radians(np.asarray(base_deg, dtype=np.float64)))
    R = base @ _axis_matrices(axis, np.radians(theta))
    e = matrix_to_euler(R)
    every = {"trig": np.concatenate([np.sin(e), np.cos(e)], axis=1)}
    if any(r in _CLASS_ROWS for r in rows):
        every.update(_class_rows(e, R, resolve(sym)))
    curves = {r: every[r] for r in rows}
    thresholds = {r: JUMP_THRESHOLDS[r] for r in rows}
    if extra is not None:
        curves[extra.name] = np.asarray(extra.encode(R), dtype=np.float64).reshape(len(theta), extra.dim)
        # The most a Lipschitz-L curve moves in one step, with room for rounding.
        thresholds[extra.name] = extra.lipschitz * math.radians(step) * (1.0 + 1e-6) + 1e-12 if extra.lipschitz else 0.35
    gimbal = np.abs(np.abs(np.degrees(e[:, 1])) - 90.0) < 1.0
    return Sweep(axis, theta, R, curves, gimbal, thresholds)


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


def _period_marks(folds: Sequence[float], axis: int) -> list[float]:
    k = folds[axis]
    if not math.isfinite(k) or k <= 1:
        return []
    return [j * 360.0 / k for j in range(1, int(k))] if k <= 24 else []


def _pair(folds: Sequence[float], axis: int) -> tuple[float, float] | None:
    """Two sweep angles that give identical-looking poses (None on an axis without symmetry)."""
    k = folds[axis]
    if k <= 1:
        return None
    period = 180.0 if not math.isfinite(k) else 360.0 / k
    first = 0.3 * period if math.isfinite(k) else 60.0
    return first, first + period


def _line_styles(row: str, n: int) -> list[tuple[Any, str, float]]:
    """(colour, line style, width) per column: alpha/beta/gamma colours, sin solid, cos dashed; one colour per component of an extra row."""
    if row in JUMP_THRESHOLDS:
        return [(AXIS_COLORS[j % 3], "-" if j < 3 else "--", 1.3) for j in range(n)]
    from matplotlib import colormaps

    cm = colormaps["viridis"]
    return [(cm(0.9 * j / max(n - 1, 1)), "-", 1.0) for j in range(n)]


def _draw_curves(ax: Any, sw: Sweep, row: str) -> tuple[int, list[float]]:
    """The curves of one row with breaks and red dots at jumps; returns the jump count and angles."""
    vals = sw.curves[row]
    thr = sw.thresholds[row]
    n_jumps = 0
    jump_at: list[float] = []
    for j, (colour, ls, lw) in enumerate(_line_styles(row, vals.shape[1])):
        y = vals[:, j]
        if not np.isfinite(y).any():
            continue
        jumps = find_jumps(y, thr)
        n_jumps += len(jumps)
        jump_at += sw.theta_deg[jumps].tolist()
        xx, yy = _with_breaks(sw.theta_deg, y, jumps)
        ax.plot(xx, yy, color=colour, ls=ls, lw=lw, zorder=3)
        if len(jumps):
            ax.scatter(sw.theta_deg[jumps], y[jumps], s=14, color=_JUMP, zorder=4)
            ax.scatter(sw.theta_deg[jumps + 1], y[jumps + 1], s=14, facecolors="white", edgecolors=_JUMP, zorder=4)
    return n_jumps, jump_at


def _draw_marks(ax: Any, sw: Sweep, row: str, marks: list[float], pair: tuple[float, float] | None) -> None:
    """Symmetry boundaries (orange), gimbal lock (grey bands) and the two identical-looking poses (diamonds)."""
    vals = sw.curves[row]
    for m in marks:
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
        for j, (colour, _, _) in enumerate(_line_styles(row, vals.shape[1])):
            if np.isfinite(vals[i, j]):
                ax.scatter([sw.theta_deg[i]], [vals[i, j]], marker="D", s=16, color=colour, edgecolors="black", linewidths=0.5, zorder=5)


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


@dataclass(frozen=True)
class _Layout:
    """What the curves figure draws: its title, rows, per-axis folds and whether they are a class's kappa."""

    title: str
    rows: tuple[str, ...]
    row_titles: dict[str, str]
    folds: tuple[float, ...]
    kappa: bool
    sym: SymLike | RotationGroup
    extra: Representation | None


def _style_curve_axes(ax: Any, lay: _Layout, row: str, r: int, c: int) -> None:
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
        fold = f"$\\kappa_{name}$ = {_k(lay.folds[c])}" if lay.kappa else f"{_k(lay.folds[c])}-fold"
        ax.set_title(f"turn about the object's {name} axis ({fold})", fontsize=10)
    if c == 0:
        ax.set_ylabel(lay.row_titles[row].replace(" (", "\n("), fontsize=8.5)
    if r == len(lay.rows) - 1:
        ax.set_xlabel(r"$\theta$ (deg)")


def _curves_legend(fig: Any, lay: _Layout) -> None:
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=AXIS_COLORS[i], lw=2.0) for i in range(3)]
    labels = [f"${AXIS_SYMBOLS[i]}$" for i in range(3)]
    handles += [Line2D([], [], color="0.2", ls="-", lw=1.3), Line2D([], [], color="0.2", ls="--", lw=1.3)]
    labels += ["solid: sin, $s$ or the angle", "dashed: cos, $c$"]
    if lay.kappa:
        handles.append(Line2D([], [], color=_BOUNDARY, lw=1.3))
        labels.append("symmetry boundary θ = k·360/κ")
    handles += [
        Line2D([], [], ls="", marker="D", mfc="0.7", mec="black", ms=5),
        Line2D([], [], ls="", marker="o", mfc=_JUMP, mec=_JUMP, ms=5),
        Line2D([], [], color="0.85", lw=6),
    ]
    labels += ["two identical-looking poses", "jump", "gimbal lock (β = ±90°)"]
    if lay.extra is not None:
        handles.append(Line2D([], [], color=_line_styles(lay.extra.name, 2)[1][0], lw=1.0))
        labels.append(f"{lay.extra.title}: one colour per component")
    fig.legend(handles, labels, loc="outside lower center", ncols=5, frameon=False)


def _layout(sym: SymLike | None, kappa: str | Sequence[float] | None, group: str | None, repr_name: str) -> _Layout:
    """The rows and symmetry of the figure: SARR's four rows, plus the representation's (only trig and it without a kappa)."""
    if repr_name == "sarr":
        cls = resolve_class(sym, kappa, group, harmonic_hint=True)
        return _Layout(class_title(cls), ROWS, _ROW_TITLES, tuple(cls.kappa), True, cls, None)
    subject = euler_subject(sym, kappa, group, repr_name)
    rep = subject.rep
    rows = ROWS if subject.cls is not None else ("trig",)
    titles = {**_ROW_TITLES, rep.name: f"{rep.title} ({rep.dim} components)"}
    target: SymLike | RotationGroup = subject.cls if subject.cls is not None else subject.group
    return _Layout(subject.title, rows + (rep.name,), titles, subject.folds, subject.cls is not None, target, rep)


def curves_figure(
    sym: SymLike | None = None,
    kappa: str | Sequence[float] | None = None,
    base_deg: Sequence[float] = (0.0, 0.0, 0.0),
    step_deg: float | None = None,
    size: str | tuple[float, float] | None = None,
    dpi: float = DEFAULT_DPI,
    group: str | None = None,
    repr_name: str = "sarr",
) -> Any:
    """Build the curves figure (see the module docstring).

    Args:
        sym, kappa, group: the class (default T-LESS II), as for :func:`sarr_viz.plot.grid.grid_figure`.
        base_deg: Euler angles (degrees) of the pose the sweeps start from.
        step_deg: sample spacing of the sweeps.
        size, dpi: figure size (``"12x10"`` inches or pixels ``"1800x1500px"``) and resolution.
        repr_name: ``"sarr"`` (the four rows) or another registered representation, drawn as
            a fifth row (``"harmonic"``; for a group without a kappa, beside the trigonometric row).

    Returns:
        ``matplotlib.figure.Figure``.
    """
    lay = _layout(sym, kappa, group, repr_name)
    dpi = check_dpi(dpi)
    base = tuple(float(b) for b in base_deg)
    if len(base) != 3 or not all(math.isfinite(b) for b in base):
        raise InputError(f"base pose must be three finite Euler angles in degrees, got {base_deg!r}")
    plain = tuple(r for r in lay.rows if r in JUMP_THRESHOLDS)
    sweeps = [sweep(lay.sym, ax, base, step_deg, plain, lay.extra) for ax in range(3)]
    with plot_style():
        fig = new_figure(parse_size(size, dpi, (12.0, max(2.5 * len(lay.rows), 5.5))), dpi)
        axes = fig.subplots(len(lay.rows), 3, sharex=True, squeeze=False)
        base_txt = "identity" if not any(base) else f"Euler ({base[0]:g}, {base[1]:g}, {base[2]:g})°"
        fig.suptitle(
            f"Representations of {lay.title} along full turns about each object axis "
            f"(R = R$_{{base}}$ R$_{{axis}}$($\\theta$), R$_{{base}}$ = {base_txt})"
        )
        for c, sw in enumerate(sweeps):
            pair = _pair(lay.folds, c)
            marks = _period_marks(lay.folds, c) if lay.kappa else []
            for r, row in enumerate(lay.rows):
                ax = axes[r, c]
                n_jumps, jump_at = _draw_curves(ax, sw, row)
                _draw_marks(ax, sw, row, marks, pair)
                _verdict(ax, n_jumps, jump_at, _unique_at_pair(sw.curves[row], sw.theta_deg, pair))
                _style_curve_axes(ax, lay, row, r, c)
        _curves_legend(fig, lay)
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
