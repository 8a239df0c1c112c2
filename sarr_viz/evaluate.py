"""``sarr-viz eval``: score rotation estimates against a (canonic) BOP ground truth.

:func:`evaluate` is the library call behind the CLI.  The semantics (they reproduce the
paper's published T-LESS figures, see ``docs/eval.md``):

* Ground-truth instances are the rows of the ground-truth table (after ``targets``: the
  first ``inst_count`` rows per target key in file order).  Predictions are matched to
  them per ``(scene_id, im_id, obj_id)``; a prediction whose key has no ground truth is
  skipped (a warning).
* **SiSo**: one instance per key -- the first ground-truth row in file order
  (``siso="first"``) or the most visible one (``siso="most-visible"``) -- scored against
  the first prediction row of that key in file order.
* **ViVo**: every instance; per key, predictions and instances are matched by minimum-cost
  assignment on the error being scored (``e`` for AR_C, ``d_G`` for AR_S).  Instances left
  without a prediction, missing predictions and ``nan`` rotations count 180 deg.
* AR_C is computed on the rotations as given; ``canonicalize_gt`` / ``canonicalize_pred``
  first map them to their canonic poses with the object's class.  AR_S uses ``d_G`` of the
  object's class and is computed whenever a class map is given.
* Any rotation group (SPEC §9): a class map may give an object a group no per-axis kappa
  expresses (``T``, ``group:I``, ``O@0.1,0.2,0.3``: a :class:`~sarr_viz.mapping.GroupClass`).
  Such objects have ``d_G`` -- AR_S, the median ``d_G`` and the accuracy at 5 and 15 deg --
  but no canonic pose, so their AR_C is ``nan`` (``null`` in JSON) and the overall AR_C is
  taken over the instances whose class has one (all of them for T-LESS or ITODD).  The same
  holds for a kappa whose fold is not valid on SO(3) (``mapping.has_valid_fold``: the cube's
  ``4,4,4``, CUB_XZ): its canonic pose need not look like the pose.
* AR_G (``grouped_primitives``): the A(M)GPD(-S) AUC of ES6D (:mod:`sarr_viz.amgpd`) of the
  pairs matched for AR_C; an instance without a prediction fails (``as_published``: is left
  out, as the authors' code does).
* ``as_published``: the authors' released semantics (``docs/eval.md``, "Reproducing the
  paper"): predicted matrices scored as given by the trace formula
  (:func:`~sarr_viz.metrics.trace_error_deg`; ``d_G`` on their SVD projection), ``nan``
  predictions are no candidates, SiSo keeps the first prediction of each run of rows with
  the same ``(im_id, obj_id)`` and then the best match of those, files are read leniently
  with a one-number ``R`` as the identity; one warning counts what it did.
"""

from __future__ import annotations

import dataclasses
import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Literal, Mapping, Sequence, Union

import numpy as np

from .amgpd import GroupedPrimitives, amgpd_auc, amgpd_distance, amgpd_rate, class_mean, load_grouped_primitives
from .errors import InputError
from .groups import group_trace_matrix, named_group
from .io.bop import BopReadWarning, PoseTable, filter_targets, read_results, read_targets
from .io.bop_dataset import read_scene_gt, read_scene_gt_info
from .io.jsonfile import write_json
from .mapping import (
    ClassMap,
    ObjectClass,
    canonicalize_table,
    check_rotations,
    has_valid_fold,
    load_symmetry_map,
    table_classes,
)
from .metrics import (
    MISSING_ERROR_DEG,
    THRESHOLDS_DEG,
    PairCost,
    assign_min_cost,
    average_recall,
    best_per_group,
    group_keys,
    recalls,
    rotation_error_deg,
    trace_error_deg,
    visual_error_deg,
)

__all__ = ["TaskResult", "EvalResult", "evaluate", "load_visibility", "TASKS"]

_TRIVIAL = named_group("C1")  # e is d_G of the trivial group

Task = Literal["siso", "vivo"]
TaskChoice = Literal["siso", "vivo", "both"]
SisoChoice = Literal["first", "most-visible"]
TASKS: tuple[Task, ...] = ("siso", "vivo")
TASK_TITLES = {"siso": "SiSo", "vivo": "ViVo"}

