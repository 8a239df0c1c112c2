"""The evaluation behind ``sarr-viz eval`` (:func:`evaluate`): rotations checked, instances and
predictions matched per key (SiSo: the first or most visible instance and the first prediction,
or the authors' runs; ViVo: minimum-cost assignment on the error scored), AR_G's distances;
the semantics are in :mod:`sarr_viz.evaluate`.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from typing import Any, Literal, Mapping, Sequence, Union

import numpy as np

from ..amgpd import GroupedPrimitives, amgpd_distance, load_grouped_primitives
from ..errors import InputError
from ..groups import group_trace_matrix, named_group
from ..io.bop import PoseTable, filter_targets
from ..mapping import (
    ClassMap,
    ObjectClass,
    canonicalize_table,
    check_rotations,
    has_valid_fold,
    table_classes,
)
from ..metrics import (
    MISSING_ERROR_DEG,
    THRESHOLDS_DEG,
    PairCost,
    assign_min_cost,
    best_per_group,
    group_keys,
    rotation_error_deg,
    trace_error_deg,
    visual_error_deg,
)
from .inputs import (
    _NOT_ROTATION_HINT,
    _PUBLISHED_HINT,
    TableLike,
    Targets,
    _as_class_map,
    _as_table,
    _Log,
    _targets_list,
    load_visibility,
)
from .result import TASK_TITLES, TASKS, EvalResult, SisoChoice, Task, TaskChoice, TaskResult

__all__ = ["evaluate"]

_TRIVIAL = named_group("C1")  # e is d_G of the trivial group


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
