"""The training loop behind ``sarr-viz train``.

One run trains one network (:class:`~sarr_viz.train.model.PoseRegressor`) on one
representation, as the paper (appendix C.2): Adam (lr 6e-4), ``ReduceLROnPlateau``
(factor 0.5, patience 2, threshold 0.15, cooldown 1) stepped on the validation loss,
losses summed over the batch, a symmetry-class head with focal loss for ``dataset*``.

Each epoch it validates with AR_C and AR_S (SiSo, through :func:`sarr_viz.evaluate.evaluate`
against the canonic ground truth), logs the metrics to ``metrics.csv`` / ``metrics.jsonl``
(rewritten atomically from the history the checkpoint holds, so a resumed run's logs are
exactly an uninterrupted run's) and to TensorBoard when it is installed, and keeps the
``last.pt`` and ``best.pt`` (highest validation AR_C) checkpoints.

Reliability:

* Resume is exact: the checkpoint holds weights, optimiser, scheduler, RNG states and the
  position inside the epoch; the sample order depends only on ``(seed, epoch)``.  SIGTERM
  or SIGINT stop the run after the current step with a ``last.pt`` at that step (exit 143
  / 130); ``checkpoint_every`` also writes it every N steps, for a ``kill -9``.
* A non-finite loss or gradient skips the step (counted in the logs); after
  ``max_nonfinite`` in a row the run stops with :class:`TrainingError`.
* Under ``torchrun`` it runs DistributedDataParallel (:mod:`.distributed`); only rank 0
  logs, validates and writes files.

Data: :class:`TrainData` is the seam.  :func:`train` builds it from the config's BOP
dataset through :mod:`sarr_viz.train.data`, or takes one made in Python (any torch
datasets whose items are dicts with ``image (C,H,W)``, ``R (3,3)``, ``obj_id``,
``scene_id``, ``im_id`` and optionally ``t (3,)`` mm).
"""

from __future__ import annotations

import csv
import io
import json
import math
import signal
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import torch
from torch.utils.data import DataLoader, Dataset

from ..errors import InputError, SarrVizError
from ..io.atomic import atomic_write_text
from ..io.jsonfile import to_jsonable, write_json
from ..symmetry import SymmetryClass
from .checkpoint import check_compatible, load_checkpoint, rng_state, save_checkpoint, seed_everything, set_rng_state
from .config import TrainConfig, load_config
from .distributed import DistInfo, ResumableSampler, all_reduce_sum, check_in_sync, setup, teardown
from .model import ModelSpec, PoseRegressor, build_model, count_parameters
from .predict import Inference, batch_classes, class_loss, kappa_array, run_inference

__all__ = [
    "TrainData",
    "TrainResult",
    "MemoryDataset",
    "cache_in_memory",
    "TrainingError",
    "TrainingInterrupted",
    "train",
    "build_train_data",
    "model_from_checkpoint",
    "build_data_for_checkpoint",
    "score_inference",
    "METRIC_COLUMNS",
]

METRIC_COLUMNS = (
    "epoch", "step", "lr", "train_loss", "val_loss", "val_ar_c", "val_ar_s", "val_class_acc",
    "nonfinite_skipped", "samples_per_s", "epoch_s",
)


class TrainingError(SarrVizError):
    """The run cannot go on (e.g. the loss stayed non-finite)."""


class TrainingInterrupted(SarrVizError):
    """SIGTERM/SIGINT: ``last.pt`` holds the position; ``--resume`` continues exactly."""

    def __init__(self, message: str, exit_code: int) -> None:
        super().__init__(message)
        self.exit_code = exit_code


@dataclass
class TrainData:
    """What the loop trains on.

    Attributes:
        train: dataset of sample dicts (see the module notes).
        val: validation dataset (None: no validation; ``best`` then follows the train loss).
        classes: the symmetry classes trained on, in class-head order.
        object_class: obj_id -> class for every object in the data.
        in_channels: image channels.
        meta: what predicting needs to rebuild the same preprocessing (normalisation
            statistics, modality, input size, split names...); stored in checkpoints.
        source: a description for messages (the dataset path).
    """

    train: Dataset
    val: Dataset | None
    classes: tuple[SymmetryClass, ...]
    object_class: Mapping[int, SymmetryClass]
    in_channels: int = 1
    meta: dict[str, Any] = field(default_factory=dict)
    source: str = "<in memory>"