TableLike = Union[PoseTable, str, os.PathLike]
Targets = Union[str, os.PathLike, Iterable[Sequence[int]]]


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

    def _ar_g_objects(self) -> tuple[dict[int, float], dict[int, float]]:
        """Per object: the A(M)GPD(-S) AUC and the authors' "<2cm" rate (percent)."""
        auc: dict[int, float] = {}
        rate: dict[int, float] = {}
        for oid in np.unique(self.obj_id).tolist():
            d = self.amgpd_counted_m(self.obj_id == oid)
            auc[int(oid)], rate[int(oid)] = amgpd_auc(d), amgpd_rate(d)
        return auc, rate

    @property
    def ar_g_class_mean(self) -> float | None:
        """The mean over objects of their A(M)GPD(-S) AUC (the authors' "A(M)GPD(-S) AUC")."""
        return class_mean(self._ar_g_objects()[0]) if self.amgpd_m is not None else None

    @property
    def ar_g_2cm(self) -> float | None:
        """The mean over objects of the percent below 0.01 m (the authors' "<2cm A(M)GPD(-S)")."""
        return class_mean(self._ar_g_objects()[1]) if self.amgpd_m is not None else None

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
        if self.amgpd_m is not None:
            d.update(ar_g=self.ar_g, ar_g_class_mean=self.ar_g_class_mean, ar_g_2cm=self.ar_g_2cm,
                     n_ar_g=int(len(self.amgpd_counted_m())))
        d["n_instances"] = len(self)
        d["n_missing"] = self.n_missing
        d["thresholds_deg"] = list(self.thresholds_deg)
        d["per_object"] = {str(k): v for k, v in self.per_object().items()}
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
    if res.amgpd_m is not None:
        cols += f" {'AR_G':>7}"
        lines.append(_ar_g_line(res))
    classes = res.per_class()
    if classes:
        lines.append(f"  {'class (kappa)':<22}{cols}")
        lines += [_format_row(_class_label(cname, d), d, has_s) for cname, d in classes.items()]
    if per_object:
        lines.append(f"  {'object':<22}{cols}")
        for oid, d in res.per_object().items():
            label = f"obj {oid}" + (f" {d['class']}" if "class" in d else "")
            lines.append(_format_row(label, d, has_s))
    return lines


def _ar_g_line(res: TaskResult) -> str:
    """``AR_G 74.0 (A(M)GPD(-S) AUC over 4904 instances)   class mean ...   <2cm ...``."""
    n = len(res.amgpd_counted_m())
    left = f", {len(res) - n} without a prediction left out (--as-published)" if n < len(res) else ""
    return (f"  AR_G {res.ar_g:6.2f} (A(M)GPD(-S) AUC over {n} instances{left})   class mean {res.ar_g_class_mean:6.2f}"
            f"   <2cm (the authors' rate below 1 cm, class mean) {res.ar_g_2cm:5.1f} %")


# --------------------------------------------------------------------------------------
# Inputs


class _Log:
    """The warnings of one evaluation; under ``strict`` the first one is an error."""

    def __init__(self, strict: bool) -> None:
        self.strict = strict
        self.lines: list[str] = []

    def __call__(self, msg: str) -> None:
        if self.strict:
            raise InputError(f"{msg} (--strict)")
        self.lines.append(msg)


_PUBLISHED_HINT = "; eval --as-published reads such files as the authors' evaluation did"
_NOT_ROTATION_HINT = ("--as-published scores it as the authors did (trace formula), --project scores its SVD projection, "
                      "--lenient scores such rows 180 deg")


def _as_table(x: TableLike, lenient: bool, log: Any, unused: Sequence[str] = (), as_published: bool = False,
              hint: str = "") -> PoseTable:
    """A table from a path (read strictly, or leniently) or as given; a lenient read's summary is logged.

    ``unused`` columns are read leniently even in a strict read; ``as_published`` reads
    leniently with a one-number ``R`` as the identity; ``hint`` ends a strict read's error
    (the predictions: what ``--as-published`` would read; not the ground truth, which it reads as the default does).
    """
    if isinstance(x, PoseTable):
        table = x
    elif isinstance(x, (str, os.PathLike)):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", BopReadWarning)  # logged below, once
            table = read_results(x, lenient=lenient or as_published, unused=unused,
                                 scalar_r="identity" if as_published else "error", hint=hint)
    else:
        raise TypeError(f"expected a PoseTable or a path, got {type(x).__name__}")
    if table.read_report is not None and not table.read_report.clean:
        log(table.read_report.summary())
    return table


def _as_class_map(class_map: Any) -> ClassMap | None:
    """ClassMap, ``{obj_id: class or kappa}``, a dataset name, or None."""
    if class_map is None or isinstance(class_map, ClassMap):
        return class_map
    if isinstance(class_map, str):
        return ClassMap.from_args(dataset=class_map)
    if isinstance(class_map, Mapping):
        return ClassMap(load_symmetry_map(class_map, "<class map>"), None, "<class map>")
    raise TypeError(f"class_map must be a ClassMap, a mapping, a dataset name or None, got {type(class_map).__name__}")


def _targets_list(targets: Targets) -> list[tuple[int, int, int, int]]:
    if isinstance(targets, (str, os.PathLike)):
        return read_targets(targets)
    out = []
    for t in targets:
        vals = [int(v) for v in t]
        if len(vals) == 3:
            vals.append(1)
        if len(vals) != 4:
            raise InputError(f"target {t!r}: expected (scene_id, im_id, obj_id[, inst_count])")
        out.append((vals[0], vals[1], vals[2], vals[3]))
    return out


