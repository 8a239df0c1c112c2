"""``sarr-viz compare``: the representation comparison on rendered data, for kappa classes and any group.

Renders one dataset -- the T-LESS class glyphs (classes I-V, each in its own space: ``T``, class
V in ``T1``; small in-plane jitter so test poses are not training poses) and, for the group
presets, the shipped solids of rotation groups (``T`` tetrahedron, ``O`` cube, ``I``
icosahedron, ``D6`` hexagonal prism, ``Cinf`` cone, ``Dinf`` cylinder) at poses uniform on
SO(3) -- trains every representation under identical settings on it (same data,
preprocessing, network, optimiser, epochs and seeds), predicts the test split with each
``best.pt`` (the validation figure of ``best_metric`` picks it: validation, never test) and
scores SiSo AR_C (against the canonic ground truth, where a kappa exists) and AR_S, the median
``d_G`` and the accuracy at 5 and 15 deg (``d_G``, symmetry-invariant, every group) with
:func:`sarr_viz.evaluate.evaluate`, per group of objects.  It writes::

    OUT/compare.md      the tables (mean ± std over seeds)
    OUT/compare.json    {"rows": [{"representation", "form", "group", "ar_s", "median_dg", "acc5", "acc15",
                                   "ar_c" (or null), "seeds": [...]}, ...], "config": {...}}
    OUT/compare_recall.png   recall of d_G against the threshold, one panel per group (group presets)
    OUT/data/           the rendered dataset (train / val / test)
    OUT/gt_test.csv     the test split's canonic ground truth (BOP CSV; groups without a kappa: raw)
    OUT/runs/<rep>/seed<k>/   each run: checkpoints, logs, pred_test.csv, result.json

A representation that needs a kappa (SARR, the ``|C`` forms) trains on the objects whose class
has one (it has no rows for ``T`` and ``I``); the others train on every object.  One network
per representation and seed: a mix of groups, each sample with its own.

It is resumable: a finished run (``result.json`` with the same settings) is not trained again,
and an interrupted one resumes from its ``last.pt``.

Presets: ``cpu`` (the T-LESS classes, 64x64 depth, every representation, minutes each on two
CPU cores), ``paper`` (384x384, 40 epochs, batch 4, the paper's 11 with one shared output: a
GPU), ``groups-cpu`` (T-LESS classes and the six group solids, every representation, under 45
minutes on two cores) and ``groups-gpu`` (the same at 128x128 with more data and epochs: a
GPU).  ``cpu`` and the group presets give every representation one rotation output block per
class (``class_heads``, which harmonic has anyway); ``--train class_heads=false`` is the
paper's shared output.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from ..datasets import RenderConfig, parse_group_list, parse_objects, render_dataset
from ..errors import InputError
from ..evaluate import evaluate
from ..io.atomic import atomic_path, atomic_write_text
from ..io.bop import PoseTable, read_results, write_results
from ..io.bop_dataset import read_split
from ..io.jsonfile import read_json, write_json
from ..mapping import ClassMap, canonicalize_where_valid, has_valid_fold
from ..metrics import average_recall, recalls
from ..representations import Representation, every_representation, get_representation
from .config import TrainConfig, load_config
from .data import TrainData, cache_in_memory, dataset_len, subset_objects, train_data_from_config
from .loop import TrainingInterrupted, train
from .predict import predict

__all__ = ["ComparePreset", "PRESETS", "CompareResult", "compare", "format_markdown", "run_slug", "plot_recall"]

TLESS_GROUP = "tless"  # the row group of the T-LESS class glyphs
CURVE_DEG = tuple(float(t) for t in range(0, 91))  # thresholds of the stored recall curves


@dataclass
class ComparePreset:
    """The dataset to render and the training settings every representation shares.

    Attributes:
        classes: T-LESS classes rendered, one glyph object each (the row group ``tless``).
        groups: rotation groups rendered, one solid each, poses uniform on SO(3) (a row group each).
        space: rotation space of the classes (``auto``: each class's own, class V in ``T1``).
        n_train, n_val, n_test: images per object in each split.
        render_size: rendered image size (pixels); the network input is ``train["input_size"]``.
        inplane_deg: in-plane jitter about the optical axis (degrees).
        depth_noise_mm: depth noise std (mm).
        train: :class:`~sarr_viz.train.config.TrainConfig` keys shared by all runs.
        cache: keep the preprocessed data in memory (one preprocessing for all runs).
        representations: the default set of representations (labels); empty: the paper's 11.
    """

    classes: tuple[str, ...] = ("I", "II", "III", "IV", "V")
    groups: tuple[str, ...] = ()
    space: str = "auto"
    n_train: int = 800
    n_val: int = 60
    n_test: int = 200
    render_size: int = 96
    inplane_deg: float = 10.0
    depth_noise_mm: float = 0.0
    train: dict[str, Any] = field(default_factory=dict)
    cache: bool = True
    representations: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["classes"] = list(self.classes)
        d["groups"] = list(self.groups)
        d["representations"] = list(self.representations)
        return d


_GROUPS = ("T", "O", "I", "D6", "Cinf", "Dinf")
_EVERY = tuple(r.label for r in every_representation())

PRESETS: dict[str, ComparePreset] = {
    # Two CPU cores: ~2-3 minutes per representation, all 14 rows in under 45 minutes.  Every
    # representation gets one rotation output block per class (class_heads), as harmonic has
    # anyway, so that the table compares representations, not output structures; the paper's
    # shared output is `--train class_heads=false`.
    "cpu": ComparePreset(
        n_train=800, n_val=60, n_test=200, render_size=96, representations=_EVERY,
        # One torch thread: on a shared 2-core machine OpenMP's spinning worker threads
        # collapse under contention (measured 250 vs 107 samples/s with other jobs running).
        train=dict(input_size=64, epochs=16, batch_size=32, width=16, depth=1, stages=4, workers=0, threads=1,
                   class_heads=True),
    ),
    # The paper's settings (appendix C.2) on a GPU: 384 input, 40 epochs, batch 4.
    "paper": ComparePreset(
        n_train=2000, n_val=200, n_test=500, render_size=512, cache=False,
        train=dict(input_size=384, epochs=40, batch_size=4, width=64, depth=2, stages=4, workers=4),
    ),
    # Every representation on the T-LESS glyphs and the six group solids, < 45 min on 2 cores
    # (sized by measurement, see docs/train.md); best.pt by validation AR_S, which every group has.
    "groups-cpu": ComparePreset(
        groups=_GROUPS, n_train=500, n_val=40, n_test=100, render_size=96, representations=_EVERY,
        train=dict(input_size=64, epochs=7, batch_size=32, width=16, depth=1, stages=4, workers=0, threads=1,
                   best_metric="ar_s", class_heads=True),
    ),
    "groups-gpu": ComparePreset(
        groups=_GROUPS, n_train=3000, n_val=200, n_test=500, render_size=256, representations=_EVERY,
        train=dict(input_size=128, epochs=40, batch_size=64, width=32, depth=2, stages=4, workers=0, best_metric="ar_s",
                   class_heads=True),
    ),
}


# Config keys that do not change what a run computes (left out of the run signature).
_NOT_SETTINGS = ("out", "progress", "device", "seed", "representation", "dataset", "threads", "workers", "cache_data",
                 "tensorboard", "checkpoint_every", "objects")


def run_slug(label: str) -> str:
    """A folder name for a representation label: ``"trig|C"`` -> ``"trig_C"``."""
    return label.replace("|", "_").replace(" ", "_")


@dataclass
class CompareResult:
    """What :func:`compare` produced."""

    out: Path
    rows: list[dict[str, Any]]
    config: dict[str, Any]
    markdown: str


# --------------------------------------------------------------------------------------
# Data


def _objects(preset: ComparePreset) -> list[Any]:
    return parse_objects(list(preset.classes), groups=list(preset.groups))


def _row_groups(preset: ComparePreset) -> dict[str, list[int]]:
    """Row group -> object ids: ``tless`` for the class glyphs (ids 1..), then one per group."""
    out: dict[str, list[int]] = {}
    if preset.classes:
        out[TLESS_GROUP] = list(range(1, len(preset.classes) + 1))
    for k, spec in enumerate(parse_group_list(list(preset.groups))):
        out[spec.split(":", 1)[1]] = [len(preset.classes) + 1 + k]
    return out


def _render(out: Path, preset: ComparePreset, seed: int, progress: bool) -> Path:
    root = out / "data"
    base = RenderConfig(objects=_objects(preset), space=preset.space, n=preset.n_train, size=preset.render_size,
                        inplane_deg=preset.inplane_deg, depth_noise_mm=preset.depth_noise_mm, seed=seed, split="train")
    for split, n, s in (("train", preset.n_train, seed), ("val", preset.n_val, seed + 1), ("test", preset.n_test, seed + 2)):
        summary = render_dataset(root, dataclasses.replace(base, n=n, split=split, seed=s), progress=progress)
        if summary.rendered:
            print(f"sarr-viz compare: rendered {summary.rendered} {split} images ({summary.images_per_second:.0f}/s)", file=sys.stderr)
    return root


def _write_ground_truth(root: Path, path: Path, cmap: ClassMap) -> PoseTable:
    """The test split's ground truth, canonic where the class has a kappa with a valid fold
    (:func:`~sarr_viz.mapping.canonicalize_where_valid`; others raw, so ``d_G`` stays right)."""
    idx = read_split(root, "test")
    n = len(idx)
    R = canonicalize_where_valid(idx.R, cmap.lookup(idx.obj_id))
    write_results(path, PoseTable(scene_id=idx.scene_id, im_id=idx.im_id, obj_id=idx.obj_id, R=R, score=np.ones(n), t=idx.t))
    return read_results(path)


# --------------------------------------------------------------------------------------
# Tables


def _mean_std(values: Sequence[float | None]) -> tuple[float, float]:
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=np.float64)
    if v.size == 0:
        return math.nan, math.nan
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0


def _fmt(mean: float, std: float, n: int) -> str:
    if mean is None or not math.isfinite(mean):
        return "–"
    return f"{mean:.1f} ± {std:.1f}" if n > 1 else f"{mean:.1f}"


def _cell_label(r: Mapping[str, Any]) -> str:
    label = str(r["label"]).replace("|", "\\|")  # a bare | would split the Markdown cell
    return f"**{label}**" if r["representation"] in ("sarr", "harmonic") else label


def _tless_table(rows: Sequence[Mapping[str, Any]], class_names: Sequence[str], n: int) -> list[str]:
    head = ["Representation", "AR_C", "AR_S", "AR_C symmetric (II–V)"] + [f"AR_C {c}" for c in class_names]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join(["---"] + ["---:"] * (len(head) - 1)) + "|"]
    for r in rows:
        cells = [_cell_label(r), _fmt(r["ar_c"], r["ar_c_std"], n), _fmt(r["ar_s"], r["ar_s_std"], n),
                 _fmt(r["ar_c_symmetric"], r["ar_c_symmetric_std"], n)]
        for c in class_names:
            pc = r["per_class"].get(c, {})
            cells.append(_fmt(pc.get("ar_c", math.nan), pc.get("ar_c_std", 0.0), n))
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _group_table(rows: Sequence[Mapping[str, Any]], groups: Sequence[str], key: str, n: int) -> list[str]:
    """Representations down, groups across: ``key`` (mean ± std); ``–`` where a row does not exist."""
    labels = list(dict.fromkeys(str(r["label"]) for r in rows))
    cell = {(str(r["label"]), str(r["group"])): r for r in rows}
    lines = ["| Representation | " + " | ".join(groups) + " |", "|---|" + "---:|" * len(groups)]
    for label in labels:
        first = next(r for r in rows if r["label"] == label)
        cells = []
        for g in groups:
            r = cell.get((label, g))
            cells.append(_fmt(r[key], r[f"{key}_std"], n) if r is not None else "–")
        lines.append(f"| {_cell_label(first)} | " + " | ".join(cells) + " |")
    return lines


def _note(config: Mapping[str, Any], n: int) -> str:
    t = config.get("train", {})
    return (
        f"\nSiSo on the rendered test split ({config.get('n_test_instances', '?')} instances); AR_C against the canonic "
        f"ground truth, AR_S on d_G. Every row: the same data, network ({t.get('backbone', 'resnet')} width "
        f"{t.get('width')}, depth {t.get('depth')}), {t.get('input_size')}x{t.get('input_size')} {t.get('modality', 'depth')}, "
        f"{t.get('epochs')} epochs, batch {t.get('batch_size')}, scope {t.get('scope', 'dataset')}, "
        f"{'one rotation output block per class' if t.get('class_heads') else 'one shared rotation output (harmonic: one block per class)'}, "
        f"best.pt by validation "
        f"{str(t.get('best_metric', 'ar_c')).upper()}; "
        + (f"mean ± std over {n} seeds." if n > 1 else "one seed.")
        + "\n"
    )


def format_markdown(rows: Sequence[Mapping[str, Any]], config: Mapping[str, Any]) -> str:
    """The comparison as Markdown.

    One row group (the ``cpu`` preset): the paper's table (AR_C, AR_S, AR_C of the symmetric
    classes, per class).  Several (the group presets): AR_S, median ``d_G`` and accuracy at 15 deg
    per group, then the T-LESS table.
    """
    n = max((len(r["seeds"]) for r in rows), default=1)
    groups = list(dict.fromkeys(str(r["group"]) for r in rows))
    class_names = list(config.get("classes", []))
    tless = [r for r in rows if r["group"] == TLESS_GROUP]
    if groups == [TLESS_GROUP]:
        return "\n".join(_tless_table(tless, class_names, n)) + "\n" + _note(config, n)
    parts = ["AR_S per group (d_G; higher is better):", ""] + _group_table(rows, groups, "ar_s", n)
    parts += ["", "Median d_G per group (degrees; lower is better):", ""] + _group_table(rows, groups, "median_dg", n)
    parts += ["", "Accuracy at 15 deg (% of instances with d_G < 15 deg):", ""] + _group_table(rows, groups, "acc15", n)
    if tless:
        parts += ["", "T-LESS classes (AR_C where a kappa exists; harmonic and |min canonicalized for it):", ""]
        parts += _tless_table(tless, class_names, n)
    return "\n".join(parts) + "\n" + _note(config, n)


def plot_recall(rows: Sequence[Mapping[str, Any]], path: str | os.PathLike, title: str = "") -> Path:
    """Recall of ``d_G`` against the threshold, one panel per group, one line per representation
    (the mean over seeds of each run's curve); written atomically as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt


    groups = list(dict.fromkeys(str(r["group"]) for r in rows))
    cols = min(4, len(groups))
    nrows = math.ceil(len(groups) / cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(4.2 * cols, 3.4 * nrows), squeeze=False, sharey=True)
    labels = list(dict.fromkeys(str(r["label"]) for r in rows))
    colors = plt.get_cmap("tab20")(np.linspace(0, 1, 20))[: len(labels)] if len(labels) > 10 else [f"C{i}" for i in range(len(labels))]
    for ax, g in zip(axes.flat, groups):
        for r in (r for r in rows if r["group"] == g):
            curve = np.nanmean(np.asarray([s["curve"] for s in r["seeds"]], dtype=np.float64), axis=0)
            style = "-" if r["representation"] in ("harmonic", "sarr") or r["form"] == "min" else ":"
            color = "black" if r["representation"] == "harmonic" else colors[labels.index(str(r["label"]))]
            ax.plot(CURVE_DEG, curve, style, color=color, lw=2.4 if r["representation"] == "harmonic" else 1.3, label=r["label"])
        ax.set_title(g)
        ax.set_xlim(0, CURVE_DEG[-1])
        ax.set_xlabel("threshold on d_G (deg)")
        ax.grid(alpha=0.3)
    for ax in axes[:, 0]:
        ax.set_ylabel("recall (%)")
    for ax in list(axes.flat)[len(groups):]:
        ax.axis("off")
    best = max(axes.flat[: len(groups)], key=lambda a: len(a.get_legend_handles_labels()[1]))
    handles, names = best.get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=min(7, len(names)), fontsize=8, frameon=False)
    if title:
        fig.suptitle(title)
    fig.tight_layout(rect=(0, 0.08, 1, 0.97))
    p = Path(path)
    with atomic_path(p) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return p


