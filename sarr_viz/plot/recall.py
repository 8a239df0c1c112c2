"""``sarr-viz plot recall``: recall against the error threshold for several prediction files.

Each prediction file is scored with :func:`sarr_viz.evaluate.evaluate` (the same matching
as ``sarr-viz eval``: SiSo = the first instance per key, ViVo = minimum-cost assignment), and
its recall ``mean(e < threshold)`` is drawn against the threshold, one panel per task.  The
AR_C thresholds (2, 5, 10, 15, 25, 40 deg) are marked with the recall at each; the legend
gives each file's AR_C (or AR_S with ``score="s"``).  ``score="g"`` draws the A(M)GPD curve
instead (with grouped primitives): the fraction of instances whose A(M)GPD distance is within
the threshold, 0 to 10 cm, whose normalised area is AR_G (:mod:`sarr_viz.amgpd`).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Literal, Sequence

import numpy as np

from ..amgpd import AUC_RANGE_M, MAX_DIST_M, RATE_THRESHOLD_M, amgpd_curve
from ..errors import InputError
from ..evaluate import TASK_TITLES, evaluate
from ..metrics import recalls
from .common import DEFAULT_DPI, check_dpi, check_output, new_figure, parse_size, plot_style, read_table, save_figure

__all__ = ["RecallCurves", "recall_curves", "recall_figure", "plot_recall"]

_LINE_COLORS = ("#1f5fd6", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#7f7f7f", "#bcbd22")
_LINE_STYLES = ("-", "--", "-.", ":")


@dataclass
class RecallCurves:
    """Per-instance errors of several prediction files, per task.

    Attributes:
        labels: one name per prediction file.
        errors: ``{task: [(K,) errors in degrees per file]}`` (``score="g"``: A(M)GPD distances in metres).
        ar: ``{task: [AR in percent per file]}``.
        thresholds_deg: the AR thresholds.
        score: ``"c"`` (e against the ground truth), ``"s"`` (d_G) or ``"g"`` (A(M)GPD, AR_G).
        warnings: what evaluation skipped or counted as missing, one line each.
    """

    labels: list[str]
    errors: dict[str, list[np.ndarray]]
    ar: dict[str, list[float]]
    thresholds_deg: tuple[float, ...]
    score: str
    warnings: list[str]


def recall_curves(
    gt: str | os.PathLike,
    preds: Sequence[str | os.PathLike],
    labels: Sequence[str] | None = None,
    class_map: Any = None,
    task: Literal["siso", "vivo", "both"] = "both",
    score: Literal["c", "s", "g"] = "c",
    targets: str | os.PathLike | None = None,
    canonicalize_gt: bool = False,
    canonicalize_pred: bool = False,
    grouped_primitives: str | os.PathLike | None = None,
    as_published: bool = False,
) -> RecallCurves:
    """Score every prediction file against the ground truth.

    Args:
        gt: ground-truth BOP results CSV.
        preds: prediction CSVs (at least one).
        labels: legend names (default the file names without extension).
        class_map: :class:`~sarr_viz.mapping.ClassMap` or anything ``evaluate`` accepts
            (needed for ``score="s"`` and the ``canonicalize_*`` options).
        task: ``"siso"``, ``"vivo"`` or ``"both"``.
        score: ``"c"``: rotational error e (AR_C); ``"s"``: visual distance d_G (AR_S).
        targets: BOP targets JSON (keep the first inst_count rows per target).
        canonicalize_gt, canonicalize_pred: canonicalize with the class map first.
        grouped_primitives: ES6D grouped primitives JSON (needed for ``score="g"``).
        as_published: score as the authors did (``eval --as-published``).

    Raises:
        InputError: empty or malformed files (naming file and line), a label count that does
            not match, ``score="s"`` without classes.
    """
    if not preds:
        raise InputError("plot recall needs at least one --pred file")
    if labels and len(labels) != len(preds):
        raise InputError(f"got {len(labels)} --label for {len(preds)} --pred files; give one label per file or none")
    if score not in ("c", "s", "g"):
        raise InputError(f"unknown score {score!r}; choose c (AR_C), s (AR_S) or g (AR_G)")
    if score == "g" and grouped_primitives is None:
        raise InputError("--score g (AR_G, the A(M)GPD curve) needs --grouped-primitives FILE.json")
    if score == "s" and class_map is None:
        raise InputError("--score s (AR_S, d_G) needs symmetry classes: give --dataset, --classes or --kappa")
    gt_t = read_table(gt, "ground-truth")
    names = list(labels) if labels else [Path(p).stem for p in preds]
    tasks = ("siso", "vivo") if task == "both" else (task,)
    errors: dict[str, list[np.ndarray]] = {t: [] for t in tasks}
    ar: dict[str, list[float]] = {t: [] for t in tasks}
    warn: list[str] = []
    ths: tuple[float, ...] = ()
    for p, name in zip(preds, names):
        res = evaluate(  # the path: eval's reader (unused fields counted, --as-published's reading)
            gt_t, p, class_map, task=task, targets=targets,
            canonicalize_gt=canonicalize_gt, canonicalize_pred=canonicalize_pred,
            grouped_primitives=grouped_primitives if score == "g" else None, as_published=as_published,
        )
        if len(res.pred) == 0:
            raise InputError(f"{p}: prediction file has no rows to score")
        warn += [f"{name}: {w}" for w in res.warnings]
        for t in tasks:
            tr = res[t]
            e = {"c": tr.error_deg, "s": tr.visual_error_deg, "g": tr.amgpd_counted_m() if score == "g" else None}[score]
            errors[t].append(np.asarray(e, dtype=np.float64))
            ar[t].append({"c": tr.ar_c, "s": float(tr.ar_s or 0.0), "g": float(tr.ar_g or 0.0)}[score])
            ths = tr.thresholds_deg
    return RecallCurves(names, errors, ar, ths, score, warn)


def recall_figure(curves: RecallCurves, max_threshold: float = 60.0, size: Any = None, dpi: float = DEFAULT_DPI) -> Any:
    """Draw :class:`RecallCurves`: recall (%) against the threshold (deg), one panel per task."""

    dpi = check_dpi(dpi)
    if curves.score == "g":
        return _amgpd_figure(curves, size, dpi)
    if not (math.isfinite(max_threshold) and 0 < max_threshold <= 180):
        raise InputError(f"--max-threshold must lie in (0, 180] degrees, got {max_threshold}")
    tasks = list(curves.errors)
    metric = "AR$_C$" if curves.score == "c" else "AR$_S$"
    err_name = "rotational error $e$" if curves.score == "c" else "visual distance $d_G$"
    with plot_style():
        fig = new_figure(parse_size(size, dpi, (5.2 * len(tasks) + 0.4, 4.4)), dpi)
        axes = np.atleast_1d(fig.subplots(1, len(tasks), sharey=True))
        th = np.linspace(0.0, max_threshold, int(round(max_threshold * 8)) + 1)
        for ax, t in zip(axes, tasks):
            for i, (name, e) in enumerate(zip(curves.labels, curves.errors[t])):
                color = _LINE_COLORS[i % len(_LINE_COLORS)]
                ls = _LINE_STYLES[(i // len(_LINE_COLORS)) % len(_LINE_STYLES)]
                ax.plot(th, 100.0 * recalls(e, th.tolist()), color=color, ls=ls, lw=1.6, label=f"{name}: {metric} {curves.ar[t][i]:.1f}", zorder=3)
                at = [x for x in curves.thresholds_deg if x <= max_threshold]
                ax.scatter(at, 100.0 * recalls(e, at), color=color, s=18, zorder=4, edgecolors="white", linewidths=0.5)
            for x in curves.thresholds_deg:
                if x <= max_threshold:
                    ax.axvline(x, color="0.6", lw=0.7, ls=":", zorder=1)
                    ax.text(x, 101.5, f"{x:g}°", ha="center", va="bottom", fontsize=7, color="0.4")
            n = len(curves.errors[t][0]) if curves.errors[t] else 0
            ax.set_title(f"{TASK_TITLES.get(t, t)} ({n} instances)", pad=14)
            ax.set_xlim(0, max_threshold)
            ax.set_ylim(0, 100)
            ax.set_xlabel(f"threshold on the {err_name} (deg)")
            ax.grid(True, color="0.93", lw=0.6, zorder=0)
            ax.legend(loc="lower right", frameon=True, framealpha=0.9)
        axes[0].set_ylabel("recall (%)")
        fig.suptitle(f"Recall against the error threshold; dots: the {metric} thresholds ({metric} = their mean recall)")
    return fig


def _amgpd_figure(curves: RecallCurves, size: Any, dpi: float) -> Any:
    """The A(M)GPD curve: accuracy (%) against the distance threshold (cm), 0 to 10 cm; legend AR_G."""
    tasks = list(curves.errors)
    with plot_style():
        fig = new_figure(parse_size(size, dpi, (5.2 * len(tasks) + 0.4, 4.4)), dpi)
        axes = np.atleast_1d(fig.subplots(1, len(tasks), sharey=True))
        th = np.linspace(0.0, AUC_RANGE_M, 401)
        for ax, t in zip(axes, tasks):
            for i, (name, d) in enumerate(zip(curves.labels, curves.errors[t])):
                color = _LINE_COLORS[i % len(_LINE_COLORS)]
                ls = _LINE_STYLES[(i // len(_LINE_COLORS)) % len(_LINE_STYLES)]
                ax.plot(100 * th, 100.0 * amgpd_curve(d, th), color=color, ls=ls, lw=1.6,
                        label=f"{name}: AR$_G$ {curves.ar[t][i]:.1f}", zorder=3)
            for x, what in ((RATE_THRESHOLD_M, "'<2cm'"), (MAX_DIST_M, "fail above")):
                ax.axvline(100 * x, color="0.6", lw=0.7, ls=":", zorder=1)
                ax.text(100 * x, 101.5, f"{100 * x:g} cm ({what})", ha="center", va="bottom", fontsize=7, color="0.4")
            n = len(curves.errors[t][0]) if curves.errors[t] else 0
            ax.set_title(f"{TASK_TITLES.get(t, t)} ({n} instances)", pad=14)
            ax.set_xlim(0, 100 * AUC_RANGE_M)
            ax.set_ylim(0, 100)
            ax.set_xlabel("threshold on the A(M)GPD distance (cm)")
            ax.grid(True, color="0.93", lw=0.6, zorder=0)
            ax.legend(loc="lower right", frameon=True, framealpha=0.9)
        axes[0].set_ylabel("accuracy (%)")
        fig.suptitle("A(M)GPD(-S) accuracy against the distance threshold (AR$_G$ = its normalised area, 0-10 cm)")
    return fig


def plot_recall(
    out: str | os.PathLike,
    gt: str | os.PathLike,
    preds: Sequence[str | os.PathLike],
    labels: Sequence[str] | None = None,
    class_map: Any = None,
    task: Literal["siso", "vivo", "both"] = "both",
    score: Literal["c", "s", "g"] = "c",
    targets: str | os.PathLike | None = None,
    canonicalize_gt: bool = False,
    canonicalize_pred: bool = False,
    max_threshold: float = 60.0,
    size: Any = None,
    dpi: float = DEFAULT_DPI,
    log: Callable[[str], None] | None = None,
    grouped_primitives: str | os.PathLike | None = None,
    as_published: bool = False,
) -> Path:
    """Score the files (:func:`recall_curves`), draw (:func:`recall_figure`) and save the figure.

    Args:
        log: called with each evaluation warning (e.g. ``print`` to stderr).
    """
    check_output(out)
    curves = recall_curves(gt, preds, labels, class_map, task, score, targets, canonicalize_gt, canonicalize_pred,
                           grouped_primitives, as_published)
    if log is not None:
        for w in curves.warnings:
            log(w)
    return save_figure(recall_figure(curves, max_threshold, size, dpi), out)
