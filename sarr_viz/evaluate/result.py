"""What an evaluation returns: :class:`TaskResult` (per instance of SiSo or ViVo, and its
summaries: AR_C, AR_S, the median ``d_G``, the accuracies, AR_G, per object and per class)
and :class:`EvalResult` (the tasks, the JSON and the text table).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Any, Literal, Mapping

import numpy as np

from ..amgpd import amgpd_auc, amgpd_rate, class_mean
from ..errors import InputError
from ..io.bop import PoseTable
from ..io.jsonfile import write_json
from ..metrics import (
    THRESHOLDS_DEG,
    average_recall,
    recalls,
)

Task = Literal["siso", "vivo"]
TaskChoice = Literal["siso", "vivo", "both"]
SisoChoice = Literal["first", "most-visible"]
TASKS: tuple[Task, ...] = ("siso", "vivo")
TASK_TITLES = {"siso": "SiSo", "vivo": "ViVo"}


def _threshold_key(th: float) -> str:
    return f"{th:g}"


def _mean(x: np.ndarray) -> float:
    return float(np.mean(x)) if len(x) else math.nan


def _median(x: np.ndarray) -> float:
    return float(np.median(x)) if len(x) else math.nan


def _accuracy(x: np.ndarray, th: float) -> float:
    """Percent of errors strictly below ``th`` degrees (nan for none)."""
    return float(100.0 * np.mean(x < th)) if len(x) else math.nan


ACC_THRESHOLDS_DEG = (5.0, 15.0)  # the accuracies reported on d_G for every group


@dataclass
class TaskResult:
    """Per-instance results of one task (SiSo or ViVo), in ground-truth file order.

    Attributes:
        task: ``"siso"`` or ``"vivo"``.
        gt_index: ``(K,)`` rows of :attr:`EvalResult.gt` that count as instances.
        scene_id, im_id, obj_id: ``(K,)`` keys of the instances.
        gt_line: ``(K,)`` 1-based line of each instance in the ground-truth file.
        pred_index: ``(K,)`` matched prediction row (for AR_C), -1 where none.
        error_deg: ``(K,)`` rotational error ``e`` in degrees (180 where missing).
        class_name: ``(K,)`` symmetry class of each instance (None without a class map).
        class_kappa: class name -> its kappa (``"1,1,2"``; ``"none"`` for a group without one).
        class_group: class name -> its group type (``"C2"``, ``"T"``, ``"Cinf"``).
        class_canonic: class name -> whether it has a canonic pose (:func:`~sarr_viz.mapping.has_valid_fold`:
            a kappa whose fold keeps every pose equivalent; not a group without a kappa, nor the
            cube's ``4,4,4``); AR_C counts only those classes.
        pred_index_s: ``(K,)`` matched prediction row for AR_S (ViVo matches on ``d_G``).
        visual_error_deg: ``(K,)`` ``d_G`` in degrees (None without a class map).
        thresholds_deg: the recall thresholds.
        amgpd_m: ``(K,)`` A(M)GPD distance in metres of the AR_C match (inf where none; None
            without grouped primitives).
        amgpd_counted: ``(K,)`` the instances AR_G counts (all, or ``as_published`` those with
            a prediction).
    """

    task: str
    gt_index: np.ndarray
    scene_id: np.ndarray
    im_id: np.ndarray
    obj_id: np.ndarray
    gt_line: np.ndarray
    pred_index: np.ndarray
    error_deg: np.ndarray
    class_name: np.ndarray | None = None
    class_kappa: dict[str, str] = field(default_factory=dict)
    class_group: dict[str, str] = field(default_factory=dict)
    class_canonic: dict[str, bool] = field(default_factory=dict)
    pred_index_s: np.ndarray | None = None
    visual_error_deg: np.ndarray | None = None
    thresholds_deg: tuple[float, ...] = THRESHOLDS_DEG
    amgpd_m: np.ndarray | None = None
    amgpd_counted: np.ndarray | None = None

    def __len__(self) -> int:
        return int(len(self.gt_index))

    @property
    def n_missing(self) -> int:
        """Instances without a matched prediction (for AR_C)."""
        return int((self.pred_index < 0).sum())

    @property
    def kappa_mask(self) -> np.ndarray:
        """``(K,)`` instances whose class has a canonic pose (:attr:`class_canonic`; all of them
        without a class map): the instances AR_C counts."""
        if self.class_name is None:
            return np.ones(len(self), bool)
        without = [n for n, canonic in self.class_canonic.items() if not canonic]
        return ~np.isin(self.class_name, without) if without else np.ones(len(self), bool)

    @property
    def ar_c(self) -> float:
        """AR_C in percent, over the instances whose class has a canonic pose (nan if none has)."""
        mask = self.kappa_mask
        return average_recall(self.error_deg[mask], self.thresholds_deg) if mask.any() else math.nan

    @property
    def median_dg(self) -> float:
        """The median ``d_G`` in degrees (nan without a class map)."""
        return _median(self.visual_error_deg) if self.visual_error_deg is not None else math.nan

    def accuracy(self, th: float) -> float:
        """Percent of instances with ``d_G`` strictly below ``th`` degrees (nan without a class map)."""
        return _accuracy(self.visual_error_deg, th) if self.visual_error_deg is not None else math.nan

    @property
    def ar_s(self) -> float | None:
        """AR_S (recalls on ``d_G``) in percent, None without a class map."""
        if self.visual_error_deg is None:
            return None
        return average_recall(self.visual_error_deg, self.thresholds_deg)

    @property
    def mean_error_deg(self) -> float:
        return _mean(self.error_deg)

    def amgpd_counted_m(self, sel: np.ndarray | None = None) -> np.ndarray:
        """The A(M)GPD distances AR_G counts (of the instances ``sel``), in metres."""
        if self.amgpd_m is None or self.amgpd_counted is None:
            raise InputError("AR_G needs grouped primitives (give --grouped-primitives FILE.json)")
        keep = self.amgpd_counted if sel is None else self.amgpd_counted & sel
        return self.amgpd_m[keep]

    @property
    def ar_g(self) -> float | None:
        """AR_G in percent: the A(M)GPD(-S) AUC over all counted instances (None without primitives)."""
        return amgpd_auc(self.amgpd_counted_m()) if self.amgpd_m is not None else None

    def ar_g_means(self, objects: Mapping[int, Mapping[str, Any]] | None = None) -> tuple[float, float] | None:
        """The means over objects of their A(M)GPD(-S) AUC and of their "<2cm" rate (the authors'
        "A(M)GPD(-S) AUC" and "<2cm A(M)GPD(-S)"), None without grouped primitives.

        Args:
            objects: :meth:`per_object` when the caller has it already (the table and the JSON
                do), so the per-object loop runs once; else it is computed here.
        """
        if self.amgpd_m is None:
            return None
        rows = self.per_object() if objects is None else objects
        return (class_mean({k: d["ar_g"] for k, d in rows.items()}), class_mean({k: d["ar_g_2cm"] for k, d in rows.items()}))

    @property
    def ar_g_class_mean(self) -> float | None:
        """The mean over objects of their A(M)GPD(-S) AUC (the authors' "A(M)GPD(-S) AUC")."""
        means = self.ar_g_means()
        return None if means is None else means[0]

    @property
    def ar_g_2cm(self) -> float | None:
        """The mean over objects of the percent below 0.01 m (the authors' "<2cm A(M)GPD(-S)")."""
        means = self.ar_g_means()
        return None if means is None else means[1]

    def recalls(self, score: Literal["c", "s"] = "c") -> np.ndarray:
        """``(T,)`` recalls in [0, 1] at :attr:`thresholds_deg` on ``e`` (``"c"``) or ``d_G`` (``"s"``)."""
        return recalls(self._errors(score), self.thresholds_deg)

    def ranking(self, score: Literal["c", "s"] = "c") -> np.ndarray:
        """Instance positions sorted by error, worst first (ties in file order)."""
        e = self._errors(score)
        return np.argsort(-e, kind="stable")

    def _errors(self, score: str) -> np.ndarray:
        if score == "c":
            return self.error_deg
        if score == "s":
            if self.visual_error_deg is None:
                raise InputError("AR_S needs symmetry classes (give --dataset or --classes)")
            return self.visual_error_deg
        raise ValueError(f"score must be 'c' or 's', got {score!r}")

    def _summary(self, sel: np.ndarray) -> dict[str, Any]:
        e = self.error_deg[sel]
        ek = self.error_deg[sel & self.kappa_mask]
        out: dict[str, Any] = {
            "n": int(len(e)),
            "ar_c": average_recall(ek, self.thresholds_deg) if len(ek) else math.nan,
            "mean_error_deg": _mean(e),
        }
        if self.visual_error_deg is not None:
            es = self.visual_error_deg[sel]
            out["ar_s"] = average_recall(es, self.thresholds_deg)
            out["mean_visual_error_deg"] = _mean(es)
            out["median_dg"] = _median(es)
            out.update({f"acc{th:g}": _accuracy(es, th) for th in ACC_THRESHOLDS_DEG})
        if self.amgpd_m is not None:
            dg = self.amgpd_counted_m(sel)
            out["ar_g"], out["ar_g_2cm"] = amgpd_auc(dg), amgpd_rate(dg)
        return out

    def per_object(self) -> dict[int, dict[str, Any]]:
        """``{obj_id: {"n", "ar_c", "mean_error_deg", ["ar_s", "mean_visual_error_deg", "class"]}}``."""
        out: dict[int, dict[str, Any]] = {}
        for oid in np.unique(self.obj_id).tolist():
            sel = self.obj_id == oid
            d = self._summary(sel)
            if self.class_name is not None:
                d["class"] = str(self.class_name[np.flatnonzero(sel)[0]])
            out[int(oid)] = d
        return out

    def per_class(self) -> dict[str, dict[str, Any]]:
        """``{class name: {"kappa", "objects", "n", "ar_c", "ar_s", ...}}`` ({} without a class map)."""
        if self.class_name is None:
            return {}
        out: dict[str, dict[str, Any]] = {}
        for name in sorted(set(self.class_name.tolist()), key=_class_sort_key):
            sel = self.class_name == name
            d = {"kappa": self.class_kappa.get(name, ""), "group": self.class_group.get(name, ""),
                 "objects": sorted(set(self.obj_id[sel].tolist()))}
            d.update(self._summary(sel))
            out[name] = d
        return out

    def to_dict(self) -> dict[str, Any]:
        """The task's JSON object (AR and recalls in percent, unrounded; errors in degrees)."""
        d: dict[str, Any] = {
            "ar_c": self.ar_c,
            "mean_error_deg": self.mean_error_deg,
            "recalls": {_threshold_key(t): 100.0 * r for t, r in zip(self.thresholds_deg, self.recalls("c").tolist())},
        }
        if self.visual_error_deg is not None:
            d["ar_s"] = self.ar_s
            d["mean_visual_error_deg"] = _mean(self.visual_error_deg)
            d["median_dg"] = self.median_dg
            d.update({f"acc{th:g}": self.accuracy(th) for th in ACC_THRESHOLDS_DEG})
            d["recalls_s"] = {
                _threshold_key(t): 100.0 * r for t, r in zip(self.thresholds_deg, self.recalls("s").tolist())
            }
        objects = self.per_object()
        means = self.ar_g_means(objects)
        if means is not None:
            d.update(ar_g=self.ar_g, ar_g_class_mean=means[0], ar_g_2cm=means[1], n_ar_g=int(len(self.amgpd_counted_m())))
        d["n_instances"] = len(self)
        d["n_missing"] = self.n_missing
        d["thresholds_deg"] = list(self.thresholds_deg)
        d["per_object"] = {str(k): v for k, v in objects.items()}
        d["per_class"] = self.per_class()
        return d


_ROMAN = {"I": 1, "II": 2, "III": 3, "IV": 4, "V": 5, "VI": 6, "VII": 7, "VIII": 8, "IX": 9, "X": 10}


def _class_sort_key(name: str) -> tuple[str, int, str]:
    prefix, _, short = name.rpartition(":")
    return (prefix, _ROMAN.get(short, 99), short)


@dataclass
class EvalResult:
    """What :func:`evaluate` returns.

    Attributes:
        tasks: ``{"siso": TaskResult, "vivo": TaskResult}`` (those asked for).
        gt: the ground-truth table scored (after targets and canonicalization).
        pred: the prediction table scored (after canonicalization).
        warnings: one line per thing skipped or counted as missing.
    """

    tasks: dict[str, TaskResult]
    gt: PoseTable
    pred: PoseTable
    warnings: list[str] = field(default_factory=list)

    def __getitem__(self, task: str) -> TaskResult:
        if task not in self.tasks:
            raise KeyError(f"task {task!r} was not evaluated; have {', '.join(self.tasks)}")
        return self.tasks[task]

    def to_dict(self) -> dict[str, Any]:
        """``{"siso": {...}, "vivo": {...}}`` as documented in ``docs/eval.md``."""
        return {name: res.to_dict() for name, res in self.tasks.items()}

    def write_json(self, path: str | os.PathLike) -> None:
        """Write :meth:`to_dict` as JSON, atomically (nan becomes null)."""
        write_json(path, self.to_dict())

    def format_table(self, per_object: bool = True) -> str:
        """The human-readable report: overall figures, per class and per object, for each task."""
        lines: list[str] = []
        for name, res in self.tasks.items():
            lines += _format_task(TASK_TITLES[name], res, per_object)
            lines.append("")
        return "\n".join(lines).rstrip() + "\n"


def _format_row(label: str, d: dict[str, Any], has_s: bool) -> str:
    s = f"  {label:<22}{d['n']:>6} {d['ar_c']:7.2f}"
    if has_s:
        s += f" {d['ar_s']:7.2f}"
    s += f" {d['mean_error_deg']:8.2f}"
    if has_s:
        s += f" {d['median_dg']:8.2f} {d['acc5']:6.1f} {d['acc15']:6.1f}"
    if "ar_g" in d:
        s += f" {d['ar_g']:7.2f}"
    return s


def _class_label(name: str, d: Mapping[str, Any]) -> str:
    """``"tless:II (1,1,2)"``; a group without a kappa shows its type: ``"group:T (T)"``."""
    kappa = d.get("kappa", "")
    return f"{name} ({kappa if kappa != 'none' else d.get('group', '')})"


def _format_task(title: str, res: TaskResult, per_object: bool) -> list[str]:
    """The lines of one task in :meth:`EvalResult.format_table`."""
    vis = res.visual_error_deg
    head = f"{title}: {len(res)} instances"
    if res.n_missing:
        head += f", {res.n_missing} without a prediction (180 deg)"
    ar = f"  AR_C {res.ar_c:6.2f}"
    if vis is not None:
        ar += f"   AR_S {res.ar_s:6.2f}"
    ar += f"   mean error {res.mean_error_deg:6.2f} deg"
    if vis is not None:
        ar += f"   mean d_G {_mean(vis):6.2f} deg"
    ths = "  ".join(f"{_threshold_key(t):>5}" for t in res.thresholds_deg)
    lines = [head, ar, f"  recall (%) at   {ths}  deg", "  e        " + "  ".join(f"{100 * r:5.1f}" for r in res.recalls("c"))]
    has_s = vis is not None
    if has_s:
        lines.append("  d_G      " + "  ".join(f"{100 * r:5.1f}" for r in res.recalls("s")))
        lines.append(f"  median d_G {res.median_dg:6.2f} deg   accuracy (d_G) at 5 deg {res.accuracy(5.0):5.1f} %, "
                     f"at 15 deg {res.accuracy(15.0):5.1f} %")
        if not res.kappa_mask.all():
            lines.append(f"  AR_C over the {int(res.kappa_mask.sum())} instances whose class has a valid kappa fold "
                         "(groups without one, and folds such as the cube's 4,4,4, have no canonic pose)")
    cols = f"{'n':>6} {'AR_C':>7}" + (f" {'AR_S':>7}" if has_s else "") + f" {'mean e':>8}"
    if has_s:
        cols += f" {'med d_G':>8} {'acc5':>6} {'acc15':>6}"
    objects = res.per_object() if per_object or res.amgpd_m is not None else {}
    if res.amgpd_m is not None:
        cols += f" {'AR_G':>7}"
        lines.append(_ar_g_line(res, objects))
    classes = res.per_class()
    if classes:
        lines.append(f"  {'class (kappa)':<22}{cols}")
        lines += [_format_row(_class_label(cname, d), d, has_s) for cname, d in classes.items()]
    if per_object:
        lines.append(f"  {'object':<22}{cols}")
        for oid, d in objects.items():
            label = f"obj {oid}" + (f" {d['class']}" if "class" in d else "")
            lines.append(_format_row(label, d, has_s))
    return lines


def _ar_g_line(res: TaskResult, objects: Mapping[int, Mapping[str, Any]]) -> str:
    """``AR_G 74.0 (A(M)GPD(-S) AUC over 4904 instances)   class mean ...   <2cm ...`` (``objects``: ``res.per_object()``)."""
    n = len(res.amgpd_counted_m())
    left = f", {len(res) - n} without a prediction left out (--as-published)" if n < len(res) else ""
    auc, rate = res.ar_g_means(objects) or (math.nan, math.nan)
    return (f"  AR_G {res.ar_g:6.2f} (A(M)GPD(-S) AUC over {n} instances{left})   class mean {auc:6.2f}"
            f"   <2cm (the authors' rate below 1 cm, class mean) {rate:5.1f} %")