# --------------------------------------------------------------------------------------
# Runs


def _preset(preset: str | ComparePreset) -> tuple[str, ComparePreset]:
    if not isinstance(preset, str):
        return "custom", preset
    if preset not in PRESETS:
        raise InputError(f"unknown preset {preset!r}; choose {', '.join(PRESETS)}")
    return preset, PRESETS[preset]


def _representations(labels: Sequence[str] | None, preset: ComparePreset) -> list[Representation]:
    """The representations asked for (default: the preset's, else the paper's 11), once each, in order."""
    chosen = labels or preset.representations or [r.label for r in every_representation()[:11]]
    reps = [get_representation(r) for r in chosen]
    order = {r: i for i, r in enumerate(every_representation())}
    return sorted(dict.fromkeys(reps), key=lambda r: order.get(r, 99))


# Training keys added after runs were made: left out of the signature at their default, so
# that those runs are still reused.
_LATER_KEYS = {"class_heads": False}


def _signature(config: Mapping[str, Any]) -> str:
    """What a finished run's ``result.json`` must match to be reused."""
    keys = ("preset", "classes", "groups", "space", "n_train", "n_val", "n_test", "render_size", "inplane_deg",
            "depth_noise_mm", "train")
    sig = {k: config.get(k) for k in keys}
    sig["train"] = {k: v for k, v in (sig["train"] or {}).items() if not (k in _LATER_KEYS and v == _LATER_KEYS[k])}
    return json.dumps(sig, sort_keys=True, default=str)


