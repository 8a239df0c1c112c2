"""What the Euler-angle figures show, computed without matplotlib: panels, boundaries, glyph spots.

The Fig. 2 grid (:mod:`sarr_viz.plot.grid`) and the check figure (:mod:`sarr_viz.plot.check`)
draw :class:`EulerPanel` objects: one (alpha, gamma) plane of a rotation grid with its poses,
their values under a representation (``(N, d)`` with the representation's component names:
SARR's six, or the harmonic embedding's), axis limits and ticks.  This module decides
everything such a figure shows -- which symmetry and representation (:class:`EulerSubject`),
which panels, where the symmetry boundaries are, where glyphs sit, where the zoom looks --
and the drawing modules only draw it.  A class alone (``euler_panel(grid, "II")``) means SARR.
A representation without canonic angles (the harmonic embedding) has no boundaries, and
draws groups that no kappa expresses (``T``, ``I``, a tilted frame) on the same grid.

Views by rotation space:

* ``T``, ``T1``, ``T2`` (beta = 0): alpha across, gamma up.  ``T``'s alpha values 275..355 deg
  sit left of 5..85 deg (the axis runs 270 -> 360 = 0 -> 90), so neighbouring views touch.
* ``so3``: a row of beta slices (alpha across, gamma up), by default beta = -60, -30, 0, 30,
  60 deg, the principal Euler branch; values are the representation of the rotation matrices
  (SARR: exactly what :func:`sarr_viz.sarr.forward` gives for a pose read from a file).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Sequence

import numpy as np

from ..errors import InputError, SymmetryError
from ..grids import RotationGrid, check_step, euler_grid, make_grid
from ..groups import RotationGroup
from ..sarr import COMPONENTS
from ..sarr import symmetry_boundaries as sarr_symmetry_boundaries
from ..symmetry import SymLike, SymmetryClass, format_kappa, resolve, resolve_group
from .representation import Representation, default_component, is_constant, needs_kappa, representation, value_range

__all__ = [
    "ComponentChoice",
    "DEFAULT_BETAS",
    "EulerPanel",
    "EulerSubject",
    "GridPanels",
    "ZoomWindow",
    "resolve_class",
    "euler_subject",
    "as_subject",
    "class_title",
    "group_title",
    "default_component",
    "symmetry_boundaries",
    "boundary_text",
    "boundary_positions",
    "is_constant",
    "euler_panel",
    "grid_panels",
    "middle_panel",
    "zoom_window",
    "pick_values",
    "glyph_values",
    "glyph_points",
    "y_tick_step",
    "check_component",
    "shown_range",
]

ComponentChoice = Literal["s_alpha", "s_beta", "s_gamma", "c_alpha", "c_beta", "c_gamma", "all"]
DEFAULT_BETAS = (-60.0, -30.0, 0.0, 30.0, 60.0)
_AXES = ("alpha", "beta", "gamma")


# --------------------------------------------------------------------------------------
# The class


def resolve_class(
    sym: SymLike | None = None, kappa: str | Sequence[float] | None = None, group: str | None = None, harmonic_hint: bool = False
) -> SymmetryClass:
    """The kappa class a figure in Euler angles draws: from ``sym``, ``kappa`` or ``group`` (one of them).

    Args:
        sym: class name or anything :func:`sarr_viz.symmetry.resolve` takes (default T-LESS II).
        kappa: a kappa such as ``"1,1,6"``.
        group: a group spec (``"D6"``, ``"C4@axis=1,0,0"``; a bare ``I`` is the icosahedral group).
        harmonic_hint: the figure takes ``--repr harmonic``: the error for a group without a
            kappa says so.

    Raises:
        InputError: more than one given.
        SymmetryError: an unknown class, or a group no kappa expresses (the message says to
            draw it with ``sarr-viz plot so3``, and with ``--repr harmonic`` if ``harmonic_hint``).
    """
    _one_symmetry(sym, kappa, group)
    if group is None:
        return resolve(kappa if kappa is not None else (sym if sym is not None else "II"))
    try:
        return resolve(resolve_group(group, prefer="group"))
    except SymmetryError as exc:
        orbits = f"draw the group's orbits with `sarr-viz plot so3 --group {group}`"
        if harmonic_hint:
            raise SymmetryError(f"{exc}; this figure is in Euler angles and SARR needs a kappa: draw it with the harmonic embedding (`--repr harmonic`), or {orbits}") from None
        raise SymmetryError(f"{exc}; this figure is in Euler angles and needs a kappa: {orbits}") from None


def _one_symmetry(sym: object, kappa: object, group: object) -> None:
    if sum(x is not None for x in (sym, kappa, group)) > 1:
        raise InputError("give one of a class (--class), a kappa (--kappa) or a group (--group)")


def class_title(cls: SymmetryClass) -> str:
    """``"tless:II ($\\kappa$ = 1,1,2)"``, or ``"custom class (...)"`` for a bare kappa."""
    name = cls.name if not cls.name.startswith("custom:") else "custom class"
    return f"{name} ($\\kappa$ = {format_kappa(cls.kappa)})"


def group_title(group: RotationGroup, shown: str | None = None) -> str:
    """``"group T (T, order 12)"``: a group by the spec it was given as (default its own spec)."""
    return f"group {shown if shown is not None else group.spec()} ({group.type_name}, order {group.order_text})"


def symmetry_boundaries(sym: SymLike) -> dict[int, list[float]]:
    """Where the canonic interval of each Euler angle ends inside the figures' ranges, in degrees:
    :func:`sarr_viz.sarr.symmetry_boundaries` strictly inside alpha, gamma in (0, 360) and beta in
    (-180, 180).  Returns ``{0: [...], 1: [...], 2: [...]}`` degrees for alpha, beta, gamma."""
    return sarr_symmetry_boundaries(resolve(sym), (0.0, -180.0, 0.0), (360.0, 180.0, 360.0), closed=False)


# --------------------------------------------------------------------------------------
# The subject: a symmetry and the representation that colours it


@dataclass(frozen=True)
class EulerSubject:
    """What an Euler-angle figure draws: a symmetry and the representation that colours its poses.

    Attributes:
        title: for figure titles: :func:`class_title` of the class, else :func:`group_title`.
        group: the rotation group (what the representation was built for).
        cls: the kappa class, or None for a group no kappa expresses (``T``, ``I``, a tilted frame).
        rep: the representation (:func:`~sarr_viz.plot.representation.representation`).
        folds: ``(x, y, z)`` how many turns of the symmetry each axis has: the class's kappa,
            else the group's fold about each axis.  Glyph rows and columns, gamma ticks and the
            default gamma step follow them.
        bounds: the symmetry boundaries drawn, ``{0: alpha, 1: beta, 2: gamma}`` in degrees
            (:func:`symmetry_boundaries`); all empty for a representation without canonic
            angles (the harmonic embedding) or without a class.
        space: the default rotation space (the class's own; ``so3`` for a group).
    """

    title: str
    group: RotationGroup
    cls: SymmetryClass | None
    rep: Representation
    folds: tuple[float, float, float]
    bounds: dict[int, list[float]]
    space: str


def _subject(cls: SymmetryClass | None, group: RotationGroup, repr_name: str, title: str) -> EulerSubject:
    rep = representation(repr_name, group)
    if cls is not None:
        folds = (float(cls.kappa[0]), float(cls.kappa[1]), float(cls.kappa[2]))
    else:
        folds = group.kappa_subgroup()
    drawn = cls is not None and rep.canonic_angles is not None
    bounds = symmetry_boundaries(cls) if cls is not None and drawn else {0: [], 1: [], 2: []}
    return EulerSubject(title, group, cls, rep, folds, bounds, cls.space if cls is not None else "so3")


def euler_subject(
    sym: SymLike | None = None, kappa: str | Sequence[float] | None = None, group: str | None = None, repr_name: str = "sarr"
) -> EulerSubject:
    """The subject of an Euler-angle figure from ``sym``, ``kappa`` or ``group`` (one of them) and a representation.

    Args:
        sym, kappa, group: as for :func:`resolve_class` (default T-LESS II).
        repr_name: a registered representation (``"sarr"``, ``"harmonic"``).  Every
            representation but SARR also takes a group no kappa expresses (``"T"``).

    Raises:
        InputError: more than one symmetry, or an unknown representation.
        SymmetryError: an unknown symmetry; for SARR a group without a kappa (the message points
            to ``--repr harmonic`` and ``sarr-viz plot so3``); a group the representation
            cannot express (the harmonic embedding of ``SO3``).
    """
    if needs_kappa(repr_name) or group is None:  # SARR: a kappa class (the codec says so)
        cls = resolve_class(sym, kappa, group, harmonic_hint=True)
        g = resolve_group(group, prefer="group") if group is not None else cls.group()
        return _subject(cls, g, repr_name, class_title(cls))
    _one_symmetry(sym, kappa, group)
    g = resolve_group(group, prefer="group")
    try:
        cls_or_none: SymmetryClass | None = resolve(g)
    except SymmetryError:  # no kappa: the representation draws it on the Euler grid all the same
        cls_or_none = None
    title = class_title(cls_or_none) if cls_or_none is not None else group_title(g, group.strip())
    return _subject(cls_or_none, g, repr_name, title)


def as_subject(sym: EulerSubject | SymLike) -> EulerSubject:
    """``sym`` itself if it is an :class:`EulerSubject`, else SARR of the class ``sym`` (a class, kappa or name)."""
    if isinstance(sym, EulerSubject):
        return sym
    cls = resolve(sym)
    return _subject(cls, cls.group(), "sarr", class_title(cls))


def boundary_text(sym: EulerSubject | SymLike, axes: Sequence[str] = ("alpha", "gamma")) -> str:
    """Legend text for the boundaries on the given axes, e.g. ``γ = 90°, 180°, 270°`` or ``γ = k·15.65°`` ("" for none)."""
    b = as_subject(sym).bounds
    parts = []
    for name in axes:
        vals = b[_AXES.index(name)]
        if not vals:
            continue
        sym_tex = f"$\\{name}$"
        if len(vals) <= 3:
            parts.append(f"{sym_tex} = " + ", ".join(f"{v:.4g}°" for v in vals))
        else:
            parts.append(f"{sym_tex} = k·{vals[0]:.4g}°")
    return "; ".join(parts)


def boundary_positions(bounds: dict[int, list[float]], xlim: tuple[float, float], ylim: tuple[float, float]) -> dict[str, list[float]]:
    """The boundary lines inside a panel's limits: ``{"gamma": [y, ...], "alpha": [x, ...]}`` (degrees).

    Each boundary is also tried 360 deg either way, for panels that show an angle past 0 or 360.
    """
    ys = [yy for g in bounds[2] for yy in (g, g - 360.0, g + 360.0) if ylim[0] < yy < ylim[1]]
    xs = [xx for a in bounds[0] for xx in (a, a - 360.0, a + 360.0) if xlim[0] < xx < xlim[1]]
    return {"gamma": ys, "alpha": xs}


# --------------------------------------------------------------------------------------
# Panels


@dataclass
class EulerPanel:
    """One (alpha, gamma) plane of a grid, ready to draw.

    Attributes:
        title: panel title.
        x, y: ``(N,)`` display coordinates in degrees (alpha across, gamma up).
        values: ``(N, d)`` the representation of the poses (``representation.components`` order).
        R: ``(N, 3, 3)`` the poses.
        xlim, ylim: axis limits (degrees).
        xticks, xticklabels: alpha ticks (labels are the true angles in [0, 360)).
        beta: the slice's beta in degrees (None for ``T``).
        x_step, y_step: grid spacing in degrees.
        index: ``(N,)`` rows of the grid shown (to look up per-pose arrays).
        representation: what ``values`` are (component names, labels, colour range).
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
    representation: Representation

    def __len__(self) -> int:
        return int(len(self.x))

    def component(self, name: str) -> np.ndarray:
        """``(N,)`` one named component of the poses (raises :class:`InputError` naming the choices)."""
        return self.values[:, self.representation.index(name)]


def _step(values: np.ndarray) -> float:
    u = np.unique(np.round(values, 6))
    return float(np.min(np.diff(u))) if len(u) > 1 else 10.0


def _alpha_ticks(lo: float, hi: float) -> tuple[list[float], list[str]]:
    span = hi - lo
    every = 30.0 if span <= 200 else 60.0
    start = math.ceil(lo / every) * every
    ticks = list(np.arange(start, hi + 1e-9, every))
    return ticks, [f"{t % 360:g}" for t in ticks]


def _slice_rows(grid: RotationGrid, beta: float | None) -> tuple[np.ndarray, float]:
    """The grid rows of one beta value and that value (degrees)."""
    e = grid.euler_deg
    betas = np.unique(np.round(e[:, 1], 6))
    if beta is None:
        if len(betas) != 1:
            raise InputError(f"grid {grid.name} has several beta values; choose a slice")
        return np.arange(len(grid)), float(betas[0])
    b = float(betas[np.argmin(np.abs(betas - beta))])
    return np.flatnonzero(np.abs(e[:, 1] - b) < 1e-6), b


def euler_panel(grid: RotationGrid, sym: EulerSubject | SymLike, beta: float | None = None) -> EulerPanel:
    """The (alpha, gamma) plane of a T grid, or the beta slice of an SO(3) grid.

    Args:
        grid: a structured grid (``T``, ``T1``, ``T2`` or ``so3``).
        sym: what colours the poses: an :class:`EulerSubject`, or a class (its SARR values).
        beta: for an SO(3) grid, the slice (degrees; the nearest grid value is used).

    Raises:
        InputError: a grid with several beta values and no slice chosen.
    """
    sel, b = _slice_rows(grid, beta)
    e = grid.euler_deg[sel]
    R = grid.matrices[sel]
    rep = as_subject(sym).rep
    values = np.asarray(rep.encode(R), dtype=np.float64).reshape(len(sel), rep.dim)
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
    return EulerPanel(title, x, y, values, R, xlim, (-ys / 2, 360.0 - ys / 2), ticks, labels, None if beta is None else b, xs, ys, sel, rep)


@dataclass
class GridPanels:
    """The panels of a Fig. 2 figure and how to describe them.

    Attributes:
        panels: one :class:`EulerPanel` (``T``, ``T1``, ``T2``) or one per beta slice (SO(3)).
        so3: whether the panels are SO(3) beta slices.
        where: the grid, in words, for the title.
        grid_name: ``"T"``, ``"T1"``, ``"T2"`` or ``"SO(3)"``.
        note: a warning for the title when the gamma step aliases the symmetry period, else "".
    """

    panels: list[EulerPanel]
    so3: bool
    where: str
    grid_name: str
    note: str


def grid_panels(
    sym: EulerSubject | SymLike, space: str | None = None, step: float | None = None, betas: Sequence[float] | None = None
) -> GridPanels:
    """The panels the Fig. 2 figure shows for a class or subject (see the module docstring).

    Args:
        sym: an :class:`EulerSubject` (a symmetry and a representation), or a class (SARR).
        space: ``T``, ``T1``, ``T2`` or ``so3``; default the subject's own space.
        step: grid step in degrees (gamma step for T, default 5; SO(3) step, default 10); the
            default gamma step is refined so a symmetry period spans at least four rows.
        betas: SO(3) only: the beta slices in degrees (default :data:`DEFAULT_BETAS`).

    Raises:
        InputError: an unknown space, a step that does not divide 360, a beta out of range,
            or betas for a space other than so3.
    """
    subject = as_subject(sym)
    space = (space or subject.space).strip()
    so3 = space.lower() in ("so3", "so(3)")
    check_step(space, step)  # the grids' one step rule (no silent fallback for 0)
    gstep = step or _fine_gamma_step(subject.folds[2], 10.0 if so3 else 5.0)
    note = _alias_note(subject.folds[2], gstep)
    if so3:
        astep = step or 10.0
        if astep <= 0 or abs(360.0 / astep - round(360.0 / astep)) > 1e-9:
            raise InputError(f"SO(3) grid step must divide 360 degrees, got {astep:g}")
        slices = list(betas) if betas else list(DEFAULT_BETAS)
        for b in slices:
            if not (math.isfinite(b) and -180.0 <= b < 180.0):
                raise InputError(f"beta slice {b:g} deg is outside [-180, 180)")
        panels = [euler_panel(_beta_slice(b, astep, gstep), subject, b) for b in slices]
        steps = f"every {astep:g}°" if gstep == astep else f"$\\alpha$ every {astep:g}°, $\\gamma$ every {gstep:g}°"
        return GridPanels(panels, True, f"SO(3) (Euler grid {steps})", "SO(3)", note or _band_note(subject.rep, panels))
    if betas:
        raise InputError("--beta applies to the so3 space only")
    grid = make_grid(space, gstep)
    if not grid.blocks or grid.name not in ("T", "T1", "T2"):
        raise InputError(f"unknown rotation space {space!r} for this figure; choose T, T1, T2 or so3")
    where = f"the rotation grid {grid.name} ({len(grid)} poses" + (f", $\\gamma$ every {gstep:g}°)" if gstep != 5.0 else ")")
    panels = [euler_panel(grid, subject)]
    return GridPanels(panels, False, where, grid.name, note or _band_note(subject.rep, panels))


def _fine_gamma_step(kz: float, default: float) -> float:
    """The default gamma step, refined so a symmetry period (``kz``-fold about z) spans at least four rows (no aliasing)."""
    if not math.isfinite(kz) or kz <= 1:
        return default
    quarter = 360.0 / kz / 4.0
    for s in (10.0, 5.0, 3.0, 2.0, 1.0, 0.5):
        if s <= default and s <= quarter + 1e-9:
            return s
    return 0.5


def _alias_note(kz: float, gamma_step: float) -> str:
    """A warning for the title when the grid cannot resolve the gamma period of a ``kz``-fold z axis (Nyquist)."""
    if math.isfinite(kz) and kz > 1 and gamma_step > 360.0 / kz / 2.0:
        return f"grid step {gamma_step:g}° is coarser than half the symmetry period {360.0 / kz:.4g}°: colours alias (use a smaller --step)"
    return ""


def _band_note(rep: Representation, panels: Sequence[EulerPanel]) -> str:
    """A warning for the title when a grid step exceeds half the shortest period of a representation
    whose Lipschitz bound ``L`` is its highest frequency (the harmonic embedding's largest band)."""
    if not rep.lipschitz:
        return ""
    step = max(max(p.x_step, p.y_step) for p in panels)
    period = 360.0 / rep.lipschitz
    if step > period / 2.0 + 1e-9:
        return f"grid step {step:g}° is coarser than half the shortest period {period:.4g}° of the {rep.title} (band {rep.lipschitz:g}): colours alias (use a smaller --step)"
    return ""


def _beta_slice(beta: float, step: float, gamma_step: float) -> RotationGrid:
    """One beta slice of the SO(3) Euler grid: alpha every ``step``, gamma every ``gamma_step``."""
    return euler_grid(alpha=(0.0, 360.0, step), beta=(beta, beta + step, step), gamma=(0.0, 360.0, gamma_step), name=f"so3 beta={beta:g}")


def middle_panel(panels: Sequence[EulerPanel], sym: EulerSubject | SymLike) -> EulerPanel:
    """The slice to zoom into: off any beta boundary drawn, nearest beta = 30 deg."""
    bb = as_subject(sym).bounds[1]
    off = [v for v in panels if not any(abs((v.beta or 0.0) - b) < 1e-6 for b in bb)] or list(panels)
    return min(off, key=lambda v: abs((v.beta or 0.0) - 30.0))


# --------------------------------------------------------------------------------------
# Where glyphs sit, where the zoom looks


def pick_values(values: np.ndarray, want: int, prefer: float, margin: float = 0.0) -> np.ndarray:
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
    best_score, best = -1, u
    for offset in range(stride):
        cand = u[offset::stride]
        score = int(np.sum(np.isclose(np.mod(cand, prefer), 0.0) | np.isclose(np.mod(cand, prefer), prefer)))
        if score > best_score:
            best_score, best = score, cand
    return best


def glyph_values(kappa: float, values: np.ndarray, want: int, margin: float, lo: float = 0.0, hi: float = 360.0) -> np.ndarray:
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
    return best[1] if best is not None else pick_values(values, want, 45.0, margin)


def glyph_points(panel: EulerPanel, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Indices of the panel's poses at the chosen (x, y) values."""
    mx = np.isin(np.round(panel.x, 6), np.round(xs, 6))
    my = np.isin(np.round(panel.y, 6), np.round(ys, 6))
    return np.flatnonzero(mx & my)


def y_tick_step(sym: EulerSubject | SymLike, span: float) -> float:
    """Gamma tick spacing (degrees) for a panel spanning ``span`` degrees: fine in a zoom, the period where that reads well."""
    if span <= 70:
        return 10.0
    if span <= 100:
        return 15.0
    if span <= 200:
        return 30.0
    kz = as_subject(sym).folds[2]
    if math.isfinite(kz) and kz in (2, 4):
        return 90.0
    return 45.0 if not (math.isfinite(kz) and kz in (3, 6)) else 60.0


@dataclass
class ZoomWindow:
    """Where the zoom panel looks.

    Attributes:
        xlim, ylim: the limits (degrees; ``ylim`` may start below 0 across gamma = 0).
        glyph_x, glyph_y: alpha and gamma values of the labelled glyphs.
        where: for the title, e.g. ``"near $\\gamma$ = 180°"``.
    """

    xlim: tuple[float, float]
    ylim: tuple[float, float]
    glyph_x: np.ndarray
    glyph_y: np.ndarray
    where: str


def zoom_window(panel: EulerPanel, sym: EulerSubject | SymLike) -> ZoomWindow:
    """The zoom on a symmetry boundary (of those drawn: :attr:`EulerSubject.bounds`).

    Gamma is centred on the first gamma boundary (else on the wrap 0 = 360 deg), six grid
    steps either way; a full-turn alpha axis (SO(3)) is likewise centred on the first alpha
    boundary (else 90 deg).  Glyphs sit three steps either side of the centre line, so the
    reader sees near-identical poses with near-identical values.
    """
    b = as_subject(sym).bounds
    ys, xs = panel.y_step, panel.x_step
    g = b[2][0] if b[2] else 0.0
    ylim = (g - 6 * ys - ys / 2, g + 6 * ys + ys / 2)
    where = [f"$\\gamma$ = {g:.4g}°" if b[2] else "$\\gamma$ = 0° = 360°"]
    xlim = panel.xlim
    if panel.xlim[1] - panel.xlim[0] > 300:  # a full turn of alpha
        a_in = [a for a in b[0] if panel.xlim[0] < a < panel.xlim[1]]
        a = a_in[0] if a_in else 90.0
        xlim = (a - 6 * xs - xs / 2, a + 6 * xs + xs / 2)
        if a_in:
            where.append(f"$\\alpha$ = {a:.4g}°")
    cols = np.unique(np.round(panel.x[(panel.x >= xlim[0]) & (panel.x <= xlim[1])], 6))
    gx = cols[np.linspace(1, len(cols) - 2, 3).round().astype(int)] if len(cols) >= 5 else cols
    rows = np.array([g - 3 * ys, g + 3 * ys]) % 360.0
    avail = np.unique(panel.y)
    gy = avail[np.argmin(np.abs(avail[None, :] - rows[:, None]), axis=1)]  # boundaries off the grid (kappa 23)
    text = ("near " if b[2] or len(where) > 1 else "across ") + ", ".join(where)
    return ZoomWindow(xlim, ylim, gx, gy, text)


def check_component(component: str | None, rep: Representation | None = None) -> None:
    """Raise :class:`InputError` for a component name that is not one of ``rep``'s (default SARR) or ``"all"``."""
    names = rep.components if rep is not None else COMPONENTS
    if component is not None and component != "all" and component not in names:
        raise InputError(f"unknown component {component!r}; choose from {', '.join(names)} or all")


def shown_range(panels: Sequence[EulerPanel], component: str) -> tuple[float, float]:
    """The colour range of a figure: the representation's fixed one, else symmetric about 0 over
    what is shown (one ``component`` of every panel, or every component for ``"all"``)."""
    rep = panels[0].representation
    vals = [p.values if component == "all" else p.component(component) for p in panels]
    return value_range(rep, np.concatenate([np.ravel(v) for v in vals]))