@dataclass
class TrainResult:
    """What :func:`train` returns (on rank 0; other ranks get the same without files)."""

    out: Path
    last: Path
    best: Path
    history: list[dict[str, Any]]
    best_metric: float
    steps: int
    nonfinite_skipped: int
    world_size: int = 1
    checksum: float = 0.0


# --------------------------------------------------------------------------------------
# Data


def build_train_data(cfg: TrainConfig) -> TrainData:
    """The config's BOP dataset as :class:`TrainData` (through :mod:`sarr_viz.train.data`)."""
    from . import data as bopdata  # the data engineer's loader (BOP layout + preprocessing)

    return bopdata.train_data_from_config(cfg)  # type: ignore[attr-defined]


def build_data_for_checkpoint(
    ckpt: Mapping[str, Any], dataset: str | None, split: str, batch_size: int, workers: int
) -> DataLoader:
    """A loader over ``split`` of ``dataset`` (default: the training dataset) with the
    checkpoint's preprocessing, restricted to the objects the checkpoint was trained on."""
    from . import data as bopdata

    ds = bopdata.predict_dataset_from_checkpoint(ckpt, dataset, split)  # type: ignore[attr-defined]
    return DataLoader(ds, batch_size=batch_size, shuffle=False, num_workers=workers)


def model_from_checkpoint(ckpt: Mapping[str, Any]) -> tuple[PoseRegressor, Any, tuple[SymmetryClass, ...], dict[int, SymmetryClass], TrainConfig]:
    """Rebuild ``(model, representation, classes, object_class, config)`` from a checkpoint."""
    from ..representations import get_representation

    cfg = load_config(base=ckpt["config"])
    spec = ModelSpec(**ckpt["model_spec"])
    model = build_model(spec)
    try:
        model.load_state_dict(ckpt["model"])
    except RuntimeError as exc:
        raise InputError(f"{ckpt.get('path', 'checkpoint')}: weights do not fit the recorded model ({str(exc).splitlines()[0]})") from None
    classes = tuple(_class_from_dict(c) for c in ckpt["classes"])
    object_class = {int(k): _class_from_dict(v) for k, v in ckpt["object_class"].items()}
    return model, get_representation(ckpt["representation"]), classes, object_class, cfg


def _class_to_dict(c: SymmetryClass) -> dict[str, Any]:
    return {"name": c.name, "kappa": c.kappa_str, "space": c.space, "description": c.description, "object_ids": list(c.object_ids)}


def _class_from_dict(d: Mapping[str, Any]) -> SymmetryClass:
    from ..symmetry import parse_kappa

    return SymmetryClass(name=d["name"], kappa=parse_kappa(d["kappa"]), space=d.get("space", "so3"),
                         description=d.get("description", ""), object_ids=tuple(d.get("object_ids", ())))


class MemoryDataset(Dataset):
    """Every item of a dataset, collated once into tensors and kept in memory.

    Exact only for deterministic items (no random augmentation in ``__getitem__``), which is
    what :class:`sarr_viz.train.data.BopDataset` serves; it saves re-reading and
    re-preprocessing images every epoch (CPU training, the comparison's repeated runs).
    """

    def __init__(self, dataset: Dataset, batch_size: int = 256, progress: bool = False, desc: str = "cache") -> None:
        from torch.utils.data import default_collate
        from tqdm import tqdm

        n = len(dataset)  # type: ignore[arg-type]
        parts: list[dict[str, Any]] = []
        for lo in tqdm(range(0, n, batch_size), desc=desc, disable=not progress, leave=False, unit="batch"):
            parts.append(default_collate([dataset[i] for i in range(lo, min(n, lo + batch_size))]))
        self.n = n
        self.items: dict[str, torch.Tensor] = {k: torch.cat([p[k] for p in parts]) for k in (parts[0] if parts else {})}
        self.source = dataset

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        return {k: v[i] for k, v in self.items.items()}