def _run_signature(signature: str, rep: Representation) -> str:
    """One representation's run signature: the comparison's, plus the module settings that
    change its numbers (harmonic's C1 columns), so a run made with others is not reused."""
    return f"{signature} {json.dumps(rep.settings, sort_keys=True)}" if rep.settings else signature


@dataclass
class _Session:
    """What every run of one comparison shares."""

    out: Path
    root: Path
    base: TrainConfig
    data: TrainData
    signature: str
    device: str
    groups: dict[str, list[int]]
    cmap: ClassMap
    gt: PoseTable
    done: int = 0
    trained: int = 0
    total: int = 0
    t0: float = field(default_factory=time.perf_counter)

    def objects_for(self, rep: Representation) -> list[int]:
        """The objects ``rep`` trains on: every one, or (SARR, ``|C``) those whose class has a kappa."""
        return [o for o, c in sorted(self.data.object_class.items()) if c.kappa is not None or not rep.needs_kappa]

    def progress(self, trained: bool = True) -> str:
        """``[k/N, minutes so far, minutes left]``: the time left from the runs trained now (reused ones cost nothing)."""
        self.done += 1
        self.trained += int(trained)
        el = time.perf_counter() - self.t0
        left = f", about {el / self.trained * (self.total - self.done) / 60:.0f} min left" if self.trained else ""
        return f"[{self.done}/{self.total}, {el / 60:.1f} min{left}]"


