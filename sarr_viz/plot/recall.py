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

import functools
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Literal, Sequence

import numpy as np

from ..amgpd import AUC_RANGE_M, MAX_DIST_M, RATE_THRESHOLD_M, amgpd_curve
from ..bop_eval import evaluate_bop
from ..bop_metrics import MSPD_THRESHOLDS_PX, MSSD_THRESHOLDS, VSD_TAUS
from ..errors import InputError
from ..evaluate import TASK_TITLES, evaluate
from ..metrics import recalls
from .common import DEFAULT_DPI, check_dpi, check_output, new_figure, parse_size, plot_style, read_table, save_figure

__all__ = ["RecallCurves", "recall_curves", "bop_recall_curves", "recall_figure", "plot_recall", "BOP_SCORES"]

BOP_SCORES = ("vsd", "mssd", "mspd")
# Per BOP score: its AR thresholds, the axis label and unit, the default right end of the axis.
_BOP_AXES = {
    "vsd": ("AR$_{VSD}$", "VSD (mean over taus 0.05-0.5)", "", 0.6),
    "mssd": ("AR$_{MSSD}$", "MSSD / object diameter", "", 0.6),
    "mspd": ("AR$_{MSPD}$", "MSPD (px at 640 px width)", " px", 60.0),
}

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
        score: ``"c"`` (e against the ground truth), ``"s"`` (d_G), ``"g"`` (A(M)GPD, AR_G), or a BOP error
            (``"vsd"``, ``"mssd"``, ``"mspd"``: :func:`bop_recall_curves`).
        warnings: what evaluation skipped or counted as missing, one line each.
        recall_at: for a BOP score, ``{task: [recall at thresholds, per file]}`` (the
            matching depends on the threshold, so no per-instance errors are kept).
    """

    labels: list[str]
    errors: dict[str, list[np.ndarray]]
    ar: dict[str, list[float]]
    thresholds_deg: tuple[float, ...]
    score: str
    warnings: list[str]
    recall_at: dict[str, list[Callable[[np.ndarray], np.ndarray]]] | None = None

    def recall(self, task: str, i: int, thresholds: Any) -> np.ndarray:
        """``(T,)`` recall (fraction) of file ``i`` at ``thresholds``: ``mean(e < th)`` of its
        errors, or BOP's matching redone at each threshold for a BOP score."""
        if self.recall_at is not None:
            return self.recall_at[task][i](np.asarray(thresholds, np.float64))
        return recalls(self.errors[task][i], list(thresholds))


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


def bop_recall_curves(
    dataset_dir: str | os.PathLike,
    preds: Sequence[str | os.PathLike],
    labels: Sequence[str] | None = None,
    score: Literal["vsd", "mssd", "mspd"] = "mssd",
    split: str = "test",
    task: Literal["siso", "vivo", "both"] = "both",
    class_map: Any = None,
) -> RecallCurves:
    """BOP recall curves: each file scored by :func:`~sarr_viz.bop_eval.evaluate_bop` on the
    dataset's split, its recall of ``score`` by BOP's matching at every threshold.

    Raises:
        InputError: as :func:`~sarr_viz.bop_eval.evaluate_bop`, a label count that does not match.
    """
    if not preds:
        raise InputError("plot recall needs at least one --pred file")
    if labels and len(labels) != len(preds):
        raise InputError(f"got {len(labels)} --label for {len(preds)} --pred files; give one label per file or none")
    if score not in BOP_SCORES:
        raise InputError(f"unknown BOP score {score!r}; choose {', '.join(BOP_SCORES)}")
    names = list(labels) if labels else [Path(p).stem for p in preds]
    tasks = ("siso", "vivo") if task == "both" else (task,)
    at: dict[str, list[Callable[[np.ndarray], np.ndarray]]] = {t: [] for t in tasks}
    ar: dict[str, list[float]] = {t: [] for t in tasks}
    n: dict[str, list[np.ndarray]] = {t: [] for t in tasks}
    warn: list[str] = []
    for p, name in zip(preds, names):
        res = evaluate_bop(dataset_dir, read_table(p, "prediction"), split=split, class_map=class_map, task=task)
        warn += [f"{name}: {w}" for w in res.warnings]
        for t in tasks:
            sc = res.bop[t]
            at[t].append(functools.partial(sc.recall_curve, score))
            ar[t].append(sc.ar(score))
            n[t].append(np.zeros(int(sc.target.sum())))  # the instance count the titles show
    ths = VSD_TAUS if score == "vsd" else (MSSD_THRESHOLDS if score == "mssd" else MSPD_THRESHOLDS_PX)
    return RecallCurves(names, n, ar, tuple(ths), score, warn, at)