def load_visibility(gt: PoseTable, gt_info: str | os.PathLike | np.ndarray | None) -> np.ndarray:
    """Visible fraction ``(N,)`` of every ground-truth row, for ``siso="most-visible"``.

    Args:
        gt: the ground-truth table.
        gt_info: ``(N,)`` values; a BOP ``scene_gt_info.json`` (its scene id from the parent
            folder name ``000001``, or the table's only scene); a folder searched for
            ``*/scene_gt_info.json``; or None to use the table's ``score`` column (BOP ground
            truth CSVs such as ``gt_tless-test.csv`` carry ``visib_fract`` there).
            Rows are aligned with ``scene_gt_info`` entries through the ``scene_gt.json``
            beside it (same ``obj_id``, nearest ``cam_t_m2c``), else by position within the
            image (then the table must hold every instance of the image).

    Returns:
        ``(N,)`` float64 visible fractions.
    """
    n = len(gt)
    if gt_info is None:
        v = gt.score
        if not (np.isfinite(v).all() and (v >= 0).all() and (v <= 1).all()):
            raise InputError(
                f"{gt.path or '<ground truth>'}: --siso most-visible needs --gt-info scene_gt_info.json "
                f"(the ground truth's score column is not a visible fraction in [0, 1])"
            )
        return v.astype(np.float64)
    if isinstance(gt_info, np.ndarray) or (isinstance(gt_info, Sequence) and not isinstance(gt_info, str)):
        v = np.asarray(gt_info, dtype=np.float64).reshape(-1)
        if v.shape != (n,):
            raise ValueError(f"visibility must have shape ({n},), got {v.shape}")
        return v
    p = Path(gt_info)
    if p.is_dir():
        files = sorted(p.glob("*/scene_gt_info.json")) or sorted(p.glob("scene_gt_info.json"))
        if not files:
            raise InputError(f"{p}: no scene_gt_info.json found (expected {p}/<scene_id>/scene_gt_info.json)")
    elif p.is_file():
        files = [p]
    else:
        raise InputError(f"{p}: no such file or folder")
    scenes = np.unique(gt.scene_id)
    vis = np.full(n, np.nan)
    for f in files:
        try:
            sid = int(f.parent.name)
        except ValueError:
            if len(files) == 1 and len(scenes) == 1:
                sid = int(scenes[0])
            else:
                raise InputError(f"{f}: cannot tell its scene id (put it in a folder named like 000001)") from None
        info = read_scene_gt_info(f)
        scene_gt = read_scene_gt(f.with_name("scene_gt.json")) if f.with_name("scene_gt.json").is_file() else None
        in_scene = np.flatnonzero(gt.scene_id == sid)
        for im in np.unique(gt.im_id[in_scene]).tolist():
            rows = in_scene[gt.im_id[in_scene] == im]
            entries = info.get(int(im))
            if not isinstance(entries, list):
                raise InputError(f"{f}: no entry for im_id {im} (needed by {gt.where(int(rows[0]))})")
            vis[rows] = _align_visibility(gt, rows, entries, scene_gt.get(int(im)) if scene_gt else None, f)
    missing = np.flatnonzero(np.isnan(vis))
    if missing.size:
        raise InputError(f"{gt.where(int(missing[0]))}: no visibility for this row in {gt_info} (scene not found)")
    return vis


def _visib(entry: Any, f: Path) -> float:
    try:
        return float(entry["visib_fract"])
    except (KeyError, TypeError, ValueError):
        raise InputError(f"{f}: entry without a numeric visib_fract: {str(entry)[:80]}") from None


def _align_visibility(gt: PoseTable, rows: np.ndarray, entries: list, gt_entries: list | None, f: Path) -> np.ndarray:
    if gt_entries is None:
        if len(entries) != len(rows):
            raise InputError(
                f"{f}: image {int(gt.im_id[rows[0]])} has {len(entries)} instances but the ground truth "
                f"{len(rows)} rows ({gt.where(int(rows[0]))}); put scene_gt.json beside it to match by object and translation"
            )
        return np.array([_visib(e, f) for e in entries])
    out = np.empty(len(rows))
    used: set[int] = set()
    for k, r in enumerate(rows.tolist()):
        cands = [j for j, e in enumerate(gt_entries) if e["obj_id"] == int(gt.obj_id[r]) and j not in used]
        if not cands:
            raise InputError(f"{gt.where(r)}: no instance of obj_id {int(gt.obj_id[r])} in {f.with_name('scene_gt.json')}")
        t = gt.t[r]
        if np.isfinite(t).all():
            d = [float(np.linalg.norm(np.asarray(gt_entries[j]["t"], float) - t)) for j in cands]
            j = cands[int(np.argmin(d))]
        else:
            j = cands[0]
        used.add(j)
        out[k] = _visib(entries[j], f)
    return out


# --------------------------------------------------------------------------------------
# The evaluation


def _first_row_where(table: PoseTable, mask: np.ndarray) -> str:
    return table.where(int(np.flatnonzero(mask)[0]))


def _validated(table: PoseTable, what: str, lenient: bool, log: _Log) -> tuple[PoseTable, np.ndarray]:
    """Rotations checked as ``map`` checks them (:func:`~sarr_viz.mapping.check_rotations`).

    Near-rotations (within ``SO3_TOL``) are scored as given; a non-rotation (det < 0, off
    SO(3), partly non-finite) is an error naming its line, or with ``lenient`` scored 180 deg
    (nan) and logged.

    Returns:
        The table with the checked rotations, and the ``(N,)`` mask of non-rotations.
    """
    check = check_rotations(table, "missing" if lenient else "raise", hint="use --lenient to score such rows 180 deg", project_near=False)
    if check.n_invalid:
        log(
            f"{check.n_invalid} {what} are not rotation matrices (first {check.first_where}: {check.first_why}); "
            "scored 180 deg (--lenient)"
        )
    return table.replace(R=check.R), check.invalid