def _score_group(s: _Session, pred: PoseTable, ids: Sequence[int]) -> dict[str, Any]:
    """SiSo figures of one row group: AR_C (nan without a kappa), AR_S, median d_G, accuracy, curve."""
    gt = s.gt.subset(np.flatnonzero(np.isin(s.gt.obj_id, ids)))
    pr = pred.subset(np.flatnonzero(np.isin(pred.obj_id, ids)))
    siso = evaluate(gt, pr, s.cmap, task="siso")["siso"]
    assert siso.visual_error_deg is not None
    # AR_C needs a canonic ground truth: none where a class has no kappa or an invalid fold (O's 4,4,4).
    canonic = all(has_valid_fold(s.cmap(o)) for o in ids)
    rec: dict[str, Any] = {"ar_c": float(siso.ar_c) if canonic else None, "ar_s": float(siso.ar_s or 0.0), "median_dg": siso.median_dg,
                           "acc5": siso.accuracy(5.0), "acc15": siso.accuracy(15.0), "n": len(siso),
                           "curve": (100.0 * recalls(siso.visual_error_deg, CURVE_DEG)).tolist()}
    per_class = siso.per_class()
    rec["per_class"] = {name.split(":")[-1]: {"ar_c": d["ar_c"] if canonic else None, "ar_s": d["ar_s"], "n": d["n"]}
                        for name, d in per_class.items()}
    # The symmetric classes: every class but kappa 1,1,1 (where all forms coincide with trig).
    symmetric = [name for name, kappa in siso.class_kappa.items() if kappa not in ("1,1,1", "none")]
    mask = np.isin(siso.class_name, symmetric) if siso.class_name is not None else np.zeros(len(siso), bool)
    rec["ar_c_symmetric"] = average_recall(siso.error_deg[mask]) if mask.any() else math.nan
    rec["ar_s_symmetric"] = average_recall(siso.visual_error_deg[mask]) if mask.any() else math.nan
    return rec


