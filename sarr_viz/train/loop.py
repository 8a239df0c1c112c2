"""The training loop behind ``sarr-viz train``.

One run trains one network (:class:`~sarr_viz.train.model.PoseRegressor`) on one
representation, as the paper (appendix C.2): Adam (lr 6e-4), ``ReduceLROnPlateau``
(factor 0.5, patience 2, threshold 0.15, cooldown 1) stepped on the validation loss,
losses summed over the batch (:mod:`.losses`), a symmetry-class head with focal loss for
``dataset*``.

Each epoch it validates with AR_C and AR_S (SiSo, :func:`~sarr_viz.train.predict.score_inference`
against the canonic ground truth), logs the metrics to ``metrics.csv`` / ``metrics.jsonl``
(rewritten atomically from the history the checkpoint holds, so a resumed run's logs are
exactly an uninterrupted run's) and to TensorBoard when it is installed, and keeps the
``last.pt`` and ``best.pt`` (highest validation AR_C, or AR_S with ``best_metric = "ar_s"``) checkpoints.

Reliability:

* Resume is exact: the checkpoint holds weights, optimiser, scheduler, RNG states and the
  position inside the epoch; the sample order depends only on ``(seed, epoch)``.  SIGTERM
  or SIGINT stop the run at once with a ``last.pt`` at the last finished step (exit 143
  / 130): a step in its forward or backward pass is abandoned (one process; under DDP the
  ranks finish the step together); ``checkpoint_every`` also writes it every N steps, for a
  ``kill -9``.
* A non-finite loss or gradient skips the step (counted in the logs); after
  ``max_nonfinite`` in a row, or when half the steps of an epoch or more were skipped, the
  run stops with :class:`TrainingError`.
* A network whose training would not fit in the free memory (``stages``, ``width``,
  ``input_size``) is refused before any file is written, saying what would fit.
* Under ``torchrun`` it runs DistributedDataParallel (:mod:`.distributed`); only rank 0
  logs, validates and writes files, and reports for every rank (the ranks meet at a final
  barrier, and their weights are checked to agree after every epoch).
* CPU threads and data-loader workers default to what the machine has free
  (:mod:`sarr_viz.resources`: the cores available less the load, shared by torchrun's local
  ranks); the first log line says what was chosen.

Data: :class:`~sarr_viz.train.data.TrainData` is the seam.  :func:`train` builds it from the
config's BOP dataset (:func:`~sarr_viz.train.data.train_data_from_config`), or takes one made
in Python (any torch datasets whose items are dicts with ``image (C,H,W)``, ``R (3,3)``,
``obj_id``, ``scene_id``, ``im_id`` and optionally ``t (3,)`` mm).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
import signal
import sys
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import torch
from torch.utils.data import DataLoader

from ..errors import InputError, SarrVizError
from ..io.atomic import atomic_write_text
from ..io.jsonfile import to_jsonable, write_json
from ..resources import CpuBudget, available_memory_bytes, cpu_budget
from .checkpoint import (
    check_compatible,
    class_to_record,
    load_checkpoint,
    rng_state,
    save_checkpoint,
    seed_everything,
    set_rng_state,
)
from .config import TrainConfig, load_config
from .data import TrainData, cache_in_memory, dataset_len, train_data_from_config
from .distributed import (
    DistInfo,
    ResumableSampler,
    all_reduce_sum,
    apply_cpu_threads,
    check_in_sync,
    local_processes,
    setup,
    teardown,
)
from .losses import LossSettings, batch_classes, batch_loss, class_outputs, encode_targets, uses_class_heads
from .model import ModelSpec, build_model, count_parameters, training_memory
from .predict import run_inference, score_inference

__all__ = [
    "TrainData",
    "TrainResult",
    "TrainingError",
    "TrainingInterrupted",
    "train",
    "train_from_args",
    "loader_workers",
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
class TrainResult:
    """What :func:`train` returns (on every rank; only rank 0 wrote the files)."""

    out: Path
    last: Path
    best: Path
    history: list[dict[str, Any]]
    best_metric: float
    steps: int
    nonfinite_skipped: int
    world_size: int = 1
    checksum: float = 0.0
    rank: int = 0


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
            if k not in ("epoch", "step") and isinstance(v, (int, float)) and math.isfinite(float(v)):
                self.writer.add_scalar(k, float(v), int(rec["epoch"]))
        self.writer.flush()

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


def _epoch_message(rec: Mapping[str, Any], epochs: int) -> str:
    """The one log line of a finished epoch."""
    msg = f"epoch {rec['epoch']}/{epochs}: train loss {rec['train_loss']:.4f}"
    if "val_ar_c" in rec:
        msg += f", val loss {rec['val_loss']:.4f}, AR_C {rec['val_ar_c']:.1f}, AR_S {rec['val_ar_s']:.1f}"
        if rec.get("val_class_acc") is not None:
            msg += f", class acc {100 * rec['val_class_acc']:.1f}%"
    msg += f", lr {rec['lr']:.2g}"
    if rec.get("samples_per_s"):
        msg += f", {rec['samples_per_s']:.0f} samples/s"
    if rec["nonfinite_skipped"]:
        msg += f", {rec['nonfinite_skipped']} non-finite steps skipped"
    return msg


# --------------------------------------------------------------------------------------
# Signals


class _StopNow(BaseException):
    """Raised by the signal handler inside a step that may be abandoned (see :class:`_StopFlag`)."""


class _StopFlag:
    """The signal handler: records the signal; inside an abandonable part of a step (``abandonable``
    True: forward and backward of a single process, before the optimiser changes a weight) it also
    raises :class:`_StopNow`, so a long step does not delay the stop by its whole length."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self.abandonable = False

    def __call__(self, signum: int, frame: Any) -> None:
        self.signum = signum
        if self.abandonable:
            self.abandonable = False
            raise _StopNow