def cache_in_memory(data: TrainData, progress: bool = False) -> TrainData:
    """``data`` with its train and val datasets held in memory (:class:`MemoryDataset`)."""
    train = data.train if isinstance(data.train, MemoryDataset) else MemoryDataset(data.train, progress=progress, desc="cache train")
    val = data.val
    if val is not None and not isinstance(val, MemoryDataset):
        val = MemoryDataset(val, progress=progress, desc="cache val")
    return TrainData(train, val, data.classes, data.object_class, data.in_channels, data.meta, data.source)


# --------------------------------------------------------------------------------------
# Scoring


def score_inference(inf: Inference, object_class: Mapping[int, SymmetryClass]) -> dict[str, float]:
    """AR_C (against the canonic ground truth) and AR_S of an inference pass, SiSo, in percent."""
    from ..evaluate import evaluate
    from ..mapping import ClassMap

    if len(inf) == 0:
        return {"ar_c": math.nan, "ar_s": math.nan}
    cmap = ClassMap(dict(object_class), None, "training classes")
    res = evaluate(inf.ground_truth_table(), inf.prediction_table(), cmap, task="siso", canonicalize_gt=True)
    siso = res["siso"]
    return {"ar_c": float(siso.ar_c), "ar_s": float(siso.ar_s if siso.ar_s is not None else math.nan)}


# --------------------------------------------------------------------------------------
# Logs


def _write_logs(out: Path, history: Sequence[Mapping[str, Any]]) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(METRIC_COLUMNS), extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for rec in history:
        w.writerow({k: ("" if rec.get(k) is None else rec.get(k)) for k in METRIC_COLUMNS})
    atomic_write_text(out / "metrics.csv", buf.getvalue())
    atomic_write_text(out / "metrics.jsonl", "".join(json.dumps(to_jsonable(dict(r))) + "\n" for r in history))


class _TensorBoard:
    """Optional TensorBoard scalars (silently off when tensorboard is not installed)."""

    def __init__(self, folder: Path, enabled: bool) -> None:
        self.writer = None
        if not enabled:
            return
        try:
            from torch.utils.tensorboard import SummaryWriter
        except Exception:  # tensorboard missing: CSV/JSONL are the logs
            return
        self.writer = SummaryWriter(str(folder / "tensorboard"))

    def log(self, rec: Mapping[str, Any]) -> None:
        if self.writer is None:
            return
        for k, v in rec.items():
            if k not in ("epoch", "step") and isinstance(v, (int, float)) and v is not None and math.isfinite(float(v)):
                self.writer.add_scalar(k, float(v), int(rec["epoch"]))
        self.writer.flush()

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


# --------------------------------------------------------------------------------------
# Signals


class _StopFlag:
    def __init__(self) -> None:
        self.signum: int | None = None

    def __call__(self, signum: int, frame: Any) -> None:
        self.signum = signum