Mode = Literal["strict", "lenient", "project", "published"]


def _validated_pred(table: PoseTable, mode: Mode, log: Any) -> tuple[PoseTable, np.ndarray, np.ndarray]:
    """Predicted rotations checked (:func:`_validated`), or projected, or kept as given.

    ``"lenient"`` refuses a file where more than half of the predictions are not rotations
    (not a small defect: the error names ``--as-published`` and ``--project``);
    ``"project"`` scores the SVD projection of each non-rotation; ``"published"`` scores
    the matrices as given (the trace formula) and their projection for ``d_G``.

    Returns:
        The table to score, the ``(N,)`` mask of non-rotations, and ``(N, 3, 3)`` rotations for ``d_G``.
    """
    if mode == "strict":
        check = check_rotations(table, "raise", hint=_NOT_ROTATION_HINT, project_near=False)
        return table.replace(R=check.R), check.invalid, check.R
    check = check_rotations(table, "missing" if mode == "lenient" else "project", hint=_NOT_ROTATION_HINT, project_near=False)
    n = check.n_invalid
    first = f"first {check.first_where}: {check.first_why}"
    n_rows = int(np.isfinite(table.R).any(axis=(1, 2)).sum())
    if mode == "lenient" and 2 * n > n_rows:
        raise InputError(
            f"{table.path or '<predictions>'}: {n} of {n_rows} predictions are not rotation matrices ({first}): too many "
            "to score 180 deg (--lenient); --as-published scores them as the authors did (trace formula), "
            "--project scores their SVD projection"
        )
    if n:
        log(_invalid_note(n, int((check.invalid & ~np.isfinite(table.R).all(axis=(1, 2))).sum()), first, mode))
    if mode == "published":
        raw = np.where(np.isfinite(table.R).all(axis=(1, 2))[:, None, None], table.R, np.nan)
        return table.replace(R=raw), check.invalid, check.R
    return table.replace(R=check.R), check.invalid, check.R


def _invalid_note(n: int, partial: int, first: str, mode: Mode) -> str:
    """What was done to the ``n`` predicted non-rotations, of which ``partial`` have some non-finite
    entries (--project and --as-published read those as missing: there is nothing to project)."""
    if mode == "lenient":
        return f"{n} predictions are not rotation matrices ({first}); scored 180 deg (--lenient)"
    gone = f"{partial} with some non-finite entries read as missing" if partial else ""
    if mode == "published":
        done = (f"{n - partial} predictions that are not rotation matrices scored as given by the trace formula "
                f"({first}); AR_S on their SVD projection") if n > partial else ""
        return "; ".join(x for x in (done, gone and gone + " (no candidates)") if x)
    done = f"{n} predictions are not rotation matrices ({first}); " + (f"{n - partial} " if partial else "")
    return done + "scored their SVD projection (--project)" + (f", {gone} (180 deg)" if partial else "")


def _first_of_runs(table: PoseTable, eligible: np.ndarray) -> np.ndarray:
    """``(N,)`` the authors' SiSo rows: of the ``eligible`` rows in file order, the first of
    each run with the same ``(im_id, obj_id)`` (they compare with the previous kept row)."""
    rows = np.flatnonzero(eligible)
    k = np.stack([table.im_id[rows], table.obj_id[rows]], axis=1)
    first = np.ones(len(rows), bool)
    first[1:] = (k[1:] != k[:-1]).any(axis=1)
    out = np.zeros(len(table), bool)
    out[rows[first]] = True
    return out


def _split_keys(pred: PoseTable, pred_group: np.ndarray) -> tuple[int, str]:
    """Keys (with ground truth) whose prediction rows are not contiguous in the file: how many, and the first row."""
    start = np.ones(len(pred_group), bool)
    start[1:] = pred_group[1:] != pred_group[:-1]
    runs = np.bincount(pred_group[start & (pred_group >= 0)], minlength=int(pred_group.max()) + 1 if len(pred_group) else 0)
    split = runs > 1
    if not split.any():
        return 0, ""
    rows = np.flatnonzero(start & (pred_group >= 0))
    _, firsts = np.unique(pred_group[rows], return_index=True)
    again = np.ones(len(rows), bool)
    again[firsts] = False  # the run starts after the first of their key
    return int(split.sum()), pred.where(int(rows[again][0]))


Matched = tuple[np.ndarray, np.ndarray, np.ndarray, Union[np.ndarray, None], Union[np.ndarray, None]]