def _evaluate(s: _Session, pred_csv: Path, objects: Sequence[int]) -> dict[str, Any]:
    """Figures per row group the run trained on; the first group's also at the top level."""
    pred = read_results(pred_csv)
    groups = {g: _score_group(s, pred, ids) for g, ids in s.groups.items() if set(ids) <= set(objects)}
    first = groups[next(iter(groups))]
    top = {k: v for k, v in first.items() if k != "curve"}
    top["ar_c"] = math.nan if top["ar_c"] is None else top["ar_c"]
    return {**top, "groups": groups}


def _run_one(s: _Session, rep: Representation, seed: int) -> dict[str, Any]:
    """Train, predict and score one representation with one seed (or reuse its ``result.json``)."""
    run_dir = s.out / "runs" / run_slug(rep.label) / f"seed{seed}"
    res_path = run_dir / "result.json"
    signature = _run_signature(s.signature, rep)
    if res_path.is_file():
        prev = read_json(res_path)
        if prev.get("signature") == signature:
            # Scored again from the kept predictions: a fix in the metrics applies without training again.
            pred_csv = run_dir / "pred_test.csv"
            rec = {**prev, **_evaluate(s, pred_csv, prev["objects"])} if pred_csv.is_file() else prev
            if rec != prev:
                write_json(res_path, rec)
            print(f"sarr-viz compare: {rep.label} seed {seed}: done before (AR_S {rec['ar_s']:.1f}) {s.progress(trained=False)}", file=sys.stderr)
            return rec
        raise InputError(f"{res_path}: made with other settings; use another --out (or delete {run_dir})")
    objects = s.objects_for(rep)
    data = s.data if len(objects) == len(s.data.object_class) else subset_objects(s.data, objects)
    cfg = s.base.replace(representation=rep.label, seed=seed, out=str(run_dir),
                         objects=objects if len(objects) < len(s.data.object_class) else ())
    t0 = time.perf_counter()
    try:
        train(cfg, data, resume=(run_dir / "last.pt").is_file())
    except TrainingInterrupted as exc:
        raise TrainingInterrupted(
            f"stopped during {rep.label} seed {seed}; finished runs are kept and this one resumes from its "
            f"last.pt: run the same compare command again", exc.exit_code) from None
    t_train = time.perf_counter() - t0
    pred_csv = run_dir / "pred_test.csv"
    predict(run_dir / "best.pt", dataset=str(s.root), split="test", out=pred_csv, batch_size=128, device=s.device,
            progress=False, threads=s.base.threads)
    scores = _evaluate(s, pred_csv, objects)
    rec = {"representation": rep.name, "form": rep.form, "label": rep.label, "seed": seed, **scores,
           "objects": objects, "train_seconds": t_train, "signature": signature}
    run_dir.mkdir(parents=True, exist_ok=True)
    write_json(res_path, rec)
    figs = ", ".join(f"{g} {v['ar_s']:.1f}" for g, v in scores["groups"].items())
    print(f"sarr-viz compare: {rep.label} seed {seed}: AR_C {scores['ar_c']:.1f}, AR_S {figs} "
          f"(trained in {t_train:.0f} s) {s.progress()}", file=sys.stderr)
    return rec


