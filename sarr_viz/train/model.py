"""The rotation regressor: a compact ResNet-style backbone, a rotation head, an optional class head.

No pretrained weights can be downloaded where this runs, so the backbone is written here
and trained from scratch; it is small enough for a CPU and scales with ``width`` and
``depth``.  Any input size works (global average pooling before the heads).

The seam for another backbone: :func:`register_backbone` adds a factory
``factory(in_channels, width, depth, stages) -> nn.Module`` whose module maps
``(B, C, H, W)`` images to ``(B, F)`` features and says ``F`` in its ``out_features``
attribute; ``ModelSpec.backbone`` names it.  :class:`PoseRegressor` and the checkpoints do
not care which backbone it is (the checkpoint records the name and size, and refuses a
mismatch).

Shapes: images ``(B, C, H, W)`` float; ``forward`` returns ``(rot (B, out_dim), logits
(B, n_classes) or None)``.  The rotation output is the raw network output: the
representation normalises and decodes it (:mod:`sarr_viz.representations`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import lru_cache
from typing import Any, Callable

import torch
from torch import nn

from ..errors import InputError

__all__ = [
    "ModelSpec",
    "ResNetBackbone",
    "PoseRegressor",
    "BACKBONES",
    "register_backbone",
    "build_model",
    "count_parameters",
]

BackboneFactory = Callable[[int, int, int, int], nn.Module]
BACKBONES: dict[str, BackboneFactory] = {}


def register_backbone(name: str) -> Callable[[BackboneFactory], BackboneFactory]:
    """Decorator: make ``factory(in_channels, width, depth, stages)`` selectable as ``backbone=name``."""

    def deco(factory: BackboneFactory) -> BackboneFactory:
        BACKBONES[name] = factory
        return factory

    return deco


@dataclass(frozen=True)
class ModelSpec:
    """Everything that fixes the network's parameter shapes (stored in checkpoints).

    Attributes:
        backbone: a name in :data:`BACKBONES` (``"resnet"``).
        in_channels: image channels (1 for depth or gray).
        width: channels of the first stage; stage ``i`` has ``width * 2**i``.
        depth: residual blocks per stage.
        stages: number of stages (each after the first halves the resolution).
        out_dim: rotation outputs (the representation's ``size``).
        n_classes: symmetry-class logits (0: no class head).
    """

    backbone: str = "resnet"
    in_channels: int = 1
    width: int = 32
    depth: int = 2
    stages: int = 4
    out_dim: int = 6
    n_classes: int = 0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def describe(self) -> str:
        return (
            f"{self.backbone} width {self.width} depth {self.depth} stages {self.stages}, "
            f"{self.in_channels} input channel(s), {self.out_dim} rotation outputs"
            + (f", {self.n_classes}-class head" if self.n_classes else "")
        )


class _BasicBlock(nn.Module):
    """Two 3x3 convolutions with batch norm and an identity (or 1x1 projection) shortcut."""

    def __init__(self, c_in: int, c_out: int, stride: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(c_in, c_out, 3, stride=stride, padding=1, bias=False)
        self.bn1 = nn.BatchNorm2d(c_out)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, padding=1, bias=False)
        self.bn2 = nn.BatchNorm2d(c_out)
        self.relu = nn.ReLU(inplace=True)
        self.shortcut: nn.Module = nn.Identity()
        if stride != 1 or c_in != c_out:
            self.shortcut = nn.Sequential(nn.Conv2d(c_in, c_out, 1, stride=stride, bias=False), nn.BatchNorm2d(c_out))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.relu(self.bn1(self.conv1(x)))
        y = self.bn2(self.conv2(y))
        return self.relu(y + self.shortcut(x))


class ResNetBackbone(nn.Module):
    """A compact ResNet: a stride-2 3x3 stem, ``stages`` stages of ``depth`` basic blocks,
    global average pooling.  ``(B, C, H, W) -> (B, width * 2**(stages-1))``; any ``H, W``.
    """

    def __init__(self, in_channels: int = 1, width: int = 32, depth: int = 2, stages: int = 4) -> None:
        super().__init__()
        if width < 1 or depth < 1 or stages < 1 or in_channels < 1:
            raise ValueError(f"width, depth, stages and in_channels must be >= 1, got {width}, {depth}, {stages}, {in_channels}")
        self.stem = nn.Sequential(
            nn.Conv2d(in_channels, width, 3, stride=2, padding=1, bias=False),
            nn.BatchNorm2d(width),
            nn.ReLU(inplace=True),
        )
        blocks: list[nn.Module] = []
        c = width
        for s in range(stages):
            c_out = width * 2**s
            for b in range(depth):
                blocks.append(_BasicBlock(c, c_out, 2 if (b == 0 and s > 0) else 1))
                c = c_out
        self.blocks = nn.Sequential(*blocks)
        self.pool = nn.AdaptiveAvgPool2d(1)
        self.out_features = c
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
        # Zero the last BN of each residual branch: every block starts as the identity,
        # which trains faster and more stably from scratch.
        for m in self.modules():
            if isinstance(m, _BasicBlock):
                nn.init.zeros_(m.bn2.weight)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.ndim != 4:
            raise ValueError(f"expected (B, C, H, W) images, got shape {tuple(x.shape)}")
        return self.pool(self.blocks(self.stem(x))).flatten(1)


@register_backbone("resnet")
def _resnet(in_channels: int, width: int, depth: int, stages: int) -> nn.Module:
    return ResNetBackbone(in_channels, width, depth, stages)


class PoseRegressor(nn.Module):
    """Backbone + linear rotation head (+ linear symmetry-class head for ``dataset*``)."""

    def __init__(self, spec: ModelSpec) -> None:
        super().__init__()
        if spec.backbone not in BACKBONES:
            raise InputError(f"unknown backbone {spec.backbone!r}; known: {', '.join(sorted(BACKBONES))}")
        if spec.out_dim < 1 or spec.n_classes < 0:
            raise ValueError(f"out_dim must be >= 1 and n_classes >= 0, got {spec.out_dim}, {spec.n_classes}")
        self.spec = spec
        self.backbone = BACKBONES[spec.backbone](spec.in_channels, spec.width, spec.depth, spec.stages)
        # A plain attribute the factory sets (nn.Module types attributes as submodules).
        feats = int(getattr(self.backbone, "out_features"))  # noqa: B009
        self.rot_head = nn.Linear(feats, spec.out_dim)
        self.cls_head = nn.Linear(feats, spec.n_classes) if spec.n_classes else None

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        """``(B, C, H, W)`` -> ``(rot (B, out_dim), class logits (B, n_classes) or None)``."""
        if x.ndim != 4 or x.shape[1] != self.spec.in_channels:
            raise ValueError(f"expected (B, {self.spec.in_channels}, H, W) images, got shape {tuple(x.shape)}")
        f = self.backbone(x)
        return self.rot_head(f), (self.cls_head(f) if self.cls_head is not None else None)


def build_model(spec: ModelSpec) -> PoseRegressor:
    """The network for ``spec`` (fresh weights from the current torch RNG)."""
    return PoseRegressor(spec)


def count_parameters(model: nn.Module) -> int:
    return int(sum(p.numel() for p in model.parameters()))


# Bytes of float32 per parameter while training: weights, gradient and Adam's two moments.
_TRAIN_BYTES_PER_PARAM = 16
# Tensors autograd keeps per block output (conv, bn, relu of two convolutions, the sum).
_SAVED_PER_BLOCK = 8


@lru_cache(maxsize=256)
def _meta_parameters(spec: ModelSpec) -> int:
    with torch.device("meta"):
        return count_parameters(PoseRegressor(spec))


def training_memory(spec: ModelSpec, input_size: int, batch_size: int) -> tuple[int, int]:
    """``(parameters, bytes)`` one training process needs for ``spec`` (an estimate, before building it).

    The parameters are counted on torch's meta device (shapes only, no memory); the bytes are
    the weights, gradients and Adam moments (16 per parameter) plus the activations autograd
    keeps for a batch of ``input_size`` x ``input_size`` images (float32).
    """
    params = _meta_parameters(spec)
    side = math.ceil(input_size / 2)  # after the stride-2 stem
    acts = spec.width * side * side * 3
    for s in range(spec.stages):
        if s > 0:
            side = math.ceil(side / 2)
        acts += spec.depth * _SAVED_PER_BLOCK * spec.width * 2**s * side * side
    return params, _TRAIN_BYTES_PER_PARAM * params + 4 * batch_size * (acts + spec.in_channels * input_size**2)