def _siso_published(sc: _Scorer, groups: Groups, gt_first: np.ndarray, pred_first: np.ndarray) -> Matched:
    """The authors' SiSo: their instances (``gt_first``) matched to their candidates (``pred_first``) by minimum cost."""
    gt_group, pred_group, n_groups = groups
    gi = np.flatnonzero(gt_first)
    pg = np.where(pred_first, pred_group, -1)
    pi, e = assign_min_cost(gt_group[gi], pg, n_groups, lambda g, p: sc.cost_c(gi[g], p), return_cost=True)
    pi_s = e_s = None
    if sc.syms is not None:
        pi_s, e_s = assign_min_cost(gt_group[gi], pg, n_groups, lambda g, p: sc.cost_s(gi[g], p), return_cost=True)
    return gi, pi, e, pi_s, e_s


def _add_ar_g(res: TaskResult, sc: _Scorer, prims: GroupedPrimitives, published: Any) -> None:
    """Set ``res.amgpd_m`` / ``amgpd_counted``: the A(M)GPD of each instance's AR_C match; as
    published (``published``: where its notes go) without the instances that have no prediction."""
    unknown = np.flatnonzero(~np.isin(res.obj_id, prims.obj_ids))
    if unknown.size:
        i = int(unknown[0])
        raise InputError(f"{prims.path or '<grouped primitives>'}: no grouped primitives for obj_id {int(res.obj_id[i])} "
                         f"(ground truth {sc.gt.where(int(res.gt_index[i]))}); the file has ids {_id_range(prims.obj_ids)}")
    idx = prims.index_of(res.obj_id)
    d = np.full(len(res), np.inf)
    ok = res.pred_index >= 0
    if ok.any():
        d[ok] = amgpd_distance(sc.pred.R[res.pred_index[ok]], sc.gt.R[res.gt_index[ok]], idx[ok], prims)
    res.amgpd_m = np.where(np.isnan(d), np.inf, d)
    res.amgpd_counted = ok.copy() if published is not None else np.ones(len(res), bool)
    if published is not None and res.n_missing:
        published(f"{TASK_TITLES[res.task]} AR_G leaves out the {res.n_missing} instances without a prediction")


def _canonicalized(table: PoseTable, cmap: ClassMap, log: _Log) -> PoseTable:
    out, report = canonicalize_table(table, cmap, force=True)
    for line in report.forced:
        log(line)
    return out


def _warn_inputs(gt: PoseTable, pred: PoseTable, pred_group: np.ndarray, invalid: tuple[np.ndarray, np.ndarray], log: _Log) -> None:
    """Ground truth without a rotation, nan predictions, predictions without ground truth."""
    gt_bad = ~np.isfinite(gt.R).all(axis=(1, 2)) & ~invalid[0]
    if gt_bad.any():
        log(f"{int(gt_bad.sum())} ground-truth rows have no finite rotation (first {_first_row_where(gt, gt_bad)}); scored 180 deg")
    pred_bad = ~np.isfinite(pred.R).all(axis=(1, 2)) & ~invalid[1] & (pred_group >= 0)
    if pred_bad.any():
        log(f"{int(pred_bad.sum())} predictions have nan rotations (first {_first_row_where(pred, pred_bad)}); scored 180 deg")
    skipped = pred_group < 0
    if skipped.any():
        log(
            f"{int(skipped.sum())} predictions have no ground truth for their (scene_id, im_id, obj_id) "
            f"(first {_first_row_where(pred, skipped)}); skipped"
        )


