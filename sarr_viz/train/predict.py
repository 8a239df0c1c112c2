"""``sarr-viz predict``: a trained checkpoint + a BOP split -> a BOP results CSV.

Each instance's network output is normalised and decoded by the checkpoint's
representation with its symmetry class (canonic rotations for SARR and the ``|C`` forms;
for the ``dataset*`` scope the class head's prediction picks the kappa or group; harmonic
and the ``|min`` forms give some member of the pose's class, which is canonicalized where
the class has a kappa whose fold is valid on SO(3), so that AR_C scores it), the translation
is the ground truth's (as the paper scores rotations), and the file is written with
:func:`sarr_viz.io.bop.write_results`, so ``sarr-viz eval`` scores it and ``sarr-viz
serve`` overlays it.  ``dataset*`` runs add the columns ``pred_sym_cls`` (the predicted
class), ``gt_sym_cls`` (the object's class in the class map) and ``sym_cls_predicted``
(1: the predicted class, not the object's, chose the kappa for decoding).

:func:`run_inference` is also the trainer's validation pass, and :func:`score_inference` its
AR_C / AR_S: one code path scores both.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
import torch

from ..errors import InputError
from ..evaluate import evaluate
from ..io.atomic import check_writable
from ..io.bop import PoseTable, write_results
from ..mapping import ClassMap, ObjectClass, canonicalize_where_valid
from .checkpoint import load_checkpoint, model_from_checkpoint
from .data import build_data_for_checkpoint
from .distributed import apply_cpu_threads, want_cuda
from .losses import LossSettings, batch_classes, batch_loss, class_outputs, encode_targets, sample_classes, uses_class_heads

__all__ = ["Inference", "run_inference", "score_inference", "predict", "PredictResult"]


@dataclass
class Inference:
    """Decoded network outputs of a pass over a dataset, in loader order.

    Attributes:
        scene_id, im_id, obj_id: ``(N,)`` int64 keys.
        R: ``(N, 3, 3)`` decoded rotations (float64).
        R_gt: ``(N, 3, 3)`` ground-truth rotations as loaded (raw, not canonic).
        t_gt: ``(N, 3)`` ground-truth translations in mm (nan where the data has none).
        gt_class: ``(N,)`` index into ``classes`` of each object's class.
        pred_class: ``(N,)`` class-head prediction (None without a class head).
        class_prob: ``(N,)`` softmax probability of the predicted class (1 without a head).
        time_s: ``(N,)`` network + decoding seconds per image.
        loss_sum: sum of the per-sample training losses (rotation + weighted class loss).
    """

    scene_id: np.ndarray
    im_id: np.ndarray
    obj_id: np.ndarray
    R: np.ndarray
    R_gt: np.ndarray
    t_gt: np.ndarray
    gt_class: np.ndarray
    pred_class: np.ndarray | None
    class_prob: np.ndarray
    time_s: np.ndarray
    loss_sum: float = 0.0
    classes: tuple[ObjectClass, ...] = field(default=())

    def __len__(self) -> int:
        return int(len(self.obj_id))

    @property
    def loss_mean(self) -> float:
        return self.loss_sum / max(1, len(self))

    @property
    def class_accuracy(self) -> float | None:
        if self.pred_class is None or len(self) == 0:
            return None
        return float(np.mean(self.pred_class == self.gt_class))

    def prediction_table(self) -> PoseTable:
        """The predictions as a BOP table (score: class probability; time: s/image)."""
        return PoseTable(
            scene_id=self.scene_id,
            im_id=self.im_id,
            obj_id=self.obj_id,
            R=self.R,
            score=self.class_prob,
            t=self.t_gt,
            time=self.time_s,
        )

    def ground_truth_table(self) -> PoseTable:
        """The ground truth as a BOP table (raw rotations; canonicalize to score AR_C)."""
        return PoseTable(scene_id=self.scene_id, im_id=self.im_id, obj_id=self.obj_id, R=self.R_gt, score=np.ones(len(self)), t=self.t_gt)

    def canonic_ground_truth_table(self) -> PoseTable:
        """The ground truth with each rotation canonicalized by its object's class where that
        class has a kappa whose fold is valid on SO(3) (what AR_C is scored against, like the
        authors' canonic T-LESS files); other rows raw, so that ``d_G`` stays right."""
        R = canonicalize_where_valid(self.R_gt, [self.classes[i] for i in self.gt_class.tolist()])
        return self.ground_truth_table().replace(R=R)

    def extra_columns(self) -> dict[str, list[str]]:
        """The ``dataset*`` columns (empty without a class head)."""
        if self.pred_class is None:
            return {}
        names = [c.short_name for c in self.classes]
        return {
            "pred_sym_cls": [names[i] for i in self.pred_class.tolist()],
            "gt_sym_cls": [names[i] for i in self.gt_class.tolist()],
            "sym_cls_predicted": ["1"] * len(self),
        }


_KEYS = ("scene_id", "im_id", "obj_id", "R", "R_gt", "t", "gt", "pred", "prob", "time")


def _infer_batch(model: torch.nn.Module, batch: Mapping[str, Any], rep: Any, classes: Sequence[ObjectClass],
                 object_class: Mapping[int, ObjectClass], device: torch.device, use_class_head: bool,
                 loss: LossSettings | None, amp: bool, class_heads: bool = False) -> tuple[dict[str, np.ndarray], float]:
    """One batch: forward, decode (with the class head's class where asked; with per-class
    output blocks, that class's block), the summed loss."""
    t0 = time.perf_counter()
    x = batch["image"].to(device, non_blocking=True)
    with torch.autocast(device_type=device.type, dtype=torch.bfloat16, enabled=amp and device.type == "cuda"):
        rot, logits = model(x)
    rot = rot.float().cpu().double()
    obj = batch["obj_id"].numpy().astype(np.int64)
    _, gt_idx = batch_classes(obj, object_class, classes)
    pred_idx: np.ndarray | None = None
    prob = np.ones(len(obj))
    decode_idx = gt_idx
    if use_class_head and logits is not None:
        probs = torch.softmax(logits.float(), -1).cpu()
        pred_idx = probs.argmax(-1).numpy()
        prob = probs.max(-1).values.double().numpy()
        decode_idx = pred_idx
    syms = sample_classes(classes, decode_idx)
    per_class = uses_class_heads(rep, class_heads)
    R = rep.decode(class_outputs(rot, decode_idx, len(classes), per_class), syms if rep.needs_symmetry else None).numpy()
    if rep.symmetric:
        R = canonicalize_where_valid(R, syms)
    dt = (time.perf_counter() - t0) / max(1, len(obj))
    R_gt = batch["R"].double()
    loss_sum = 0.0
    if loss is not None:
        target = encode_targets(rep, R_gt, gt_idx, classes)
        cpu_logits = logits.float().cpu() if logits is not None else None
        loss_sum = float(batch_loss(rep, class_outputs(rot, gt_idx, len(classes), per_class), cpu_logits, target, gt_idx, loss,
                                    reduction="sum", classes=classes))
    t = batch.get("t")
    out = {
        "scene_id": batch["scene_id"].numpy().astype(np.int64),
        "im_id": batch["im_id"].numpy().astype(np.int64),
        "obj_id": obj,
        "R": R,
        "R_gt": R_gt.numpy(),
        "t": np.asarray(t, dtype=np.float64).reshape(-1, 3) if t is not None else np.full((len(obj), 3), np.nan),
        "gt": gt_idx,
        "pred": pred_idx if pred_idx is not None else np.zeros(0, np.int64),
        "prob": prob,
        "time": np.full(len(obj), dt),
    }
    return out, loss_sum


@torch.no_grad()
def run_inference(
    model: torch.nn.Module,
    loader: Iterable[Mapping[str, Any]],
    rep: Any,
    classes: Sequence[ObjectClass],
    object_class: Mapping[int, ObjectClass],
    device: torch.device,
    use_class_head: bool = False,
    loss: LossSettings | None = None,
    amp: bool = False,
    progress: bool = False,
    desc: str = "predict",
    class_heads: bool = False,
) -> Inference:
    """Run ``model`` over ``loader`` and decode every output.

    Args:
        model: a :class:`~sarr_viz.train.model.PoseRegressor` (put in eval mode here).
        loader: batches (dicts) with ``image (B,C,H,W)``, ``R (B,3,3)``, ``obj_id``,
            ``scene_id``, ``im_id`` and optionally ``t (B,3)`` mm.
        rep: the :class:`~sarr_viz.representations.Representation`.
        classes: the class-head order (the classes the network was trained on).
        object_class: obj_id -> class.
        device: where to run.
        use_class_head: decode with the class head's prediction (``dataset*``).
        loss: also sum the training loss with these settings (None: no loss).
        amp: bfloat16 autocast on CUDA.
        progress: show a tqdm bar.
        class_heads: the network has one rotation output block per class (the config's
            ``class_heads``).

    Returns:
        :class:`Inference`.
    """
    from tqdm import tqdm

    model.eval()
    classes = tuple(classes)
    out: dict[str, list[np.ndarray]] = {k: [] for k in _KEYS}
    loss_sum = 0.0
    for batch in tqdm(loader, desc=desc, leave=False, disable=not progress, unit="batch"):
        part, batch_sum = _infer_batch(model, batch, rep, classes, object_class, device, use_class_head, loss, amp, class_heads)
        loss_sum += batch_sum
        for k in _KEYS:
            out[k].append(part[k])

    def cat(k: str, shape: tuple[int, ...] = (), dtype: Any = np.float64) -> np.ndarray:
        return np.concatenate(out[k]) if out[k] else np.zeros((0, *shape), dtype)

    return Inference(
        scene_id=cat("scene_id", dtype=np.int64),
        im_id=cat("im_id", dtype=np.int64),
        obj_id=cat("obj_id", dtype=np.int64),
        R=cat("R", (3, 3)),
        R_gt=cat("R_gt", (3, 3)),
        t_gt=cat("t", (3,)),
        gt_class=cat("gt", dtype=np.int64),
        pred_class=cat("pred", dtype=np.int64) if use_class_head else None,
        class_prob=cat("prob"),
        time_s=cat("time"),
        loss_sum=loss_sum,
        classes=classes,
    )


def score_inference(inf: Inference, object_class: Mapping[int, ObjectClass]) -> dict[str, float]:
    """AR_C (against the canonic ground truth) and AR_S of an inference pass, SiSo, in percent."""
    if len(inf) == 0:
        return {"ar_c": math.nan, "ar_s": math.nan}
    cmap = ClassMap(dict(object_class), None, "training classes")
    res = evaluate(inf.canonic_ground_truth_table(), inf.prediction_table(), cmap, task="siso")
    siso = res["siso"]
    return {"ar_c": float(siso.ar_c), "ar_s": float(siso.ar_s if siso.ar_s is not None else math.nan)}


@dataclass
class PredictResult:
    """What :func:`predict` wrote: the CSV path, the rows and (when asked) the scores."""

    path: Path
    table: PoseTable
    inference: Inference
    class_accuracy: float | None = None


def _check_outputs(out: str | os.PathLike, gt_out: str | os.PathLike | None) -> None:
    """Refuse outputs that cannot be written before any work (so a failure leaves nothing)."""
    targets = [Path(out)] + ([Path(gt_out)] if gt_out is not None else [])
    for p in targets:
        if p.is_dir():
            raise InputError(f"cannot write {p}: it is a folder")
        check_writable(p)
    if len(targets) == 2 and targets[0].resolve() == targets[1].resolve():
        raise InputError(f"--out and --gt-out are the same file ({targets[0]})")


def predict(
    checkpoints: str | os.PathLike | Sequence[str | os.PathLike],
    dataset: str | os.PathLike | None = None,
    split: str = "test",
    out: str | os.PathLike = "predictions.csv",
    gt_out: str | os.PathLike | None = None,
    batch_size: int = 32,
    device: str = "auto",
    workers: int = 0,
    progress: bool = True,
    threads: int = 0,
) -> PredictResult:
    """Predict every instance of a BOP split with one or more checkpoints; write the CSV.

    Args:
        checkpoints: one checkpoint, or several (e.g. one per object for the object scope:
            each predicts the instances of the objects it was trained on; an object covered
            by two checkpoints is an error).
        dataset: BOP dataset root (default: the one each checkpoint was trained on).
        split: split folder to predict.
        out: the results CSV (written atomically).
        gt_out: also write the split's canonic ground truth as a BOP CSV (for ``sarr-viz eval``).
        batch_size, device, workers, progress: inference settings.
        threads: torch CPU threads (0: from the free cores, see :mod:`sarr_viz.resources`).

    Returns:
        :class:`PredictResult`.

    Raises:
        InputError: bad batch size or workers, an output that cannot be written (checked
            before anything runs), unreadable checkpoint, a dataset without the
            checkpoint's objects, two checkpoints claiming one object.
    """
    paths = [checkpoints] if isinstance(checkpoints, (str, os.PathLike)) else list(checkpoints)
    if not paths:
        raise InputError("predict needs at least one checkpoint")
    if isinstance(batch_size, bool) or int(batch_size) < 1:
        raise InputError(f"--batch-size must be at least 1, got {batch_size}")
    if int(workers) < 0:
        raise InputError(f"--workers must be >= 0, got {workers}")
    if int(threads) < 0:
        raise InputError(f"threads must be >= 0, got {threads}")
    _check_outputs(out, gt_out)
    apply_cpu_threads(threads)
    dev = torch.device("cuda") if want_cuda(device) else torch.device("cpu")
    parts: list[Inference] = []
    claimed: dict[int, str] = {}
    for p in paths:
        ckpt = load_checkpoint(p, map_location="cpu")
        model, rep, classes, object_class, cfg = model_from_checkpoint(ckpt)
        model.to(dev)
        loader = build_data_for_checkpoint(ckpt, dataset, split, int(batch_size), int(workers))
        inf = run_inference(model, loader, rep, classes, object_class, dev, use_class_head=cfg.scope == "dataset*",
                            progress=progress, desc=f"predict {Path(p).name}", class_heads=cfg.class_heads)
        for oid in np.unique(inf.obj_id).tolist():
            if oid in claimed:
                raise InputError(f"{p}: object {oid} is also predicted by {claimed[oid]}; give each object to one checkpoint")
            claimed[int(oid)] = str(p)
        parts.append(inf)
    inf = parts[0] if len(parts) == 1 else _concat(parts)
    table = inf.prediction_table()
    write_results(out, table, extra_columns=inf.extra_columns() or None)
    if gt_out is not None:
        try:
            write_results(gt_out, inf.canonic_ground_truth_table())
        except BaseException:  # a late failure (disk full...) leaves no half of the pair behind
            Path(out).unlink(missing_ok=True)
            raise
    return PredictResult(Path(out), table, inf, inf.class_accuracy)


def _concat(parts: Sequence[Inference]) -> Inference:
    heads = {p.pred_class is None for p in parts}
    if len(heads) > 1:
        raise InputError("cannot combine dataset* checkpoints (with a class head) and others in one prediction file")
    classes: list[ObjectClass] = []
    for p in parts:
        for c in p.classes:
            if c not in classes:
                classes.append(c)

    def remap(p: Inference, idx: np.ndarray) -> np.ndarray:
        return np.array([classes.index(p.classes[i]) for i in idx.tolist()], dtype=np.int64)

    return Inference(
        scene_id=np.concatenate([p.scene_id for p in parts]),
        im_id=np.concatenate([p.im_id for p in parts]),
        obj_id=np.concatenate([p.obj_id for p in parts]),
        R=np.concatenate([p.R for p in parts]),
        R_gt=np.concatenate([p.R_gt for p in parts]),
        t_gt=np.concatenate([p.t_gt for p in parts]),
        gt_class=np.concatenate([remap(p, p.gt_class) for p in parts]),
        pred_class=None if parts[0].pred_class is None else np.concatenate([remap(p, p.pred_class) for p in parts if p.pred_class is not None]),
        class_prob=np.concatenate([p.class_prob for p in parts]),
        time_s=np.concatenate([p.time_s for p in parts]),
        loss_sum=sum(p.loss_sum for p in parts),
        classes=tuple(classes),
    )
