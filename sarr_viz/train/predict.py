"""``sarr-viz predict``: a trained checkpoint + a BOP split -> a BOP results CSV.

Each instance's network output is normalised and decoded by the checkpoint's
representation with its symmetry class (canonic rotations for SARR and the ``|C`` forms;
for the ``dataset*`` scope the class head's prediction picks the kappa), the translation
is the ground truth's (as the paper scores rotations), and the file is written with
:func:`sarr_viz.io.bop.write_results`, so ``sarr-viz eval`` scores it and ``sarr-viz
serve`` overlays it.  ``dataset*`` runs add the columns ``pred_sym_cls`` (the predicted
class), ``gt_sym_cls`` (the object's class in the class map) and ``sym_cls_predicted``
(1: the predicted class, not the object's, chose the kappa for decoding).

:func:`run_inference` is also the trainer's validation pass: one code path scores both.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
import torch

from ..errors import InputError
from ..io.bop import PoseTable, write_results
from ..symmetry import SymmetryClass

__all__ = ["Inference", "run_inference", "predict", "PredictResult", "kappa_array"]


def kappa_array(classes: Sequence[SymmetryClass]) -> np.ndarray:
    """``(B, 3)`` float kappa (``inf`` entries) of a list of classes."""
    return np.array([c.kappa for c in classes], dtype=np.float64).reshape(-1, 3)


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
    classes: tuple[SymmetryClass, ...] = field(default=())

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
        """The ground truth with each rotation canonicalized by its object's class (what
        AR_C is scored against, like the authors' canonic T-LESS files)."""
        import warnings

        from ..sarr import canonicalize

        R = self.R_gt.copy()
        for ci, c in enumerate(self.classes):
            rows = self.gt_class == ci
            if rows.any():
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", RuntimeWarning)
                    R[rows] = canonicalize(self.R_gt[rows], c.kappa)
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


def _focal(logits: torch.Tensor, target: torch.Tensor, gamma: float) -> torch.Tensor:
    """Per-sample focal loss ``-(1 - p_t)^gamma log p_t`` (gamma 0: cross-entropy)."""
    logp = torch.log_softmax(logits.float(), dim=-1).gather(1, target[:, None]).squeeze(1)
    if gamma == 0:
        return -logp
    return -((1.0 - logp.exp()).clamp_min(0.0) ** gamma) * logp


def class_loss(logits: torch.Tensor, target: torch.Tensor, kind: str, gamma: float) -> torch.Tensor:
    """Per-sample loss of the symmetry-class head: ``"focal"`` (the paper) or ``"ce"``."""
    return _focal(logits, target, gamma if kind == "focal" else 0.0)


def batch_classes(obj_ids: Iterable[int], object_class: Mapping[int, SymmetryClass], classes: Sequence[SymmetryClass]) -> tuple[list[SymmetryClass], np.ndarray]:
    """Each sample's class and its index in ``classes`` (the class-head order)."""
    index = {c: i for i, c in enumerate(classes)}
    cls = [object_class[int(o)] for o in obj_ids]
    return cls, np.array([index[c] for c in cls], dtype=np.int64)