@contextmanager
def _catch_stop_signals() -> Iterator[_StopFlag]:
    """SIGTERM / SIGINT set a flag that the loop checks after each step (main thread only)."""
    flag = _StopFlag()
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
# Checks before the run


# Settings that change what is computed: resuming with others would not continue the same
# run (epochs may grow; devices, workers, threads and logging may change).
_FIXED_ON_RESUME = ("dataset", "train_split", "val_split", "val_fraction", "classes", "objects", "class_map", "modality",
                    "input_size", "min_visib", "max_samples", "scope", "batch_size", "lr", "weight_decay", "lr_factor",
                    "lr_patience", "lr_threshold", "lr_cooldown", "loss_reduction", "class_loss", "focal_gamma",
                    "class_loss_weight", "seed", "class_heads", "best_metric")


def _selection_score(rec: Mapping[str, Any], metric: str, train_loss: float) -> float:
    """The figure that picks ``best.pt``: validation ``metric``; where it is undefined, AR_S
    (AR_C is nan when no validation class has a canonic pose, e.g. only T and I), and without
    any validation figure the negated training loss.  Each case holds for the whole run, so
    the epochs compare like with like."""
    for key in (f"val_{metric}", "val_ar_s"):
        v = rec.get(key)
        if v is not None and math.isfinite(v):
            return float(v)
    return -train_loss


def _check_data(cfg: TrainConfig, data: TrainData) -> None:
    if dataset_len(data.train) == 0:
        raise InputError(f"{data.source}: no training samples (check the split, classes, objects and min_visib)")
    if not data.classes:
        raise InputError(f"{data.source}: no symmetry classes in the training data")
    present = {c.short_name for c in data.classes} | {c.name for c in data.classes}
    missing = [c for c in cfg.classes if c not in present]
    if missing:
        have = ", ".join(c.short_name for c in data.classes)
        raise InputError(f"{data.source}: no objects of class {', '.join(missing)} in the dataset (classes present: {have})")
    if cfg.rep.needs_kappa:
        without = [f"{c.name} ({c.group().type_name})" for c in data.classes if c.kappa is None]
        if without:
            objs = sorted(o for o, c in data.object_class.items() if c.kappa is None)
            raise InputError(
                f"{data.source}: representation {cfg.rep.label} needs a per-axis kappa, but {', '.join(without)} "
                f"(obj_id {', '.join(map(str, objs))}) {'has' if len(without) == 1 else 'have'} none (SPEC §9): leave them "
                "out (--objects, --classes) or use harmonic, matrix|min or 6d|min"
            )