_ROW_KEYS = ("ar_c", "ar_s", "median_dg", "acc5", "acc15", "ar_c_symmetric", "ar_s_symmetric")


def _rows(rep: Representation, recs: Sequence[Mapping[str, Any]], classes: Sequence[str]) -> list[dict[str, Any]]:
    """The table rows of one representation: one per row group it ran on, mean and std over the seeds."""
    out = []
    for g in recs[0]["groups"]:
        per_seed = [r["groups"][g] for r in recs]
        row: dict[str, Any] = {"representation": rep.name, "form": rep.form, "label": rep.label, "group": g}
        for key in _ROW_KEYS:
            row[key], row[f"{key}_std"] = _mean_std([r.get(key) for r in per_seed])
        row["per_class"] = {}
        for c in classes if g == TLESS_GROUP else ():
            m, sd = _mean_std([r["per_class"].get(c, {}).get("ar_c", math.nan) for r in per_seed])
            ms, ss = _mean_std([r["per_class"].get(c, {}).get("ar_s", math.nan) for r in per_seed])
            row["per_class"][c] = {"ar_c": m, "ar_c_std": sd, "ar_s": ms, "ar_s_std": ss}
        row["seeds"] = [{"seed": r["seed"], "ar_c": pg["ar_c"], "ar_s": pg["ar_s"], "median_dg": pg["median_dg"],
                         "acc5": pg["acc5"], "acc15": pg["acc15"], "curve": pg["curve"], "train_seconds": r["train_seconds"]}
                        for r, pg in zip(recs, per_seed)]
        out.append(row)
    return out


