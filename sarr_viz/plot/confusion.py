"""``sarr-viz plot confusion``: symmetry-classification confusion matrices (paper appendix D).

Reads the class columns of a BOP results CSV (the paper's prediction files carry
``gt_sym_cls`` and ``pred_sym_cls``) and draws, per task, the matrix normalised per true
class (percent; the diagonal is each class's recall) beside the absolute counts, which show
the class imbalance.  SiSo uses the first row of each ``(scene_id, im_id, obj_id)`` in file
order, ViVo every row.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Sequence

import numpy as np

from ..colors import get_cmap
from ..errors import InputError
from ..evaluate import TASK_TITLES
from ..metrics import best_per_group, group_keys
from .common import DEFAULT_DPI, check_dpi, check_output, new_figure, parse_size, plot_style, read_table, save_figure

__all__ = ["Confusion", "confusion_matrix", "confusion_from_csv", "confusion_figure", "plot_confusion"]

_ROMAN = {"I": 1, "II": 2, "III": 3, "IV": 4, "V": 5, "VI": 6, "VII": 7, "VIII": 8, "IX": 9, "X": 10}
_EMPTY = {"", "nan", "none", "-", "-1"}


@dataclass
class Confusion:
    """One confusion matrix.

    Attributes:
        labels: class labels in display order.
        counts: ``(C, C)`` int64, rows true class, columns predicted class.
        task: ``"siso"`` or ``"vivo"``.
        skipped: rows left out because a class value was empty.
    """

    labels: list[str]
    counts: np.ndarray
    task: str
    skipped: int = 0

    @property
    def n(self) -> int:
        return int(self.counts.sum())

    @property
    def accuracy(self) -> float:
        """Fraction of rows classified correctly."""
        return float(np.trace(self.counts) / self.n) if self.n else float("nan")

    @property
    def normalized(self) -> np.ndarray:
        """``(C, C)`` rows divided by their sums (nan for a class with no rows)."""
        rows = self.counts.sum(axis=1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(rows > 0, self.counts / np.maximum(rows, 1), np.nan)

    @property
    def mean_class_accuracy(self) -> float:
        """Mean of the diagonal of :attr:`normalized` over classes that occur."""
        d = np.diag(self.normalized)
        d = d[np.isfinite(d)]
        return float(d.mean()) if d.size else float("nan")


def _label_key(label: str) -> tuple[int, float, str]:
    text = label.split(":")[-1].strip()
    if text.upper() in _ROMAN:
        return (0, _ROMAN[text.upper()], label)
    try:
        return (1, float(text), label)
    except ValueError:
        return (2, 0.0, label)


def _clean(value: str) -> str:
    v = value.strip()
    try:  # "2.0" and "2" are one class
        f = float(v)
        if f == int(f):
            v = str(int(f))
    except ValueError:
        pass
    return v


def confusion_matrix(true: Sequence[str], pred: Sequence[str], labels: Sequence[str] | None = None, task: str = "vivo") -> Confusion:
    """Count ``(true, predicted)`` pairs.

    Args:
        true, pred: class labels per row (strings; empty/``nan`` rows are skipped).
        labels: display order (default: roman numerals, then numbers, then text, sorted;
            every label seen in either column).
        task: name stored in the result.
    """
    t = [_clean(x) for x in true]
    p = [_clean(x) for x in pred]
    keep = [i for i in range(len(t)) if t[i].lower() not in _EMPTY and p[i].lower() not in _EMPTY]
    seen = sorted({t[i] for i in keep} | {p[i] for i in keep}, key=_label_key)
    order = list(labels) if labels else seen
    missing = [x for x in seen if x not in order]
    if missing:
        raise InputError(f"class labels {', '.join(missing)} are not among the given labels {', '.join(order)}")
    index = {lab: i for i, lab in enumerate(order)}
    counts = np.zeros((len(order), len(order)), dtype=np.int64)
    for i in keep:
        counts[index[t[i]], index[p[i]]] += 1
    return Confusion(order, counts, task, skipped=len(t) - len(keep))


def confusion_from_csv(
    path: str | os.PathLike,
    gt_column: str = "gt_sym_cls",
    pred_column: str = "pred_sym_cls",
    task: Literal["siso", "vivo", "both"] = "both",
) -> list[Confusion]:
    """Confusion matrices of a BOP results CSV's class columns, per task.

    Raises:
        InputError: unreadable or empty file, missing columns (naming the ones present),
            no row with both classes.
    """
    table = read_table(path, "prediction")
    for col in (gt_column, pred_column):
        if col not in table.extra:
            have = ", ".join(table.extra) or "none"
            raise InputError(f"{path}:1: no column {col!r} (extra columns: {have}); name the class columns with --gt-column/--pred-column")
    true, pred = table.extra[gt_column], table.extra[pred_column]
    tasks = ("siso", "vivo") if task == "both" else (task,)
    if any(t not in ("siso", "vivo") for t in tasks):
        raise InputError(f"unknown task {task!r}; choose siso, vivo or both")
    all_rows = confusion_matrix(true, pred)
    if all_rows.n == 0:
        raise InputError(f"{path}: no row has both {gt_column} and {pred_column}")
    out = []
    for t in tasks:
        if t == "vivo":
            out.append(Confusion(all_rows.labels, all_rows.counts, "vivo", all_rows.skipped))
        else:
            group, _, n = group_keys(table.keys(), table.keys()[:0])
            first = best_per_group(group, n)
            out.append(confusion_matrix([true[i] for i in first], [pred[i] for i in first], all_rows.labels, "siso"))
    return out


def confusion_figure(matrices: Sequence[Confusion], cmap: str = "Blues", size: Any = None, dpi: float = DEFAULT_DPI, title: str = "") -> Any:
    """Draw each matrix normalised (percent) and as counts, one row per task."""

    dpi = check_dpi(dpi)
    cm = get_cmap(cmap)
    n_cls = max(len(m.labels) for m in matrices)
    cell = 0.5 if n_cls <= 6 else 0.4
    w = 2 * (cell * n_cls + 1.8) + 0.6
    h = len(matrices) * (cell * n_cls + 1.9) + 0.6
    with plot_style():
        fig = new_figure(parse_size(size, dpi, (max(w, 7.0), max(h, 3.8))), dpi)
        axes = np.asarray(fig.subplots(len(matrices), 2)).reshape(len(matrices), 2)
        for r, m in enumerate(matrices):
            for c, (data, kind) in enumerate(((100.0 * m.normalized, "normalised per true class (%)"), (m.counts.astype(float), "counts"))):
                ax = axes[r, c]
                vmax = 100.0 if c == 0 else max(float(m.counts.max()), 1.0)
                im = ax.imshow(np.nan_to_num(data, nan=0.0), cmap=cm, vmin=0.0, vmax=vmax, aspect="equal")
                k = len(m.labels)
                for i in range(k):
                    for j in range(k):
                        v = data[i, j]
                        text = "–" if not np.isfinite(v) else (f"{v:.1f}" if c == 0 else f"{int(v)}")
                        dark = np.isfinite(v) and v > 0.55 * vmax
                        ax.text(j, i, text, ha="center", va="center", fontsize=7.5 if k <= 6 else 6.5, color="white" if dark else "black")
                ax.set_xticks(range(k), m.labels)
                ax.set_yticks(range(k), m.labels)
                ax.set_xlabel("predicted class")
                ax.set_ylabel("true class")
                for side in ("top", "right"):
                    ax.spines[side].set_visible(True)
                head = f"{TASK_TITLES.get(m.task, m.task)}, {kind}"
                if c == 0:
                    head += f"\naccuracy {100 * m.accuracy:.1f}%, mean per class {100 * m.mean_class_accuracy:.1f}%"
                else:
                    head += f"\n{m.n} instances" + (f" ({m.skipped} without a class left out)" if m.skipped else "")
                ax.set_title(head, fontsize=9)
                fig.colorbar(im, ax=ax, shrink=0.85, pad=0.02)
        if title:
            fig.suptitle(title)
    return fig


def plot_confusion(
    out: str | os.PathLike,
    pred: str | os.PathLike,
    gt_column: str = "gt_sym_cls",
    pred_column: str = "pred_sym_cls",
    task: Literal["siso", "vivo", "both"] = "both",
    cmap: str = "Blues",
    size: Any = None,
    dpi: float = DEFAULT_DPI,
) -> Path:
    """Read the class columns (:func:`confusion_from_csv`), draw and save the figure."""
    check_output(out)
    mats = confusion_from_csv(pred, gt_column, pred_column, task)
    title = f"Symmetry classification: {Path(pred).name} ({gt_column} vs {pred_column})"
    return save_figure(confusion_figure(mats, cmap, size, dpi, title), out)