def recall_figure(curves: RecallCurves, max_threshold: float | None = None, size: Any = None, dpi: float = DEFAULT_DPI) -> Any:
    """Draw :class:`RecallCurves`: recall (%) against the threshold, one panel per task.

    ``max_threshold``: the right end of the axis (default 60 deg; for a BOP score 0.6, or
    60 px for MSPD).
    """

    dpi = check_dpi(dpi)
    if curves.score == "g":
        return _amgpd_figure(curves, size, dpi)
    if max_threshold is None:
        max_threshold = _BOP_AXES[curves.score][3] if curves.score in _BOP_AXES else 60.0
    if not (math.isfinite(max_threshold) and 0 < max_threshold <= 180):
        raise InputError(f"--max-threshold must lie in (0, 180] degrees, got {max_threshold}")
    tasks = list(curves.errors)
    metric = "AR$_C$" if curves.score == "c" else "AR$_S$"
    err_name = "rotational error $e$" if curves.score == "c" else "visual distance $d_G$"
    unit, axis_unit = "°", " (deg)"
    if curves.score in _BOP_AXES:
        metric, err_name, unit, _ = _BOP_AXES[curves.score]
        axis_unit = f" ({unit.strip()})" if unit else ""
    with plot_style():
        fig = new_figure(parse_size(size, dpi, (5.2 * len(tasks) + 0.4, 4.4)), dpi)
        axes = np.atleast_1d(fig.subplots(1, len(tasks), sharey=True))
        th = np.linspace(0.0, max_threshold, 481)
        for ax, t in zip(axes, tasks):
            for i, name in enumerate(curves.labels):
                color = _LINE_COLORS[i % len(_LINE_COLORS)]
                ls = _LINE_STYLES[(i // len(_LINE_COLORS)) % len(_LINE_STYLES)]
                ax.plot(th, 100.0 * curves.recall(t, i, th), color=color, ls=ls, lw=1.6, label=f"{name}: {metric} {curves.ar[t][i]:.1f}", zorder=3)
                at = [x for x in curves.thresholds_deg if x <= max_threshold]
                ax.scatter(at, 100.0 * curves.recall(t, i, at), color=color, s=18, zorder=4, edgecolors="white", linewidths=0.5)
            for x in curves.thresholds_deg:
                if x <= max_threshold:
                    ax.axvline(x, color="0.6", lw=0.7, ls=":", zorder=1)
                    ax.text(x, 101.5, f"{x:g}{unit}", ha="center", va="bottom", fontsize=7, color="0.4")
            n = len(curves.errors[t][0]) if curves.errors[t] else 0
            ax.set_title(f"{TASK_TITLES.get(t, t)} ({n} instances)", pad=14)
            ax.set_xlim(0, max_threshold)
            ax.set_ylim(0, 100)
            ax.set_xlabel(f"threshold on the {err_name}{axis_unit}")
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
    gt: str | os.PathLike | None,
    preds: Sequence[str | os.PathLike],
    labels: Sequence[str] | None = None,
    class_map: Any = None,
    task: Literal["siso", "vivo", "both"] = "both",
    score: Literal["c", "s", "g", "vsd", "mssd", "mspd"] = "c",
    targets: str | os.PathLike | None = None,
    canonicalize_gt: bool = False,
    canonicalize_pred: bool = False,
    max_threshold: float | None = None,
    size: Any = None,
    dpi: float = DEFAULT_DPI,
    log: Callable[[str], None] | None = None,
    grouped_primitives: str | os.PathLike | None = None,
    as_published: bool = False,
    bop: str | os.PathLike | None = None,
    split: str = "test",
) -> Path:
    """Score the files (:func:`recall_curves`, or :func:`bop_recall_curves` for a BOP score on
    the dataset ``bop``), draw (:func:`recall_figure`) and save the figure.

    Args:
        log: called with each evaluation warning (e.g. ``print`` to stderr).
        bop, split: a BOP dataset folder and split, for ``score`` vsd, mssd or mspd (``gt`` unused).
    """
    check_output(out)
    if bop is None and gt is None:
        raise InputError("give the ground truth: --gt GT.csv (or --bop DATASET_DIR with --score vsd, mssd or mspd)")
    if (score in BOP_SCORES) != (bop is not None):
        raise InputError("--score vsd/mssd/mspd needs --bop DATASET_DIR, and --bop one of those scores")
    if bop is not None:
        curves = bop_recall_curves(bop, preds, labels, score, split, task, class_map)  # type: ignore[arg-type]
    else:
        curves = recall_curves(gt, preds, labels, class_map, task, score, targets, canonicalize_gt, canonicalize_pred,  # type: ignore[arg-type]
                               grouped_primitives, as_published)
    if log is not None:
        for w in curves.warnings:
            log(w)
    return save_figure(recall_figure(curves, max_threshold, size, dpi), out)