def _check_args(preset: ComparePreset, seeds: int, scope: str) -> None:
    if seeds < 1:
        raise InputError(f"seeds must be >= 1, got {seeds}")
    if scope not in ("dataset", "dataset*"):
        raise InputError(f"compare trains one network per representation: scope must be dataset or dataset*, got {scope!r}")
    if not preset.classes and not preset.groups:
        raise InputError("the preset renders nothing: give classes or groups")
    _objects(preset)  # unknown classes or groups, before anything is rendered


def _session(out: Path, preset: ComparePreset, base: TrainConfig, config: dict[str, Any], device: str,
             progress: bool, render_seed: int, rendered: bool = False) -> _Session:
    """Render (or reuse) the dataset, preprocess it once, write the test ground truth
    (``rendered``: a worker process's, where the parent did both and only reading is safe)."""
    root = out / "data" if rendered else _render(out, preset, render_seed, progress)
    data = train_data_from_config(base)
    if preset.cache:
        data = cache_in_memory(data, progress=progress)
    cmap = ClassMap.from_args(classes_file=root / "classes.json")
    gt = read_results(out / "gt_test.csv") if rendered else _write_ground_truth(root, out / "gt_test.csv", cmap)
    config.update({"dataset": str(root), "n_train_instances": dataset_len(data.train),
                   "n_val_instances": dataset_len(data.val) if data.val is not None else 0, "n_test_instances": len(gt)})
    return _Session(out, root, base, data, _signature(config), device, _row_groups(preset), cmap, gt)


def _base_config(out: Path, preset: ComparePreset, train_overrides: Mapping[str, Any] | None, scope: str, device: str,
                 progress: bool) -> TrainConfig:
    """The training config every run shares: the preset's keys < ``train_overrides``, validated
    (unknown keys, bad values) before anything is rendered."""
    train_keys = {**preset.train, **dict(train_overrides or {}), "scope": scope, "device": device, "progress": progress}
    return load_config(overrides={**train_keys, "dataset": str(out / "data"), "val_split": "val", "out": str(out / "runs"),
                                  "classes": ",".join(preset.classes) if not preset.groups else ""})