def _prepare_out(cfg: TrainConfig, resume: bool, info: DistInfo) -> Path:
    out = Path(cfg.out)
    if info.is_main:
        if (out / "last.pt").exists() and not resume:
            raise InputError(f"{out}/last.pt exists: pass --resume to continue that run, or choose another --out")
        out.mkdir(parents=True, exist_ok=True)
    return out


def _resume_checkpoint(cfg: TrainConfig, resume: bool | str) -> dict[str, Any] | None:
    if not resume:
        return None
    path = Path(cfg.out) / "last.pt" if resume is True else Path(str(resume))
    if not path.is_file():
        raise InputError(f"{path}: no checkpoint to resume from")
    return load_checkpoint(path)


def _same_setting(key: str, old: Any, now: Any) -> bool:
    if key == "dataset" and old and now:  # stored resolved since 0.1; compare where they point
        return Path(old).resolve() == Path(now).resolve()
    return bool(old == now)


def _check_resume_config(cfg: TrainConfig, ckpt: Mapping[str, Any], spec: ModelSpec) -> None:
    check_compatible(ckpt, cfg.rep.label, spec.to_dict())
    old = ckpt["config"]
    now = cfg.to_dict()
    for k in _FIXED_ON_RESUME:
        if k in old and not _same_setting(k, old[k], now[k]):
            raise InputError(
                f"{ckpt.get('path', 'checkpoint')}: checkpoint was trained with {k} = {old[k]!r}, but the config gives "
                f"{now[k]!r}; resume with the same settings (only epochs, device, workers and logging may change)"
            )


