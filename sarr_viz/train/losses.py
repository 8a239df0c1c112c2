"""The training objective: targets, the rotation loss and the symmetry-class head's loss.

One home for what the loop optimises and what validation reports (paper appendix C.2):
the representation's loss between the network output and the target encoded from each
sample's ground-truth rotation with its object's class (kappa, or any rotation group for
harmonic and the ``|min`` forms), plus, for the ``dataset*`` scope, ``class_loss_weight``
times the focal (or cross-entropy) loss of the class head.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable, Literal, Mapping, Sequence

import numpy as np
import torch

from ..mapping import ObjectClass

__all__ = ["LossSettings", "batch_classes", "sample_classes", "class_loss", "encode_targets", "batch_loss",
           "uses_class_heads", "class_outputs"]


@dataclass(frozen=True)
class LossSettings:
    """How the per-sample losses combine (the config's ``loss_reduction``, ``class_loss``,
    ``focal_gamma`` and ``class_loss_weight``)."""

    reduction: Literal["sum", "mean"] = "sum"
    class_loss: Literal["focal", "ce"] = "focal"
    focal_gamma: float = 2.0
    class_loss_weight: float = 1.0

    @classmethod
    def from_config(cls, cfg: Any) -> "LossSettings":
        return cls(cfg.loss_reduction, cfg.class_loss, float(cfg.focal_gamma), float(cfg.class_loss_weight))


def sample_classes(classes: Sequence[ObjectClass], idx: np.ndarray) -> list[ObjectClass]:
    """The class of each sample from its ``(B,)`` index into ``classes`` (what representations take per sample)."""
    return [classes[int(i)] for i in idx]


def batch_classes(obj_ids: Iterable[int], object_class: Mapping[int, ObjectClass], classes: Sequence[ObjectClass]) -> tuple[list[ObjectClass], np.ndarray]:
    """Each sample's class and its ``(B,)`` int64 index in ``classes`` (the class-head order)."""
    index = {c: i for i, c in enumerate(classes)}
    cls = [object_class[int(o)] for o in obj_ids]
    return cls, np.array([index[c] for c in cls], dtype=np.int64)


def uses_class_heads(rep: Any, class_heads: bool) -> bool:
    """Whether the network has one rotation output block per class (``class_heads``; harmonic
    always has, one block per class of its own size: see ``Representation.bind``)."""
    return bool(class_heads) and not rep.per_class_blocks


def class_outputs(rot: torch.Tensor, idx: np.ndarray, n_classes: int, per_class: bool) -> torch.Tensor:
    """Each sample's rotation outputs: ``(B, n_classes * size) -> (B, size)``, the block of the
    sample's class ``idx``, where the network has one block per class; else ``rot`` as is."""
    if not per_class:
        return rot
    B = rot.shape[0]
    rows = torch.arange(B, device=rot.device)
    return rot.reshape(B, n_classes, -1)[rows, torch.as_tensor(idx, device=rot.device, dtype=torch.long)]


def _focal(logits: torch.Tensor, target: torch.Tensor, gamma: float) -> torch.Tensor:
    """Per-sample focal loss ``-(1 - p_t)^gamma log p_t`` (gamma 0: cross-entropy)."""
    logp = torch.log_softmax(logits.float(), dim=-1).gather(1, target[:, None]).squeeze(1)
    if gamma == 0:
        return -logp
    return -((1.0 - logp.exp()).clamp_min(0.0) ** gamma) * logp


def class_loss(logits: torch.Tensor, target: torch.Tensor, kind: str, gamma: float) -> torch.Tensor:
    """``(B,)`` per-sample loss of the symmetry-class head: ``"focal"`` (the paper) or ``"ce"``.

    Args:
        logits: ``(B, n_classes)``.
        target: ``(B,)`` int64 class indices.
    """
    return _focal(logits, target, gamma if kind == "focal" else 0.0)


def encode_targets(rep: Any, R: torch.Tensor, gt_idx: np.ndarray, classes: Sequence[ObjectClass]) -> torch.Tensor:
    """``(B, rep.size)`` float64 targets of ``(B, 3, 3)`` rotations, each with its class
    (``classes[gt_idx[i]]``: its kappa or group)."""
    return rep.encode(R.to(torch.float64), sample_classes(classes, gt_idx) if rep.needs_symmetry else None)


def batch_loss(
    rep: Any,
    rot: torch.Tensor,
    logits: torch.Tensor | None,
    target: torch.Tensor,
    gt_idx: np.ndarray,
    settings: LossSettings,
    reduction: Literal["sum", "mean"] | None = None,
    classes: Sequence[ObjectClass] = (),
) -> torch.Tensor:
    """The scalar training loss of a batch.

    Args:
        rep: the :class:`~sarr_viz.representations.Representation`.
        rot: ``(B, rep.size)`` raw network output.
        logits: ``(B, n_classes)`` class-head output, or None.
        target: ``(B, rep.size)`` from :func:`encode_targets` (same device and dtype as ``rot``).
        gt_idx: ``(B,)`` each sample's class index.
        settings: :class:`LossSettings`.
        reduction: overrides ``settings.reduction`` (validation sums).
        classes: the class-head order; the representations that need each sample's symmetry
            in the loss (harmonic, ``|min``) take ``classes[gt_idx]``.

    Returns:
        A 0-d tensor: rotation loss (+ weighted class loss).
    """
    how = reduction or settings.reduction
    sym = sample_classes(classes, gt_idx) if rep.needs_symmetry and rep.form != "canonic" else None
    loss = rep.loss(rot, target, reduction=how, kappa=sym)
    if logits is not None:
        cl = class_loss(logits, torch.as_tensor(gt_idx, device=logits.device), settings.class_loss, settings.focal_gamma)
        cl = cl.to(loss.dtype)
        loss = loss + settings.class_loss_weight * (cl.sum() if how == "sum" else cl.mean())
    return loss