@dataclass
class _Scorer:
    """Errors of prediction rows against ground-truth rows.

    ``e`` (AR_C) needs nothing else; ``d_G`` (AR_S) needs each ground-truth row's symmetry:
    ``syms`` are the distinct object classes (kappa classes or groups, each with a ``name``, a
    ``kappa_str`` and a ``group()``) and ``code`` the index of each row's.  ``d_G`` is taken
    on the rotations before any canonicalization (``gt_raw``, ``pred_raw``): the same value
    where a fold is valid, and still the right one where it is not (the cube's ``4,4,4``,
    whose canonic pose is up to 63 deg from the input).
    """

    gt: PoseTable
    pred: PoseTable
    syms: list[ObjectClass] | None
    code: np.ndarray
    gt_raw: np.ndarray | None = None
    pred_raw: np.ndarray | None = None
    trace: bool = False  # e by the trace formula (as published)

    @classmethod
    def build(cls, gt: PoseTable, pred: PoseTable, classes: Mapping[int, ObjectClass] | None,
              raw: tuple[np.ndarray, np.ndarray] | None = None) -> _Scorer:
        if classes is None:
            return cls(gt, pred, None, np.zeros(len(gt), dtype=np.int64))
        objs, inv = np.unique(gt.obj_id, return_inverse=True)
        syms = list(dict.fromkeys(classes[o] for o in objs.tolist()))
        code = np.array([syms.index(classes[o]) for o in objs.tolist()], dtype=np.int64)[inv.reshape(-1)]
        gt_raw, pred_raw = raw if raw is not None else (gt.R, pred.R)
        return cls(gt, pred, syms, code, gt_raw, pred_raw)

    def cost_c(self, gi: np.ndarray, pi: np.ndarray) -> np.ndarray:
        """``e`` in degrees of prediction rows ``pi`` against ground-truth rows ``gi``."""
        if self.trace:
            return trace_error_deg(self.pred.R[pi], self.gt.R[gi])
        return rotation_error_deg(self.pred.R[pi], self.gt.R[gi])

    def cost_s(self, gi: np.ndarray, pi: np.ndarray) -> np.ndarray:
        """``d_G`` in degrees, with the symmetry of each ground-truth row."""
        assert self.syms is not None
        out = np.empty(len(gi))
        codes = self.code[gi]
        for c in np.unique(codes).tolist():
            sel = codes == c
            out[sel] = visual_error_deg(self.pred_raw[pi[sel]], self.gt_raw[gi[sel]], self.syms[c].group())  # type: ignore[index]
        return out

    def block_c(self, gi: np.ndarray, pi: np.ndarray) -> np.ndarray:
        """``e`` in degrees of all pairs of ground-truth rows ``gi`` and prediction rows ``pi``: ``(a, b)``."""
        return self._block(self.gt.R[gi], self.pred.R[pi], None)

    def block_s(self, gi: np.ndarray, pi: np.ndarray) -> np.ndarray:
        """``d_G`` in degrees of all pairs (the rows of one key: one object, one symmetry): ``(a, b)``."""
        assert self.syms is not None and self.gt_raw is not None and self.pred_raw is not None
        codes = np.unique(self.code[gi])
        if len(codes) > 1:  # not one key's rows: pair by pair
            return self.cost_s(np.repeat(gi, len(pi)), np.tile(pi, len(gi))).reshape(len(gi), len(pi))
        return self._block(self.gt_raw[gi], self.pred_raw[pi], self.syms[int(codes[0])].group())

    @staticmethod
    def _block(R_gt: np.ndarray, R_pred: np.ndarray, group: Any) -> np.ndarray:
        """Errors in degrees from the all-pairs traces (180 where a rotation is not finite)."""
        ok_g = np.isfinite(R_gt).all(axis=(1, 2))
        ok_p = np.isfinite(R_pred).all(axis=(1, 2))
        A = R_gt if ok_g.all() else np.where(ok_g[:, None, None], R_gt, np.eye(3))
        B = R_pred if ok_p.all() else np.where(ok_p[:, None, None], R_pred, np.eye(3))
        e = group_trace_matrix(A, B, group if group is not None else _TRIVIAL)
        e -= 1.0  # in place: arccos((tr - 1) / 2) in degrees
        e *= 0.5
        np.clip(e, -1.0, 1.0, out=e)
        np.arccos(e, out=e)
        e *= 180.0 / math.pi
        if not (ok_g.all() and ok_p.all()):
            e[~(ok_g[:, None] & ok_p[None, :])] = MISSING_ERROR_DEG
        return e

    @staticmethod
    def errors(cost: PairCost, gi: np.ndarray, pi: np.ndarray) -> np.ndarray:
        """Errors of matched pairs; 180 deg where ``pi`` is -1 (no prediction)."""
        e = np.full(len(gi), MISSING_ERROR_DEG)
        ok = pi >= 0
        if ok.any():
            e[ok] = cost(gi[ok], pi[ok])
        return e


Groups = tuple[np.ndarray, np.ndarray, int]


def _score_task(name: Task, sc: _Scorer, groups: Groups, siso: SisoChoice, gt_info: Any, ths: tuple[float, ...],
                blocks: tuple[np.ndarray, np.ndarray] | None = None) -> TaskResult:
    """Match predictions to instances (SiSo: first ones, or the authors' ``blocks``; ViVo: minimum cost) and score them."""
    gt_group, pred_group, n_groups = groups
    pi_s = e_s = None
    if name == "siso" and blocks is not None:
        gi, pi, e, pi_s, e_s = _siso_published(sc, groups, *blocks)
    elif name == "siso":
        prio = load_visibility(sc.gt, gt_info) if siso == "most-visible" else None
        gi = best_per_group(gt_group, n_groups, prio)
        pi = best_per_group(pred_group, n_groups)
        e = sc.errors(sc.cost_c, gi, pi)
        if sc.syms is not None:
            pi_s, e_s = pi, sc.errors(sc.cost_s, gi, pi)
    else:
        gi = np.arange(len(sc.gt))
        pi, e = assign_min_cost(gt_group, pred_group, n_groups, sc.cost_c, return_cost=True, block_cost=sc.block_c)
        if sc.syms is not None:
            pi_s, e_s = assign_min_cost(gt_group, pred_group, n_groups, sc.cost_s, return_cost=True, block_cost=sc.block_s)
    names = np.array([s.name for s in sc.syms], dtype=object) if sc.syms is not None else None
    return TaskResult(
        task=name,
        gt_index=gi,
        scene_id=sc.gt.scene_id[gi],
        im_id=sc.gt.im_id[gi],
        obj_id=sc.gt.obj_id[gi],
        gt_line=sc.gt.lines[gi],
        pred_index=pi,
        error_deg=e,
        class_name=names[sc.code[gi]] if names is not None else None,
        class_kappa={s.name: s.kappa_str for s in sc.syms or []},
        class_group={s.name: s.group().type_name for s in sc.syms or []},
        class_canonic={s.name: has_valid_fold(s) for s in sc.syms or []},
        pred_index_s=pi_s,
        visual_error_deg=e_s,
        thresholds_deg=ths,
    )