def loader_workers(requested: int, data: TrainData, budget: CpuBudget) -> int:
    """Data-loader worker processes: ``requested`` where >= 0, else (auto) none for data in
    memory or with fewer than 4 free cores per process, up to 4 otherwise (one per 4 free cores)."""
    if requested >= 0:
        return requested
    if not data.reads_files:
        return 0
    return min(4, budget.per_process // 4)


# --------------------------------------------------------------------------------------
# The run


@dataclass
class _Step:
    """The all-reduced outcome of one step, the same on every rank."""

    loss_sum: float
    samples: int
    ok: bool
    stop: bool


class _Run:
    """One training run: the model, optimiser, scheduler, position in the data and tallies."""

    def __init__(self, cfg: TrainConfig, data: TrainData, spec: ModelSpec, info: DistInfo, out: Path, workers: int) -> None:
        self.cfg, self.data, self.spec, self.info, self.out, self.workers = cfg, data, spec, info, out, workers
        self.rep = cfg.rep.bind(data.classes)
        seed_everything(cfg.seed)
        self.model = build_model(spec).to(info.device)
        self.optimizer = torch.optim.Adam(self.model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
        self.scheduler = torch.optim.lr_scheduler.ReduceLROnPlateau(
            self.optimizer, mode="min", factor=cfg.lr_factor, patience=cfg.lr_patience, threshold=cfg.lr_threshold,
            threshold_mode="rel", cooldown=cfg.lr_cooldown,
        )
        self.history: list[dict[str, Any]] = []
        self.epoch = self.step_in_epoch = self.step = 0
        self.best_metric = -math.inf
        self.nonfinite_total = 0
        self.accum = self._fresh_accum(0)
        self.checksum = 0.0
        self.sampler = ResumableSampler(dataset_len(data.train), info, seed=cfg.seed, shuffle=True)
        self.amp = cfg.amp and info.device.type == "cuda"
        self.loss = LossSettings.from_config(cfg)
        self.last, self.best = out / "last.pt", out / "best.pt"
        self.tb = _TensorBoard(out, cfg.tensorboard and info.is_main)
        self.train_model: torch.nn.Module = self.model
        if info.distributed:
            self.train_model = torch.nn.parallel.DistributedDataParallel(
                self.model, device_ids=[info.device.index] if info.device.type == "cuda" else None
            )

    @staticmethod
    def _fresh_accum(consecutive: int) -> dict[str, Any]:
        return {"loss": 0.0, "n": 0, "nonfinite": 0, "consecutive": consecutive, "seconds": 0.0}

    # -- checkpoints ---------------------------------------------------------------------
    def restore(self, ckpt: Mapping[str, Any]) -> None:
        """Continue exactly where ``ckpt`` stopped."""
        self.model.load_state_dict(ckpt["model"])
        self.optimizer.load_state_dict(ckpt["optimizer"])
        self.scheduler.load_state_dict(ckpt["scheduler"])
        self.history = list(ckpt["history"])
        self.epoch, self.step_in_epoch, self.step = int(ckpt["epoch"]), int(ckpt["step_in_epoch"]), int(ckpt["step"])
        self.best_metric = float(ckpt["best_metric"])
        self.nonfinite_total = int(ckpt["nonfinite_total"])
        self.accum = dict(ckpt["epoch_accum"])
        set_rng_state(ckpt["rng"])

    def state(self) -> dict[str, Any]:
        """Everything a checkpoint holds, at the current position."""
        return {
            "model": self.model.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "scheduler": self.scheduler.state_dict(),
            "rng": rng_state(),
            "epoch": self.epoch,
            "step_in_epoch": self.step_in_epoch,
            "step": self.step,
            "config": self.cfg.to_dict(),
            "representation": self.rep.label,
            "representation_blocks": [list(b) for b in self.rep.blocks],
            "representation_settings": self.rep.settings,
            "model_spec": self.spec.to_dict(),
            "classes": [class_to_record(c) for c in self.data.classes],
            "object_class": {str(k): class_to_record(v) for k, v in self.data.object_class.items()},
            "data_meta": self.data.meta,
            "history": self.history,
            "best_metric": self.best_metric,
            "nonfinite_total": self.nonfinite_total,
            "epoch_accum": dict(self.accum),
            "world_size": self.info.world_size,
        }

    def announce(self, threads: str) -> None:
        """config.json and the first log lines (rank 0)."""
        if not self.info.is_main:
            return
        cfg, data, info = self.cfg, self.data, self.info
        atomic_write_text(self.out / "config.json", json.dumps(cfg.to_dict(), indent=2) + "\n")
        n_val = dataset_len(data.val) if data.val is not None else 0
        procs = f" x {info.world_size} processes ({info.backend})" if info.distributed else ""
        print(f"sarr-viz train: {self.rep.label}, scope {cfg.scope}, {dataset_len(data.train)} training / {n_val} validation "
              f"samples, {self.spec.describe()}, {count_parameters(self.model):,} parameters, {info.device}{procs}", file=sys.stderr)
        auto = " (auto)" if cfg.workers < 0 else ""
        print(f"sarr-viz train: {threads}, {self.workers} data-loader worker{'s' if self.workers != 1 else ''}{auto}"
              + (" per process" if info.distributed else ""), file=sys.stderr)

    # -- one step ------------------------------------------------------------------------
    def _step(self, batch: Mapping[str, Any], stop: _StopFlag) -> _Step:
        """One step; a stop signal during its forward or backward pass (one process) abandons
        it: the model is as before it, ``last.pt`` is written and :class:`TrainingInterrupted` raised."""
        # Batch-norm statistics change in the forward pass: keep a copy so that a skipped
        # (non-finite or abandoned) step leaves no trace in the model.
        if stop.signum is not None and self.info.world_size == 1:
            raise self._interrupted(stop)  # a signal between steps: none more
        saved_buffers = [b.detach().clone() for b in self.model.buffers()]
        try:
            stop.abandonable = self.info.world_size == 1 and stop.signum is None
            return self._step_parts(batch, stop, saved_buffers)
        except _StopNow:
            self._undo(saved_buffers)
            raise self._interrupted(stop) from None
        finally:
            stop.abandonable = False

    def _undo(self, saved_buffers: list[torch.Tensor]) -> None:
        """Forget a step: no gradients, the batch-norm statistics from before it."""
        self.optimizer.zero_grad(set_to_none=True)
        with torch.no_grad():
            for b, v in zip(self.model.buffers(), saved_buffers):
                b.copy_(v)

    def _step_parts(self, batch: Mapping[str, Any], stop: _StopFlag, saved_buffers: list[torch.Tensor]) -> _Step:
        """Forward, backward and (unless a rank saw a non-finite value) the optimiser step."""
        model, info = self.model, self.info
        x = batch["image"].to(info.device, non_blocking=True)
        obj = batch["obj_id"].numpy()
        _, gt_idx = batch_classes(obj, self.data.object_class, self.data.classes)
        target = encode_targets(self.rep, batch["R"], gt_idx, self.data.classes).to(info.device, torch.float32)
        with torch.autocast(device_type=info.device.type, dtype=torch.bfloat16, enabled=self.amp):
            rot, logits = self.train_model(x)
        rot = class_outputs(rot.float(), gt_idx, len(self.data.classes), uses_class_heads(self.rep, self.cfg.class_heads))
        loss = batch_loss(self.rep, rot, logits, target, gt_idx, self.loss, classes=self.data.classes)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        grad_norm = torch.nn.utils.clip_grad_norm_(model.parameters(), float("inf"))
        # One collective per step: the global loss, sample count, finiteness and stop
        # request, so every rank takes the same decision.
        local_ok = bool(torch.isfinite(loss).item() and torch.isfinite(grad_norm).item())
        stats = all_reduce_sum(torch.tensor([
            float(loss.item()) if local_ok else 0.0, float(len(obj)), 0.0 if local_ok else 1.0,
            1.0 if stop.signum is not None else 0.0,
        ], dtype=torch.float64), info)
        stop.abandonable = False  # from here on the step completes
        result = _Step(float(stats[0]), int(stats[1]), stats[2].item() == 0, stats[3].item() > 0)
        if result.ok:
            self.optimizer.step()
        else:
            self._undo(saved_buffers)
        return result

    def _count(self, st: _Step, seconds: float) -> None:
        a = self.accum
        if st.ok:
            a["loss"] += st.loss_sum
            a["n"] += st.samples
            a["consecutive"] = 0
        else:
            a["nonfinite"] += 1
            a["consecutive"] += 1
            self.nonfinite_total += 1
        self.step += 1
        self.step_in_epoch += 1
        a["seconds"] += seconds
        if a["consecutive"] >= self.cfg.max_nonfinite:
            raise TrainingError(
                f"the loss or its gradient was non-finite for {a['consecutive']} steps in a row "
                f"(epoch {self.epoch + 1}, step {self.step}); stopped instead of training on garbage. "
                f"Lower lr (now {self.optimizer.param_groups[0]['lr']:g}) or check the data; "
                f"max_nonfinite sets the limit"
            )

    def _interrupted(self, stop: _StopFlag) -> TrainingInterrupted:
        if self.info.is_main:
            save_checkpoint(self.last, self.state())
        signum = stop.signum or signal.SIGTERM
        return TrainingInterrupted(
            f"stopped by signal {signal.Signals(signum).name} at epoch {self.epoch + 1}, step {self.step}; "
            f"{self.last} holds the position: run again with --resume to continue",
            128 + int(signum),
        )

    # -- one epoch -----------------------------------------------------------------------
    def train_epoch(self, stop: _StopFlag) -> None:
        """The rest of the current epoch, from ``step_in_epoch``."""
        from tqdm import tqdm

        cfg, info = self.cfg, self.info
        self.sampler.set_position(self.epoch, self.step_in_epoch * cfg.batch_size)
        # The generator fixes worker seeds per epoch (augmentation stays reproducible).
        gen = torch.Generator().manual_seed(cfg.seed * 1000003 + self.epoch)
        loader = DataLoader(self.data.train, batch_size=cfg.batch_size, sampler=self.sampler, num_workers=self.workers,
                            generator=gen, drop_last=False, pin_memory=info.device.type == "cuda", persistent_workers=False)
        steps_per_epoch = math.ceil(self.sampler.num_samples / cfg.batch_size)
        self.train_model.train()
        bar = tqdm(total=steps_per_epoch, initial=self.step_in_epoch, desc=f"epoch {self.epoch + 1}/{cfg.epochs}",
                   disable=not (cfg.progress and info.is_main), unit="step", leave=False, dynamic_ncols=True)
        # Throughput counts the wait for data as well as the step itself.
        t0 = time.perf_counter()
        try:
            for batch in loader:
                st = self._step(batch, stop)
                t1 = time.perf_counter()
                self._count(st, t1 - t0)
                t0 = t1
                a = self.accum
                sps = a["n"] / a["seconds"] if a["seconds"] > 0 else 0.0
                bar.set_postfix(loss=f"{a['loss'] / max(1, a['n']):.4f}", samples_s=f"{sps:.0f}", skipped=a["nonfinite"], refresh=False)
                bar.update(1)
                if st.stop:
                    raise self._interrupted(stop)
                if cfg.checkpoint_every and self.step % cfg.checkpoint_every == 0 and self.step_in_epoch < steps_per_epoch and info.is_main:
                    save_checkpoint(self.last, self.state())
        finally:
            bar.close()

    def _validate(self, rec: dict[str, Any]) -> float:
        """Validation on rank 0 (adds its figures to ``rec``); the loss, the same on every rank."""
        data, info = self.data, self.info
        val_loss = math.nan
        if info.is_main and data.val is not None and dataset_len(data.val):
            vloader = DataLoader(data.val, batch_size=max(self.cfg.batch_size, 32), shuffle=False, num_workers=self.workers)
            inf = run_inference(self.model, vloader, self.rep, data.classes, data.object_class, info.device,
                                use_class_head=self.cfg.scope == "dataset*", loss=self.loss, amp=self.amp, desc="validate",
                                class_heads=self.cfg.class_heads)
            scores = score_inference(inf, data.object_class)
            val_loss = inf.loss_mean
            rec.update(val_loss=val_loss, val_ar_c=scores["ar_c"], val_ar_s=scores["ar_s"], val_class_acc=inf.class_accuracy)
        return float(all_reduce_sum(torch.tensor([val_loss if info.is_main else 0.0], dtype=torch.float64), info)[0])

    def end_epoch(self, t_epoch: float) -> None:
        """Validate, step the scheduler, check the replicas agree, checkpoint and log."""
        a = self.accum
        if a["nonfinite"] and 2 * a["nonfinite"] >= self.step_in_epoch:  # half the steps or more
            raise TrainingError(
                f"{a['nonfinite']} of the {self.step_in_epoch} steps of epoch {self.epoch + 1} had a non-finite loss or "
                f"gradient (skipped); stopped instead of reporting a run that did not train. Lower lr "
                f"(now {self.optimizer.param_groups[0]['lr']:g}) or check the data"
            )
        train_loss = a["loss"] / max(1, a["n"])
        rec: dict[str, Any] = {
            "epoch": self.epoch + 1,
            "step": self.step,
            "lr": self.optimizer.param_groups[0]["lr"],
            "train_loss": train_loss,
            "nonfinite_skipped": a["nonfinite"],
            "samples_per_s": a["n"] / a["seconds"] if a["seconds"] > 0 else None,
        }
        val_loss = self._validate(rec)
        rec["epoch_s"] = time.perf_counter() - t_epoch
        self.scheduler.step(val_loss if math.isfinite(val_loss) else train_loss)
        self.checksum = check_in_sync(self.model, self.info)
        self.history.append(rec)
        score = _selection_score(rec, self.cfg.best_metric, train_loss)
        improved = score > self.best_metric
        if improved:
            self.best_metric = score
        self.epoch += 1
        self.step_in_epoch = 0
        self.accum = self._fresh_accum(a["consecutive"])
        if self.info.is_main:
            st = self.state()
            save_checkpoint(self.last, st)
            if improved:
                save_checkpoint(self.best, st)
            _write_logs(self.out, self.history)
            self.tb.log(rec)
            print(_epoch_message(rec, self.cfg.epochs), file=sys.stderr)

    def finish(self) -> TrainResult:
        """The summary file (rank 0) and the result."""
        self.tb.close()
        if self.info.is_main:
            if not self.best.exists():  # resumed after the last epoch: keep the files consistent
                save_checkpoint(self.best, self.state())
            h = self.history
            write_json(self.out / "summary.json", {
                "epochs": self.epoch,
                "steps": self.step,
                "best_val_ar_c": self.best_metric if h and h[-1].get("val_ar_c") is not None and self.cfg.best_metric == "ar_c" else None,
                "best_metric": self.cfg.best_metric,
                "best_value": self.best_metric if h and h[-1].get(f"val_{self.cfg.best_metric}") is not None else None,
                "final": h[-1] if h else None,
                "nonfinite_skipped": self.nonfinite_total,
                "world_size": self.info.world_size,
                "checksum": self.checksum,
                "representation": self.rep.label,
                "scope": self.cfg.scope,
            })
        return TrainResult(self.out, self.last, self.best, self.history, self.best_metric, self.step, self.nonfinite_total,
                           self.info.world_size, self.checksum, self.info.rank)


def _memory_of(device: torch.device) -> int:
    """Bytes free for this run on ``device`` (the GPU's free memory, else the machine's)."""
    if device.type == "cuda":
        return int(torch.cuda.mem_get_info(device)[0])
    return available_memory_bytes()


def _check_fits(cfg: TrainConfig, spec: ModelSpec, info: DistInfo) -> None:
    """Refuse a network that does not fit in memory (``stages``, ``width``, ``input_size``), before any file.

    Raises:
        InputError: one line with the estimate, what is free, and the largest ``stages`` and
            ``width`` that fit with the other settings as given.
    """
    free = int(_MEMORY_SHARE * _memory_of(info.device))
    params, need = training_memory(spec, cfg.input_size, cfg.batch_size)
    if need <= free:
        return

    def fits(**change: int) -> bool:
        size = change.pop("input_size", cfg.input_size)
        return training_memory(dataclasses.replace(spec, **change), size, cfg.batch_size)[1] <= free  # type: ignore[arg-type]

    hints = [f"{key} = {best}" for key, now in (("stages", spec.stages), ("width", spec.width), ("input_size", cfg.input_size))
             if (best := _largest(now, lambda v, k=key: fits(**{k: v})))]
    raise InputError(
        f"stages = {spec.stages}, width = {spec.width}, input_size = {cfg.input_size}, batch_size = {cfg.batch_size}: "
        f"the network has {params:,} parameters and training needs about {need / 2**30:.3g} GiB, "
        f"over the {free / 2**30:.3g} GiB free on {info.device}; "
        + (f"with the other settings as given, at most {' or '.join(hints)} fit" if hints else "nothing this size fits")
    )


_MEMORY_SHARE = 0.8  # of the free memory a run may plan to use


def _largest(now: int, fits: Any) -> int:
    """The largest ``v`` in ``[1, now)`` with ``fits(v)`` (memory grows with each setting: bisection), 0 if none."""
    lo, hi = 0, now  # fits(lo) (or lo = 0), not fits(hi)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if fits(mid) else (lo, mid)
    return lo


def train(cfg: TrainConfig, data: TrainData | None = None, resume: bool | str = False) -> TrainResult:
    """Train one network as configured.

    Args:
        cfg: a validated :class:`~sarr_viz.train.config.TrainConfig`.
        data: the samples (default: built from ``cfg.dataset``).
        resume: continue from ``cfg.out/last.pt`` (True) or from the given checkpoint path.

    Returns:
        :class:`TrainResult`.  Under torchrun every rank returns once all ranks have
        finished (a final barrier); only rank 0's run wrote files.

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
    budget = cpu_budget(local_processes())
    ckpt = _resume_checkpoint(cfg, resume)
    if cfg.dataset:  # checkpoints name the dataset wherever predict runs from
        cfg = cfg.replace(dataset=str(Path(cfg.dataset).resolve()))
    if data is None:
        _check_fits(cfg, ModelSpec(cfg.backbone, 1, cfg.width, cfg.depth, cfg.stages, 1, 0), info)  # before reading images
        data = train_data_from_config(cfg)
        if cfg.cache_data:
            data = cache_in_memory(data, progress=cfg.progress and info.is_main)
    _check_data(cfg, data)
    rep = cfg.rep.bind(data.classes)
    spec = ModelSpec(cfg.backbone, data.in_channels, cfg.width, cfg.depth, cfg.stages,
                     rep.size * (len(data.classes) if uses_class_heads(rep, cfg.class_heads) else 1),
                     len(data.classes) if cfg.scope == "dataset*" else 0)
    if ckpt is not None:
        _check_resume_config(cfg, ckpt, spec)
    _check_fits(cfg, spec, info)
    out = _prepare_out(cfg, bool(resume), info)
    workers = loader_workers(cfg.workers, data, budget)
    threads = apply_cpu_threads(cfg.threads, budget, reserve=workers)
    run = _Run(cfg, data, spec, info, out, workers)
    if ckpt is not None:
        run.restore(ckpt)
    run.announce(threads)
    with _catch_stop_signals() as stop:
        while run.epoch < cfg.epochs:
            t_epoch = time.perf_counter()
            run.train_epoch(stop)
            run.end_epoch(t_epoch)
    return run.finish()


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