@torch.no_grad()
def run_inference(
    model: torch.nn.Module,
    loader: Iterable[Mapping[str, Any]],
    rep: Any,
    classes: Sequence[SymmetryClass],
    object_class: Mapping[int, SymmetryClass],
    device: torch.device,
    use_class_head: bool = False,
    loss_cfg: Mapping[str, Any] | None = None,
    amp: bool = False,
    progress: bool = False,
    desc: str = "predict",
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
        loss_cfg: ``{"reduction", "class_loss", "focal_gamma", "class_loss_weight"}`` to also
            sum the training loss (None: no loss).
        amp: bfloat16 autocast on CUDA.
        progress: show a tqdm bar.

    Returns:
        :class:`Inference`.
    """
    from tqdm import tqdm

    model.eval()
    classes = tuple(classes)
    kappas = kappa_array(classes)
    out: dict[str, list[np.ndarray]] = {k: [] for k in ("scene_id", "im_id", "obj_id", "R", "R_gt", "t", "gt", "pred", "prob", "time")}
    loss_sum = 0.0
    it = tqdm(loader, desc=desc, leave=False, disable=not progress, unit="batch")
    for batch in it:
        t0 = time.perf_counter()
        x = batch["image"].to(device, non_blocking=True)
        with torch.autocast(device_type=device.type, dtype=torch.bfloat16, enabled=amp and device.type == "cuda"):
            rot, logits = model(x)
        rot = rot.float().cpu().double()
        obj = batch["obj_id"].numpy().astype(np.int64)
        cls, gt_idx = batch_classes(obj, object_class, classes)
        if use_class_head and logits is not None:
            probs = torch.softmax(logits.float(), -1).cpu()
            pred_idx = probs.argmax(-1).numpy()
            prob = probs.max(-1).values.double().numpy()
            kappa = kappas[pred_idx]
        else:
            pred_idx = None
            prob = np.ones(len(obj))
            kappa = kappas[gt_idx]
        R = rep.decode(rot, kappa if rep.needs_kappa else None).numpy()
        dt = (time.perf_counter() - t0) / max(1, len(obj))
        R_gt = batch["R"].double()
        if loss_cfg is not None:
            target = rep.encode(R_gt, kappas[gt_idx] if rep.needs_kappa else None)
            loss = rep.loss(rot, target, reduction="sum")
            if logits is not None:
                cl = class_loss(logits.float().cpu(), torch.as_tensor(gt_idx), loss_cfg["class_loss"], loss_cfg["focal_gamma"])
                loss = loss + loss_cfg["class_loss_weight"] * cl.double().sum()
            loss_sum += float(loss)
        out["scene_id"].append(batch["scene_id"].numpy().astype(np.int64))
        out["im_id"].append(batch["im_id"].numpy().astype(np.int64))
        out["obj_id"].append(obj)
        out["R"].append(R)
        out["R_gt"].append(R_gt.numpy())
        t = batch.get("t")
        out["t"].append(np.asarray(t, dtype=np.float64).reshape(-1, 3) if t is not None else np.full((len(obj), 3), np.nan))
        out["gt"].append(gt_idx)
        out["pred"].append(pred_idx if pred_idx is not None else np.zeros(0, np.int64))
        out["prob"].append(prob)
        out["time"].append(np.full(len(obj), dt))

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


@dataclass
class PredictResult:
    """What :func:`predict` wrote: the CSV path, the rows and (when asked) the scores."""

    path: Path
    table: PoseTable
    inference: Inference
    class_accuracy: float | None = None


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

    Returns:
        :class:`PredictResult`.

    Raises:
        InputError: unreadable checkpoint, a dataset without the checkpoint's objects, two
            checkpoints claiming one object.
    """
    from .checkpoint import load_checkpoint
    from .distributed import _want_cuda
    from .loop import build_data_for_checkpoint, model_from_checkpoint

    paths = [checkpoints] if isinstance(checkpoints, (str, os.PathLike)) else list(checkpoints)
    if not paths:
        raise InputError("predict needs at least one checkpoint")
    dev = torch.device("cuda") if _want_cuda(device) else torch.device("cpu")
    parts: list[Inference] = []
    claimed: dict[int, str] = {}
    for p in paths:
        ckpt = load_checkpoint(p, map_location="cpu")
        model, rep, classes, object_class, cfg = model_from_checkpoint(ckpt)
        model.to(dev)
        loader = build_data_for_checkpoint(ckpt, dataset, split, batch_size, workers)
        inf = run_inference(
            model,
            loader,
            rep,
            classes,
            object_class,
            dev,
            use_class_head=cfg.scope == "dataset*",
            progress=progress,
            desc=f"predict {Path(p).name}",
        )
        for oid in np.unique(inf.obj_id).tolist():
            if oid in claimed:
                raise InputError(f"{p}: object {oid} is also predicted by {claimed[oid]}; give each object to one checkpoint")
            claimed[int(oid)] = str(p)
        parts.append(inf)
    inf = parts[0] if len(parts) == 1 else _concat(parts)
    table = inf.prediction_table()
    write_results(out, table, extra_columns=inf.extra_columns() or None)
    if gt_out is not None:
        write_results(gt_out, inf.canonic_ground_truth_table())
    return PredictResult(Path(out), table, inf, inf.class_accuracy)


def _concat(parts: Sequence[Inference]) -> Inference:
    heads = {p.pred_class is None for p in parts}
    if len(heads) > 1:
        raise InputError("cannot combine dataset* checkpoints (with a class head) and others in one prediction file")
    classes: list[SymmetryClass] = []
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
        pred_class=None if parts[0].pred_class is None else np.concatenate([remap(p, p.pred_class) for p in parts]),  # type: ignore[arg-type]
        class_prob=np.concatenate([p.class_prob for p in parts]),
        time_s=np.concatenate([p.time_s for p in parts]),
        loss_sum=sum(p.loss_sum for p in parts),
        classes=tuple(classes),
    )
