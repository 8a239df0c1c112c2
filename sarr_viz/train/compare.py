"""``sarr-viz compare``: the paper's representation comparison (Tables 4 and 7) on rendered data.

Renders one dataset of the T-LESS class glyphs (classes I-V, each in its own space: ``T``,
class V in ``T1``; small in-plane jitter so test poses are not training poses), trains
every representation -- five default forms, five canonic ``|C`` forms and SARR -- under
identical settings on it (same data, preprocessing, network, optimiser, epochs and seeds),
predicts the test split with each ``best.pt`` (highest validation AR_C), scores SiSo AR_C
(against the canonic ground truth) and AR_S (``d_G``, symmetry-invariant) with
:func:`sarr_viz.evaluate.evaluate`, and writes::

    OUT/compare.md      the table (mean ± std over seeds), per class too
    OUT/compare.json    {"rows": [{"representation", "form", "ar_c", "ar_s", "seeds": [...]}, ...],
                         "config": {...}}
    OUT/data/           the rendered dataset (train / val / test)
    OUT/gt_test.csv     the test split's canonic ground truth (BOP CSV)
    OUT/runs/<rep>/seed<k>/   each run: checkpoints, logs, pred_test.csv, result.json

It is resumable: a finished run (``result.json`` with the same settings) is not trained
again, and an interrupted one resumes from its ``last.pt``.

Presets: ``cpu`` (64x64 depth, 5 x 800 training images, minutes per representation on two
CPU cores) and ``paper`` (384x384, 40 epochs, batch 4, a wider network: for a GPU).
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

from ..datasets import RenderConfig, parse_objects, render_dataset
from ..errors import InputError
from ..evaluate import evaluate
from ..io.atomic import atomic_write_text
from ..io.jsonfile import read_json, write_json
from ..mapping import ClassMap
from ..metrics import average_recall
from ..representations import Representation, all_representations, get_representation
from .config import TrainConfig, load_config
from .data import TrainData, cache_in_memory, dataset_len, train_data_from_config
from .loop import TrainingInterrupted, train
from .predict import predict

__all__ = ["ComparePreset", "PRESETS", "CompareResult", "compare", "format_markdown", "run_slug"]


@dataclass
class ComparePreset:
    """The dataset to render and the training settings every representation shares.

    Attributes:
        classes: T-LESS classes rendered, one glyph object each.
        space: rotation space (``auto``: each class's own, class V in ``T1``).
        n_train, n_val, n_test: images per object in each split.
        render_size: rendered image size (pixels); the network input is ``train["input_size"]``.
        inplane_deg: in-plane jitter about the optical axis (degrees).
        depth_noise_mm: depth noise std (mm).
        train: :class:`~sarr_viz.train.config.TrainConfig` keys shared by all runs.
        cache: keep the preprocessed data in memory (one preprocessing for all runs).
    """

    classes: tuple[str, ...] = ("I", "II", "III", "IV", "V")
    space: str = "auto"
    n_train: int = 800
    n_val: int = 60
    n_test: int = 200
    render_size: int = 96
    inplane_deg: float = 10.0
    depth_noise_mm: float = 0.0
    train: dict[str, Any] = field(default_factory=dict)
    cache: bool = True

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["classes"] = list(self.classes)
        return d


PRESETS: dict[str, ComparePreset] = {
    # Two CPU cores: ~2-3 minutes per representation, the 11-row table in about half an hour.
    "cpu": ComparePreset(
        n_train=800, n_val=60, n_test=200, render_size=96,
        # One torch thread: on a shared 2-core machine OpenMP's spinning worker threads
        # collapse under contention (measured 250 vs 107 samples/s with other jobs running).
        train=dict(input_size=64, epochs=16, batch_size=32, width=16, depth=1, stages=4, workers=0, threads=1),
    ),
    # The paper's settings (appendix C.2) on a GPU: 384 input, 40 epochs, batch 4.
    "paper": ComparePreset(
        n_train=2000, n_val=200, n_test=500, render_size=512, cache=False,
        train=dict(input_size=384, epochs=40, batch_size=4, width=64, depth=2, stages=4, workers=4),
    ),
}


# Config keys that do not change what a run computes (left out of the run signature).
_NOT_SETTINGS = ("out", "progress", "device", "seed", "representation", "dataset", "threads", "workers", "cache_data",
                 "tensorboard", "checkpoint_every")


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


def _render(out: Path, preset: ComparePreset, seed: int, progress: bool) -> Path:
    root = out / "data"
    base = RenderConfig(objects=parse_objects(list(preset.classes)), space=preset.space, n=preset.n_train,
                        size=preset.render_size, inplane_deg=preset.inplane_deg, depth_noise_mm=preset.depth_noise_mm,
                        seed=seed, split="train")
    for split, n, s in (("train", preset.n_train, seed), ("val", preset.n_val, seed + 1), ("test", preset.n_test, seed + 2)):
        summary = render_dataset(root, dataclasses.replace(base, n=n, split=split, seed=s), progress=progress)
        if summary.rendered:
            print(f"sarr-viz compare: rendered {summary.rendered} {split} images ({summary.images_per_second:.0f}/s)", file=sys.stderr)
    return root


def _mean_std(values: Sequence[float]) -> tuple[float, float]:
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=np.float64)
    if v.size == 0:
        return math.nan, math.nan
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0


def _fmt(mean: float, std: float, n: int) -> str:
    if not math.isfinite(mean):
        return "–"
    return f"{mean:.1f} ± {std:.1f}" if n > 1 else f"{mean:.1f}"


def format_markdown(rows: Sequence[Mapping[str, Any]], config: Mapping[str, Any]) -> str:
    """The comparison table as Markdown (AR_C, AR_S, AR_C of the symmetric classes, per class)."""
    class_names = list(config.get("classes", []))
    n = max((len(r["seeds"]) for r in rows), default=1)
    head = ["Representation", "AR_C", "AR_S", "AR_C symmetric (II–V)"] + [f"AR_C {c}" for c in class_names]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join(["---"] + ["---:"] * (len(head) - 1)) + "|"]
    for r in rows:
        label = r["label"].replace("|", "\\|")  # a bare | would split the Markdown cell
        cells = [
            f"**{label}**" if r["representation"] == "sarr" else label,
            _fmt(r["ar_c"], r["ar_c_std"], n),
            _fmt(r["ar_s"], r["ar_s_std"], n),
            _fmt(r["ar_c_symmetric"], r["ar_c_symmetric_std"], n),
        ]
        for c in class_names:
            pc = r["per_class"].get(c, {})
            cells.append(_fmt(pc.get("ar_c", math.nan), pc.get("ar_c_std", 0.0), n))
        lines.append("| " + " | ".join(cells) + " |")
    t = config.get("train", {})
    note = (
        f"\nSiSo on the rendered test split ({config.get('n_test_instances', '?')} instances, classes "
        f"{', '.join(class_names)}); AR_C against the canonic ground truth, AR_S on d_G. Every row: the same data, "
        f"network ({t.get('backbone', 'resnet')} width {t.get('width')}, depth {t.get('depth')}), {t.get('input_size')}x"
        f"{t.get('input_size')} {t.get('modality', 'depth')}, {t.get('epochs')} epochs, batch {t.get('batch_size')}, "
        f"scope {t.get('scope', 'dataset')}; "
        + (f"mean ± std over {n} seeds." if n > 1 else "one seed.")
        + "\n"
    )
    return "\n".join(lines) + "\n" + note


def _evaluate(gt_csv: Path, pred_csv: Path, classes_json: Path) -> dict[str, Any]:
    res = evaluate(gt_csv, pred_csv, ClassMap.from_args(classes_file=classes_json), task="siso")
    siso = res["siso"]
    per_class = {name.split(":")[-1]: {"ar_c": d["ar_c"], "ar_s": d["ar_s"], "n": d["n"]} for name, d in siso.per_class().items()}
    # The symmetric classes: every class but kappa 1,1,1 (where all forms coincide with trig).
    symmetric = [name for name, kappa in siso.class_kappa.items() if kappa != "1,1,1"]
    mask = np.isin(siso.class_name, symmetric) if siso.class_name is not None else np.zeros(len(siso), bool)

    return {
        "ar_c": float(siso.ar_c),
        "ar_s": float(siso.ar_s) if siso.ar_s is not None else math.nan,
        "ar_c_symmetric": average_recall(siso.error_deg[mask]) if mask.any() else math.nan,
        "ar_s_symmetric": average_recall(siso.visual_error_deg[mask]) if mask.any() and siso.visual_error_deg is not None else math.nan,
        "per_class": per_class,
        "n": len(siso),
    }


def _preset(preset: str | ComparePreset) -> tuple[str, ComparePreset]:
    if not isinstance(preset, str):
        return "custom", preset
    if preset not in PRESETS:
        raise InputError(f"unknown preset {preset!r}; choose {', '.join(PRESETS)}")
    return preset, PRESETS[preset]


def _representations(labels: Sequence[str] | None) -> list[Representation]:
    """The representations asked for (default all), once each, in the paper's order."""
    reps = [get_representation(r) for r in labels] if labels else all_representations()
    order = {r: i for i, r in enumerate(all_representations())}
    return sorted(dict.fromkeys(reps), key=lambda r: order.get(r, 99))


def _signature(config: Mapping[str, Any]) -> str:
    """What a finished run's ``result.json`` must match to be reused."""
    keys = ("preset", "classes", "space", "n_train", "n_val", "n_test", "render_size", "inplane_deg", "depth_noise_mm", "train")
    return json.dumps({k: config[k] for k in keys}, sort_keys=True, default=str)


@dataclass
class _Session:
    """What every run of one comparison shares."""

    out: Path
    root: Path
    base: TrainConfig
    data: TrainData
    signature: str
    device: str

    @property
    def gt_csv(self) -> Path:
        return self.out / "gt_test.csv"


def _run_one(s: _Session, rep: Representation, seed: int) -> dict[str, Any]:
    """Train, predict and score one representation with one seed (or reuse its ``result.json``)."""
    run_dir = s.out / "runs" / run_slug(rep.label) / f"seed{seed}"
    res_path = run_dir / "result.json"
    if res_path.is_file():
        prev = read_json(res_path)
        if prev.get("signature") == s.signature:
            print(f"sarr-viz compare: {rep.label} seed {seed}: done before (AR_C {prev['ar_c']:.1f})", file=sys.stderr)
            return prev
        raise InputError(f"{res_path}: made with other settings; use another --out (or delete {run_dir})")
    cfg = s.base.replace(representation=rep.label, seed=seed, out=str(run_dir))
    t0 = time.perf_counter()
    try:
        train(cfg, s.data, resume=(run_dir / "last.pt").is_file())
    except TrainingInterrupted as exc:
        raise TrainingInterrupted(
            f"stopped during {rep.label} seed {seed}; finished runs are kept and this one resumes from its "
            f"last.pt: run the same compare command again", exc.exit_code) from None
    t_train = time.perf_counter() - t0
    pred_csv = run_dir / "pred_test.csv"
    predict(run_dir / "best.pt", dataset=str(s.root), split="test", out=pred_csv,
            gt_out=s.gt_csv if not s.gt_csv.is_file() else None, batch_size=128, device=s.device, progress=False,
            threads=s.base.threads)
    scores = _evaluate(s.gt_csv, pred_csv, s.root / "classes.json")
    rec = {"representation": rep.name, "form": rep.form, "label": rep.label, "seed": seed, **scores,
           "train_seconds": t_train, "signature": s.signature}
    run_dir.mkdir(parents=True, exist_ok=True)
    write_json(res_path, rec)
    print(f"sarr-viz compare: {rep.label} seed {seed}: AR_C {scores['ar_c']:.1f}, AR_S {scores['ar_s']:.1f} "
          f"(trained in {t_train:.0f} s)", file=sys.stderr)
    return rec


def _row(rep: Representation, recs: Sequence[Mapping[str, Any]], classes: Sequence[str]) -> dict[str, Any]:
    """One table row: mean and std over the seeds, overall and per class."""
    row: dict[str, Any] = {"representation": rep.name, "form": rep.form, "label": rep.label}
    for key in ("ar_c", "ar_s", "ar_c_symmetric", "ar_s_symmetric"):
        row[key], row[f"{key}_std"] = _mean_std([r[key] for r in recs])
    row["per_class"] = {}
    for c in classes:
        m, sd = _mean_std([r["per_class"].get(c, {}).get("ar_c", math.nan) for r in recs])
        ms, ss = _mean_std([r["per_class"].get(c, {}).get("ar_s", math.nan) for r in recs])
        row["per_class"][c] = {"ar_c": m, "ar_c_std": sd, "ar_s": ms, "ar_s_std": ss}
    row["seeds"] = [{"seed": r["seed"], "ar_c": r["ar_c"], "ar_s": r["ar_s"], "train_seconds": r["train_seconds"]} for r in recs]
    return row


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
) -> CompareResult:
    """Train, predict and score every representation; write ``compare.md`` and ``compare.json``.

    Args:
        out: output folder (created; reused to resume).
        preset: ``"cpu"``, ``"paper"`` or a :class:`ComparePreset`.
        seeds: training seeds per representation (0..seeds-1); rows report mean ± std.
        representations: labels such as ``["sarr", "trig|C", "trig"]`` (default: all 11).
        scope: ``"dataset"`` (one network for all classes, default) or ``"dataset*"``.
        device: ``"auto"``, ``"cpu"`` or ``"cuda"``.
        train_overrides: extra :class:`~sarr_viz.train.config.TrainConfig` keys for every run.
        progress: progress bars.
        render_seed: seed of the rendered dataset.

    Returns:
        :class:`CompareResult` (rows in the paper's order: default forms, canonic forms, SARR).

    Raises:
        InputError: unknown preset, representation or config key (before anything runs).
    """
    preset_name, preset = _preset(preset)
    if seeds < 1:
        raise InputError(f"seeds must be >= 1, got {seeds}")
    if scope not in ("dataset", "dataset*"):
        raise InputError(f"compare trains one network per representation: scope must be dataset or dataset*, got {scope!r}")
    reps = _representations(representations)
    out = Path(out)
    train_keys = {**preset.train, **dict(train_overrides or {}), "scope": scope, "device": device, "progress": progress}
    # Validate the shared settings (unknown keys, bad values) before rendering anything.
    base = load_config(overrides={**train_keys, "dataset": str(out / "data"), "classes": ",".join(preset.classes),
                                  "val_split": "val", "out": str(out / "runs")})
    out.mkdir(parents=True, exist_ok=True)

    t_start = time.perf_counter()
    root = _render(out, preset, render_seed, progress)
    data = train_data_from_config(base)
    if preset.cache:
        data = cache_in_memory(data, progress=progress)
    config = {
        "preset": preset_name,
        **preset.to_dict(),
        "train": {k: v for k, v in base.to_dict().items() if k not in _NOT_SETTINGS},
        "seeds": list(range(seeds)),
        "representations": [r.label for r in reps],
        "dataset": str(root),
        "n_train_instances": dataset_len(data.train),
        "n_val_instances": dataset_len(data.val) if data.val is not None else 0,
    }
    session = _Session(out, root, base, data, _signature(config), device)
    results = _by_seed(session, reps, seeds)
    rows = [_row(rep, results[rep.label], preset.classes) for rep in reps]
    config["n_test_instances"] = results[reps[0].label][0]["n"] if reps and results[reps[0].label] else 0
    config["seconds"] = time.perf_counter() - t_start  # this invocation (finished runs are reused)
    config["train_seconds_total"] = sum(r["train_seconds"] for recs in results.values() for r in recs)
    md = format_markdown(rows, config)
    write_json(out / "compare.json", {"rows": rows, "config": config})
    atomic_write_text(out / "compare.md", md)
    return CompareResult(out, rows, config, md)


def _by_seed(session: _Session, reps: Sequence[Representation], seeds: int) -> dict[str, list[dict[str, Any]]]:
    """Every representation for seed 0, then for seed 1, ... (a first full table comes soonest)."""
    results: dict[str, list[dict[str, Any]]] = {r.label: [] for r in reps}
    for seed in range(seeds):
        for rep in reps:
            results[rep.label].append(_run_one(session, rep, seed))
    return results