def compare(
    out: str | os.PathLike,
    preset: str | ComparePreset = "cpu",
    seeds: int = 1,
    representations: Sequence[str] | None = None,
    scope: str = "dataset",
    device: str = "auto",
    train_overrides: Mapping[str, Any] | None = None,
    progress: bool = True,
    render_seed: int = 0,
    jobs: int = 1,
    _worker: bool = False,
) -> CompareResult:
    """Train, predict and score every representation; write ``compare.md`` and ``compare.json``.

    Args:
        out: output folder (created; reused to resume).
        preset: ``"cpu"``, ``"paper"``, ``"groups-cpu"``, ``"groups-gpu"`` or a :class:`ComparePreset`.
        seeds: training seeds per representation (0..seeds-1); rows report mean ± std.
        representations: labels such as ``["sarr", "trig|C", "harmonic", "6d|min"]`` (default:
            the preset's; all 14 for ``cpu`` and the group presets, the paper's 11 for ``paper``).
        scope: ``"dataset"`` (one network for all objects, default) or ``"dataset*"``.
        device: ``"auto"``, ``"cpu"`` or ``"cuda"``.
        train_overrides: extra :class:`~sarr_viz.train.config.TrainConfig` keys for every run.
        progress: progress bars.
        render_seed: seed of the rendered dataset.
        jobs: representations trained at once, each in its own process (every run's numbers are
            the same as with ``jobs=1``: each process trains one representation's seeds in
            order). Each process uses the preset's ``threads`` torch threads (``cpu``: one, so
            ``jobs=2`` on two cores).

    Returns:
        :class:`CompareResult` (rows: representation x row group, representations in order:
        default forms, canonic forms, SARR, ``matrix|min``, ``6d|min``, harmonic).

    Raises:
        InputError: unknown preset, representation, class, group or config key (before anything runs).
    """
    preset_arg = preset
    preset_name, preset = _preset(preset)
    _check_args(preset, seeds, scope)
    if jobs < 1:
        raise InputError(f"jobs must be >= 1, got {jobs}")
    reps = _representations(representations, preset)
    out = Path(out)
    base = _base_config(out, preset, train_overrides, scope, device, progress)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    config = {"preset": preset_name, **preset.to_dict(),
              "train": {k: v for k, v in base.to_dict().items() if k not in _NOT_SETTINGS},
              "seeds": list(range(seeds)), "representations": [r.label for r in reps]}
    session = _session(out, preset, base, config, device, progress, render_seed, rendered=_worker)
    session.total = len(reps) * seeds
    if jobs > 1:
        _train_in_processes(session, reps, seeds, jobs, dict(out=out, preset=preset_arg, seeds=seeds, scope=scope,
                                                           device=device, train_overrides=train_overrides,
                                                           render_seed=render_seed))
    results = _by_seed(session, reps, seeds)
    rows = [row for rep in reps for row in _rows(rep, results[rep.label], preset.classes)]
    config["seconds"] = time.perf_counter() - t_start  # this invocation (finished runs are reused)
    config["train_seconds_total"] = sum(r["train_seconds"] for recs in results.values() for r in recs)
    md = format_markdown(rows, config)
    if _worker:  # a process of jobs > 1: the parent writes the tables of every representation
        return CompareResult(out, rows, config, md)
    write_json(out / "compare.json", {"rows": rows, "config": config})
    atomic_write_text(out / "compare.md", md)
    if len({r["group"] for r in rows}) > 1:
        plot_recall(rows, out / "compare_recall.png", title=f"sarr-viz compare --preset {preset_name}: recall of d_G")
    return CompareResult(out, rows, config, md)


def _by_seed(session: _Session, reps: Sequence[Representation], seeds: int) -> dict[str, list[dict[str, Any]]]:
    """Every representation for seed 0, then for seed 1, ... (a first full table comes soonest)."""
    results: dict[str, list[dict[str, Any]]] = {r.label: [] for r in reps}
    for seed in range(seeds):
        for rep in reps:
            results[rep.label].append(_run_one(session, rep, seed))
    return results


def _unfinished(session: _Session, reps: Sequence[Representation], seeds: int) -> list[Representation]:
    """The representations with a seed whose ``result.json`` is not there yet."""
    return [r for r in reps
            if any(not (session.out / "runs" / run_slug(r.label) / f"seed{k}" / "result.json").is_file() for k in range(seeds))]


def _train_one_representation(kwargs: dict[str, Any], label: str) -> None:
    """A worker process: every seed of one representation (no tables; the parent writes them)."""
    compare(**kwargs, representations=[label], progress=False, jobs=1, _worker=True)


def _train_in_processes(session: _Session, reps: Sequence[Representation], seeds: int, jobs: int,
                        kwargs: dict[str, Any]) -> None:
    """Train the unfinished representations ``jobs`` at a time, each in a fresh (spawned) process;
    the parent then finds every run finished and only scores and tabulates."""
    todo = _unfinished(session, reps, seeds)
    if len(todo) < 2:
        return  # nothing to share out: the parent trains it itself
    import concurrent.futures
    import multiprocessing

    print(f"sarr-viz compare: training {len(todo)} representations, {min(jobs, len(todo))} at a time", file=sys.stderr)
    ctx = multiprocessing.get_context("spawn")  # a fork would inherit torch's thread pools
    with concurrent.futures.ProcessPoolExecutor(max_workers=min(jobs, len(todo)), mp_context=ctx) as pool:
        futures = [pool.submit(_train_one_representation, kwargs, r.label) for r in todo]
        for f in concurrent.futures.as_completed(futures):
            f.result()  # the first failure stops the comparison with its own error