def _check_choices(task: str, siso: str, strict: bool, lenient: bool) -> None:
    if task not in ("siso", "vivo", "both"):
        raise InputError(f"unknown task {task!r}; choose siso, vivo or both")
    if siso not in ("first", "most-visible"):
        raise InputError(f"unknown SiSo choice {siso!r}; choose first or most-visible")
    if strict and lenient:
        raise InputError("--strict and --lenient contradict each other: choose one")


def _select_targets(gt: PoseTable, targets: Targets | None) -> PoseTable:
    if targets is not None:
        gt = filter_targets(gt, _targets_list(targets), order="file")
    if len(gt) == 0:
        raise InputError(f"{gt.path or '<ground truth>'}: no ground-truth rows to evaluate" + (" in the targets" if targets is not None else ""))
    return gt


def evaluate(
    gt: TableLike,
    pred: TableLike,
    class_map: Any = None,
    task: TaskChoice = "both",
    siso: SisoChoice = "first",
    gt_info: str | os.PathLike | np.ndarray | None = None,
    canonicalize_gt: bool = False,
    canonicalize_pred: bool = False,
    targets: Targets | None = None,
    strict: bool = False,
    thresholds_deg: Sequence[float] = THRESHOLDS_DEG,
    lenient: bool = False,
    as_published: bool = False,
    project: bool = False,
    grouped_primitives: str | os.PathLike | GroupedPrimitives | None = None,
) -> EvalResult:
    """Score rotation estimates against a ground truth (SiSo and/or ViVo; AR_C and AR_S).

    Args:
        gt: ground-truth :class:`PoseTable` or CSV path (canonic, or raw with ``canonicalize_gt``).
        pred: predictions :class:`PoseTable` or CSV path (BOP results format).
        class_map: :class:`~sarr_viz.mapping.ClassMap`, ``{obj_id: class, kappa or group spec}``,
            a dataset name (``"tless"``) or None.  Needed for AR_S, the per-class breakdown and the
            ``canonicalize_*`` options; every object id in both tables must be known.
        task: ``"siso"``, ``"vivo"`` or ``"both"``.
        siso: SiSo instance per key: ``"first"`` in file order, or ``"most-visible"``.
        gt_info: visibility source for ``siso="most-visible"`` (see :func:`load_visibility`).
        canonicalize_gt: canonicalize the ground truth first (a raw BOP ground truth).
        canonicalize_pred: canonicalize the predictions first (scores a method that ignores
            symmetry by its canonic pose).
        targets: BOP targets (path or ``(scene_id, im_id, obj_id, inst_count)`` tuples): keep the
            first ``inst_count`` ground-truth rows per target key, drop the others.
        strict: raise :class:`InputError` instead of warning (skipped predictions, ``nan``
            rotations, instances without a prediction).
        thresholds_deg: recall thresholds in degrees.
        lenient: read paths leniently (:func:`~sarr_viz.io.bop.read_results`), score non-rotations
            180 deg (warned; refused where they are more than half of the predictions).
        as_published: the authors' released semantics (module docstring), counted in one
            warning.  A malformed ``t``, ``score``, ``time`` (unused) is a counted warning.
        project: score the SVD projection of each predicted non-rotation (counted).
        grouped_primitives: ES6D grouped primitives (JSON path or ``GroupedPrimitives``): adds AR_G.

    Returns:
        :class:`EvalResult` with per-instance errors per task.

    Raises:
        InputError: bad files, unknown object ids, non-rotations (naming file and line), or
            any warning under ``strict``.
    """
    mode = _pred_mode(task, siso, strict, lenient, as_published, project)
    ths = tuple(float(t) for t in thresholds_deg)
    log = _Log(strict)
    published: list[str] = []  # as_published: the parts of its one warning
    note = published.append if as_published else log
    prims = _as_primitives(grouped_primitives)
    gt_t = _as_table(gt, lenient, log, ("t", "score", "time") if siso == "first" else ("time",))
    pred_t = _as_table(pred, lenient, note, ("t", "score", "time"), as_published, _PUBLISHED_HINT)
    cmap = _as_class_map(class_map)
    if cmap is None and (canonicalize_gt or canonicalize_pred):
        raise InputError("--canonicalize-gt/--canonicalize-pred need symmetry classes: give --dataset or --classes")
    gt_t = _select_targets(gt_t, targets)
    classes = _object_classes(gt_t, pred_t, cmap)
    gt_t, gt_invalid = _validated(gt_t, "ground-truth rows", lenient, log)
    pred_t, pred_invalid, pred_rot = _validated_pred(pred_t, mode, note)
    raw = (gt_t.R, pred_rot)  # d_G is scored before canonicalization
    gt_t, pred_t = _canonical_inputs(gt_t, pred_t, cmap, (canonicalize_gt, canonicalize_pred), mode, pred_invalid, log)
    groups, blocks = _matching_groups(gt_t, pred_t, task, (gt_invalid, pred_invalid), note if as_published else None, log)
    scorer = dataclasses.replace(_Scorer.build(gt_t, pred_t, classes, raw), trace=as_published)
    names = TASKS if task == "both" else (task,)
    results: dict[str, TaskResult] = {name: _score_task(name, scorer, groups, siso, gt_info, ths, blocks) for name in names}
    for res in results.values():
        if prims is not None:
            _add_ar_g(res, scorer, prims, note if as_published else None)
        _warn_missing(res, gt_t, log)
    if published:
        log("--as-published (the authors' evaluation): " + "; ".join(published))
    return EvalResult(tasks=results, gt=gt_t, pred=pred_t, warnings=log.lines)