@contextmanager
def _catch_stop_signals() -> Iterator[_StopFlag]:
    """SIGTERM / SIGINT set a flag that the loop checks after each step (main thread only)."""
    flag = _StopFlag()
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield flag
        return
    old = {s: signal.signal(s, flag) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield flag
    finally:
        for s, h in old.items():
            signal.signal(s, h)


# --------------------------------------------------------------------------------------
# The run


def _check_data(cfg: TrainConfig, data: TrainData) -> None:
    if len(data.train) == 0:
        raise InputError(f"{data.source}: no training samples (check the split, classes, objects and min_visib)")
    if not data.classes:
        raise InputError(f"{data.source}: no symmetry classes in the training data")
    present = {c.short_name for c in data.classes} | {c.name for c in data.classes}
    missing = [c for c in cfg.classes if c not in present]
    if missing:
        have = ", ".join(c.short_name for c in data.classes)
        raise InputError(f"{data.source}: no objects of class {', '.join(missing)} in the dataset (classes present: {have})")


def _prepare_out(cfg: TrainConfig, resume: bool, info: DistInfo) -> Path:
    out = Path(cfg.out)
    if info.is_main:
        if (out / "last.pt").exists() and not resume:
            raise InputError(f"{out}/last.pt exists: pass --resume to continue that run, or choose another --out")
        out.mkdir(parents=True, exist_ok=True)
    return out


def _resolve_resume(cfg: TrainConfig, resume: bool | str) -> tuple[TrainConfig, dict[str, Any] | None]:
    if not resume:
        return cfg, None
    path = Path(cfg.out) / "last.pt" if resume is True else Path(str(resume))
    if not path.is_file():
        raise InputError(f"{path}: no checkpoint to resume from")
    ckpt = load_checkpoint(path)
    return cfg, ckpt


def _check_resume_config(cfg: TrainConfig, ckpt: Mapping[str, Any], spec: ModelSpec) -> None:
    check_compatible(ckpt, cfg.rep.label, spec.to_dict())
    # Settings that change what is computed: resuming with others would not continue the
    # same run.  (epochs may grow; devices, workers, logging may change.)
    fixed = ("dataset", "train_split", "val_split", "val_fraction", "classes", "objects", "class_map", "modality",
             "input_size", "min_visib", "max_samples", "scope", "batch_size", "lr", "weight_decay", "lr_factor",
             "lr_patience", "lr_threshold", "lr_cooldown", "loss_reduction", "class_loss", "focal_gamma",
             "class_loss_weight", "seed")
    old = ckpt["config"]
    now = cfg.to_dict()
    for k in fixed:
        if k in old and old[k] != now[k]:
            raise InputError(
                f"{ckpt.get('path', 'checkpoint')}: checkpoint was trained with {k} = {old[k]!r}, but the config gives "
                f"{now[k]!r}; resume with the same settings (only epochs, device, workers and logging may change)"
            )


def train(cfg: TrainConfig, data: TrainData | None = None, resume: bool | str = False) -> TrainResult:
    """Train one network as configured.

    Args:
        cfg: a validated :class:`~sarr_viz.train.config.TrainConfig`.
        data: the samples (default: built from ``cfg.dataset``).
        resume: continue from ``cfg.out/last.pt`` (True) or from the given checkpoint path.

    Returns:
        :class:`TrainResult`.

    Raises:
        InputError: bad data, classes or checkpoint (before any training step).
        TrainingError: the loss stayed non-finite for ``max_nonfinite`` steps.
        TrainingInterrupted: SIGTERM/SIGINT; ``last.pt`` holds the position.
    """
    info = setup(cfg.device)
    try:
        return _train(cfg, data, resume, info)
    finally:
        teardown(info)


def _train(cfg: TrainConfig, data: TrainData | None, resume: bool | str, info: DistInfo) -> TrainResult:
    from tqdm import tqdm

    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    rep = cfg.rep
    cfg, ckpt = _resolve_resume(cfg, resume)
    if data is None:
        data = build_train_data(cfg)
        if cfg.cache_data:
            data = cache_in_memory(data, progress=cfg.progress and info.is_main)
    _check_data(cfg, data)
    dataset_star = cfg.scope == "dataset*"
    spec = ModelSpec(cfg.backbone, data.in_channels, cfg.width, cfg.depth, cfg.stages, rep.size,
                     len(data.classes) if dataset_star else 0)
    if ckpt is not None:
        _check_resume_config(cfg, ckpt, spec)
    out = _prepare_out(cfg, bool(resume), info)

    seed_everything(cfg.seed)
    model = build_model(spec).to(info.device)
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    scheduler = torch.optim.lr_scheduler.ReduceLROnPlateau(
        optimizer, mode="min", factor=cfg.lr_factor, patience=cfg.lr_patience, threshold=cfg.lr_threshold,
        threshold_mode="rel", cooldown=cfg.lr_cooldown,
    )
    history: list[dict[str, Any]] = []
    epoch, step_in_epoch, step = 0, 0, 0
    best_metric = -math.inf
    nonfinite_total = 0
    accum = {"loss": 0.0, "n": 0, "nonfinite": 0, "consecutive": 0, "seconds": 0.0}
    if ckpt is not None:
        model.load_state_dict(ckpt["model"])
        optimizer.load_state_dict(ckpt["optimizer"])
        scheduler.load_state_dict(ckpt["scheduler"])
        history = list(ckpt["history"])
        epoch, step_in_epoch, step = int(ckpt["epoch"]), int(ckpt["step_in_epoch"]), int(ckpt["step"])
        best_metric = float(ckpt["best_metric"])
        nonfinite_total = int(ckpt["nonfinite_total"])
        accum = dict(ckpt["epoch_accum"])
        set_rng_state(ckpt["rng"])

    train_model: torch.nn.Module = model
    if info.distributed:
        train_model = torch.nn.parallel.DistributedDataParallel(
            model, device_ids=[info.device.index] if info.device.type == "cuda" else None
        )
    sampler = ResumableSampler(len(data.train), info, seed=cfg.seed, shuffle=True)
    kappas = kappa_array(data.classes)
    amp = cfg.amp and info.device.type == "cuda"
    loss_cfg = {"class_loss": cfg.class_loss, "focal_gamma": cfg.focal_gamma, "class_loss_weight": cfg.class_loss_weight}
    tb = _TensorBoard(out, cfg.tensorboard) if info.is_main else _TensorBoard(out, False)
    last, best = out / "last.pt", out / "best.pt"
    if info.is_main:
        atomic_write_text(out / "config.json", json.dumps(cfg.to_dict(), indent=2) + "\n")
        print(f"sarr-viz train: {rep.label}, scope {cfg.scope}, {len(data.train)} training / "
              f"{len(data.val) if data.val is not None else 0} validation samples, {spec.describe()}, "
              f"{count_parameters(model):,} parameters, {info.device}"
              + (f" x {info.world_size} processes ({info.backend})" if info.distributed else ""), file=sys.stderr)

    def state(position_epoch: int, position_step: int) -> dict[str, Any]:
        return {
            "model": model.state_dict(),
            "optimizer": optimizer.state_dict(),
            "scheduler": scheduler.state_dict(),
            "rng": rng_state(),
            "epoch": position_epoch,
            "step_in_epoch": position_step,
            "step": step,
            "config": cfg.to_dict(),
            "representation": rep.label,
            "model_spec": spec.to_dict(),
            "classes": [_class_to_dict(c) for c in data.classes],
            "object_class": {str(k): _class_to_dict(v) for k, v in data.object_class.items()},
            "data_meta": data.meta,
            "history": history,
            "best_metric": best_metric,
            "nonfinite_total": nonfinite_total,
            "epoch_accum": dict(accum),
            "world_size": info.world_size,
        }

    checksum = 0.0
    with _catch_stop_signals() as stop:
        while epoch < cfg.epochs:
            sampler.set_position(epoch, step_in_epoch * cfg.batch_size)
            # The generator fixes worker seeds per epoch (augmentation stays reproducible).
            gen = torch.Generator().manual_seed(cfg.seed * 1000003 + epoch)
            loader = DataLoader(data.train, batch_size=cfg.batch_size, sampler=sampler, num_workers=cfg.workers,
                                generator=gen, drop_last=False, pin_memory=info.device.type == "cuda",
                                persistent_workers=False)
            steps_per_epoch = math.ceil(sampler.num_samples / cfg.batch_size)
            train_model.train()
            bar = tqdm(total=steps_per_epoch, initial=step_in_epoch, desc=f"epoch {epoch + 1}/{cfg.epochs}",
                       disable=not (cfg.progress and info.is_main), unit="step", leave=False, dynamic_ncols=True)
            t_epoch = time.perf_counter()
            # Throughput counts the wait for data as well as the step itself.
            t0 = time.perf_counter()
            for batch in loader:
                # Batch-norm statistics change in the forward pass: keep a copy so that a
                # skipped (non-finite) step leaves no trace in the model.
                saved_buffers = [b.detach().clone() for b in model.buffers()]
                x = batch["image"].to(info.device, non_blocking=True)
                obj = batch["obj_id"].numpy()
                _, gt_idx = batch_classes(obj, data.object_class, data.classes)
                R = batch["R"].to(torch.float64)
                target = rep.encode(R, kappas[gt_idx] if rep.needs_kappa else None).to(info.device, torch.float32)
                with torch.autocast(device_type=info.device.type, dtype=torch.bfloat16, enabled=amp):
                    rot, logits = train_model(x)
                loss = rep.loss(rot.float(), target, reduction=cfg.loss_reduction)
                if logits is not None:
                    cl = class_loss(logits, torch.as_tensor(gt_idx, device=info.device), cfg.class_loss, cfg.focal_gamma)
                    cl = cl.sum() if cfg.loss_reduction == "sum" else cl.mean()
                    loss = loss + cfg.class_loss_weight * cl
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                grad_norm = torch.nn.utils.clip_grad_norm_(model.parameters(), float("inf"))
                # One collective per step: the global loss, sample count, finiteness and stop
                # request, so every rank takes the same decision.
                local_ok = bool(torch.isfinite(loss).item() and torch.isfinite(grad_norm).item())
                stats = all_reduce_sum(torch.tensor([
                    float(loss.item()) if local_ok else 0.0, float(len(obj)), 0.0 if local_ok else 1.0,
                    1.0 if stop.signum is not None else 0.0,
                ], dtype=torch.float64), info)
                ok = stats[2].item() == 0
                if ok:
                    optimizer.step()
                    accum["loss"] += float(stats[0])
                    accum["n"] += int(stats[1])
                    accum["consecutive"] = 0
                else:
                    optimizer.zero_grad(set_to_none=True)
                    with torch.no_grad():
                        for b, v in zip(model.buffers(), saved_buffers):
                            b.copy_(v)
                    accum["nonfinite"] += 1
                    accum["consecutive"] += 1
                    nonfinite_total += 1
                step += 1
                step_in_epoch += 1
                t1 = time.perf_counter()
                accum["seconds"] += t1 - t0
                t0 = t1
                if accum["consecutive"] >= cfg.max_nonfinite:
                    raise TrainingError(
                        f"the loss or its gradient was non-finite for {accum['consecutive']} steps in a row "
                        f"(epoch {epoch + 1}, step {step}); stopped instead of training on garbage. "
                        f"Lower lr (now {optimizer.param_groups[0]['lr']:g}) or check the data; "
                        f"max_nonfinite sets the limit"
                    )
                sps = accum["n"] / accum["seconds"] if accum["seconds"] > 0 else 0.0
                bar.set_postfix(loss=f"{accum['loss'] / max(1, accum['n']):.4f}", samples_s=f"{sps:.0f}",
                                skipped=accum["nonfinite"], refresh=False)
                bar.update(1)
                if stats[3].item() > 0:
                    if info.is_main:
                        save_checkpoint(last, state(epoch, step_in_epoch))
                    bar.close()
                    signum = stop.signum or signal.SIGTERM
                    raise TrainingInterrupted(
                        f"stopped by signal {signal.Signals(signum).name} at epoch {epoch + 1}, step {step}; "
                        f"{last} holds the position: run again with --resume to continue",
                        128 + int(signum),
                    )
                if cfg.checkpoint_every and step % cfg.checkpoint_every == 0 and step_in_epoch < steps_per_epoch and info.is_main:
                    save_checkpoint(last, state(epoch, step_in_epoch))
            bar.close()

            # -- end of epoch: validate (rank 0), log, schedule, checkpoint ------------
            train_loss = accum["loss"] / max(1, accum["n"])
            rec: dict[str, Any] = {
                "epoch": epoch + 1,
                "step": step,
                "lr": optimizer.param_groups[0]["lr"],
                "train_loss": train_loss,
                "nonfinite_skipped": accum["nonfinite"],
                "samples_per_s": accum["n"] / accum["seconds"] if accum["seconds"] > 0 else None,
            }
            val_loss = math.nan
            if info.is_main and data.val is not None and len(data.val):
                vloader = DataLoader(data.val, batch_size=max(cfg.batch_size, 32), shuffle=False, num_workers=cfg.workers)
                inf = run_inference(model, vloader, rep, data.classes, data.object_class, info.device,
                                    use_class_head=dataset_star, loss_cfg=loss_cfg, amp=amp, desc="validate")
                scores = score_inference(inf, data.object_class)
                val_loss = inf.loss_mean
                rec.update(val_loss=val_loss, val_ar_c=scores["ar_c"], val_ar_s=scores["ar_s"],
                           val_class_acc=inf.class_accuracy)
            val_loss = float(all_reduce_sum(torch.tensor([val_loss if info.is_main else 0.0], dtype=torch.float64), info)[0])
            rec["epoch_s"] = time.perf_counter() - t_epoch
            metric = val_loss if math.isfinite(val_loss) else train_loss
            scheduler.step(metric)
            checksum = check_in_sync(model, info)
            history.append(rec)
            score = rec.get("val_ar_c")
            score = float(score) if score is not None and math.isfinite(score) else -train_loss
            improved = score > best_metric
            if improved:
                best_metric = score
            epoch += 1
            step_in_epoch = 0
            accum = {"loss": 0.0, "n": 0, "nonfinite": 0, "consecutive": accum["consecutive"], "seconds": 0.0}
            if info.is_main:
                st = state(epoch, 0)
                save_checkpoint(last, st)
                if improved:
                    save_checkpoint(best, st)
                _write_logs(out, history)
                tb.log(rec)
                msg = f"epoch {rec['epoch']}/{cfg.epochs}: train loss {train_loss:.4f}"
                if "val_ar_c" in rec:
                    msg += f", val loss {rec['val_loss']:.4f}, AR_C {rec['val_ar_c']:.1f}, AR_S {rec['val_ar_s']:.1f}"
                    if rec.get("val_class_acc") is not None:
                        msg += f", class acc {100 * rec['val_class_acc']:.1f}%"
                msg += f", lr {rec['lr']:.2g}"
                if rec.get("samples_per_s"):
                    msg += f", {rec['samples_per_s']:.0f} samples/s"
                if rec["nonfinite_skipped"]:
                    msg += f", {rec['nonfinite_skipped']} non-finite steps skipped"
                print(msg, file=sys.stderr)
    tb.close()
    if info.is_main:
        if not best.exists():  # resumed after the last epoch: keep the files consistent
            save_checkpoint(best, state(epoch, 0))
        summary = {
            "epochs": epoch,
            "steps": step,
            "best_val_ar_c": best_metric if history and history[-1].get("val_ar_c") is not None else None,
            "final": history[-1] if history else None,
            "nonfinite_skipped": nonfinite_total,
            "world_size": info.world_size,
            "checksum": checksum,
            "representation": rep.label,
            "scope": cfg.scope,
        }
        write_json(out / "summary.json", summary)
    return TrainResult(out, last, best, history, best_metric, step, nonfinite_total, info.world_size, checksum)


def train_from_args(config_path: str | None, overrides: Mapping[str, Any], resume: bool | str = False) -> TrainResult:
    """The CLI's call: on ``resume`` the checkpoint's config is the base the file and flags override."""
    base = None
    if resume:
        out = overrides.get("out")
        path = Path(str(resume)) if isinstance(resume, str) else Path(str(out or TrainConfig().out)) / "last.pt"
        if config_path is None and path.is_file():
            base = load_checkpoint(path)["config"]
    cfg = load_config(config_path, overrides, base=base)
    return train(cfg, resume=resume)