def _object_classes(gt: PoseTable, pred: PoseTable, cmap: ClassMap | None) -> dict[int, ObjectClass] | None:
    """The class of every object id in both tables (None without a class map)."""
    if cmap is None:
        return None
    classes = table_classes(gt, cmap, "ground truth:")
    classes.update(table_classes(pred, cmap, "prediction:"))
    return classes


def _id_range(ids: np.ndarray) -> str:
    return f"{int(ids.min())}..{int(ids.max())}" if len(ids) else "none"


def _canonical_inputs(gt: PoseTable, pred: PoseTable, cmap: ClassMap | None, which: tuple[bool, bool], mode: Mode,
                      pred_invalid: np.ndarray, log: _Log) -> tuple[PoseTable, PoseTable]:
    """The ground truth and the predictions, each canonicalized if asked (``which``)."""
    if cmap is not None and which[0]:
        gt = _canonicalized(gt, cmap, log)
    if cmap is not None and which[1]:
        if mode == "published" and pred_invalid.any():
            raise InputError("--canonicalize-pred needs rotations; --as-published scores the matrices as given: choose one")
        pred = _canonicalized(pred, cmap, log)
    return gt, pred


def _warn_missing(res: TaskResult, gt: PoseTable, log: _Log) -> None:
    if res.n_missing:
        first = int(res.gt_index[np.flatnonzero(res.pred_index < 0)[0]])
        log(
            f"{TASK_TITLES[res.task]}: {res.n_missing} of {len(res)} ground-truth instances have no prediction "
            f"(first {gt.where(first)}); scored 180 deg"
        )


def _pred_mode(task: str, siso: str, strict: bool, lenient: bool, as_published: bool, project: bool) -> Mode:
    """The options checked (:func:`_check_choices`); how predicted non-rotations are scored."""
    _check_choices(task, siso, strict, lenient)
    if as_published and siso != "first":
        raise InputError("--as-published scores SiSo by the authors' rule; --siso most-visible contradicts it: choose one")
    if as_published and (project or strict):
        raise InputError(f"--as-published and --{'project' if project else 'strict'} contradict each other: choose one")
    return "published" if as_published else "project" if project else "lenient" if lenient else "strict"


def _matching_groups(gt: PoseTable, pred: PoseTable, task: str, invalid: tuple[np.ndarray, np.ndarray], published: Any,
                     log: Any) -> tuple[Groups, tuple[np.ndarray, np.ndarray] | None]:
    """The key groups (:func:`~sarr_viz.metrics.group_keys`), the input warnings, and as published
    (``published``: where its notes go) the authors' SiSo rows; ``nan`` predictions then take no part."""
    groups = group_keys(gt.keys(), pred.keys())
    _warn_inputs(gt, pred, groups[1], invalid, log)
    if published is None:
        if task != "vivo":
            _warn_unsorted(pred, groups[1], log)
        return groups, None
    cand, gt_first, pred_first = _published_groups(gt, pred, groups, task, published)
    return (groups[0], np.where(cand, groups[1], -1), groups[2]), (gt_first, pred_first)


def _as_primitives(x: str | os.PathLike | GroupedPrimitives | None) -> GroupedPrimitives | None:
    if x is None or isinstance(x, GroupedPrimitives):
        return x
    return load_grouped_primitives(x)


def _warn_unsorted(pred: PoseTable, pred_group: np.ndarray, log: Any) -> None:
    n, first = _split_keys(pred, pred_group)
    if n:
        log(f"{n} (scene_id, im_id, obj_id) keys have non-contiguous prediction rows (an unsorted file; first {first}): "
            "SiSo scored the first row of each key in file order (--as-published: the authors' rule, the first row of "
            "each run, then the best match of those)")


def _published_groups(
    gt: PoseTable, pred: PoseTable, groups: Groups, task: str, note: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """As published: the ``(candidates, gt_first, pred_first)`` masks; notes the split keys."""
    cand = (groups[1] >= 0) & np.isfinite(pred.R).all(axis=(1, 2))
    n, first = _split_keys(pred, groups[1])
    if n and task != "vivo":
        note(f"SiSo by the authors' rule (the first row of each run of (im_id, obj_id), then the best match) on "
             f"{n} keys with non-contiguous rows (first {first})")
    gt_first = _first_of_runs(gt, np.ones(len(gt), bool))
    return cand, gt_first, _first_of_runs(pred, cand)
