"""Data-parallel training on PyTorch's DistributedDataParallel, started by ``torchrun``.

``torchrun --nproc-per-node 2 -m sarr_viz train ...`` sets ``RANK``, ``WORLD_SIZE`` and
``LOCAL_RANK``; :func:`setup` then joins the process group (NCCL on GPUs, gloo on CPU)
and pins each process to its GPU.  Without those variables everything here is a no-op
for a single process.  Only rank 0 logs, shows progress and writes checkpoints
(:attr:`DistInfo.is_main`).

:class:`ResumableSampler` is :class:`torch.utils.data.DistributedSampler` (the same
seeded per-epoch permutation, split across ranks) that can start part-way through an
epoch, which is what exact resume after a kill needs.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Iterator

import torch
import torch.distributed as dist
from torch.utils.data import DistributedSampler

from ..errors import InputError
from ..resources import CpuBudget, cpu_budget

__all__ = [
    "DistInfo",
    "setup",
    "teardown",
    "want_cuda",
    "local_processes",
    "apply_cpu_threads",
    "ResumableSampler",
    "all_reduce_sum",
    "broadcast_object",
    "check_in_sync",
]


@dataclass(frozen=True)
class DistInfo:
    """Where this process stands: rank, world size, local rank, device, backend."""

    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    device: torch.device = torch.device("cpu")
    backend: str = ""

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    @property
    def distributed(self) -> bool:
        return self.world_size > 1


def want_cuda(device: str) -> bool:
    """Whether ``device`` (``"auto"``, ``"cpu"``, ``"cuda"``) means CUDA here.

    Raises:
        InputError: ``"cuda"`` without CUDA.
    """
    if device == "cuda":
        if not torch.cuda.is_available():
            raise InputError("device 'cuda' asked for, but CUDA is not available (use --device cpu or auto)")
        return True
    return device == "auto" and torch.cuda.is_available()


def setup(device: str = "auto") -> DistInfo:
    """Join the torchrun process group if there is one; pick this process's device.

    Args:
        device: ``"auto"`` (CUDA when available), ``"cpu"`` or ``"cuda"``.

    Returns:
        :class:`DistInfo`.  Under torchrun the backend is ``nccl`` on CUDA, ``gloo`` on CPU.
    """
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    local = int(os.environ.get("LOCAL_RANK", "0"))
    cuda = want_cuda(device)
    dev = torch.device("cuda", local) if cuda else torch.device("cpu")
    if cuda:
        torch.cuda.set_device(dev)
    if world <= 1:
        return DistInfo(0, 1, 0, dev, "")
    backend = "nccl" if cuda else "gloo"
    if not dist.is_initialized():
        dist.init_process_group(backend=backend, rank=rank, world_size=world)
    return DistInfo(rank, world, local, dev, backend)


def teardown(info: DistInfo) -> None:
    """Leave the process group (after a final barrier so no rank exits early)."""
    if info.distributed and dist.is_initialized():
        dist.barrier()
        dist.destroy_process_group()


def local_processes() -> int:
    """Processes of this job on this machine (torchrun's ``LOCAL_WORLD_SIZE``; 1 without torchrun)."""
    try:
        return max(1, int(os.environ.get("LOCAL_WORLD_SIZE", "1")))
    except ValueError:
        return 1


def apply_cpu_threads(requested: int = 0, budget: CpuBudget | None = None, reserve: int = 0) -> str:
    """Set torch's CPU threads (intra-op, and inter-op where still possible); describe the choice.

    Args:
        requested: threads per process; 0 picks the free cores of this machine divided by
            the job's local processes (:func:`sarr_viz.resources.cpu_budget`), less ``reserve``.
        budget: the measured budget (default: measured now).
        reserve: cores left to other processes of this one (e.g. data-loader workers).

    Returns:
        A line for the log, e.g. ``"1 CPU thread (auto: 2 cores available, load 1.9, 1 free), 1 inter-op"``.
    """
    if requested > 0:
        n, why = int(requested), "as asked"
    else:
        b = budget or cpu_budget(local_processes())
        n = max(1, b.per_process - max(0, reserve))
        why = f"auto: {b.describe()}" + (f", {reserve} left to data-loader workers" if reserve > 0 else "")
    torch.set_num_threads(n)
    try:
        # Inter-op parallelism is little used by these networks; it can only be set once,
        # before any inter-op work, so a second run in one process keeps the first value.
        torch.set_num_interop_threads(n)
    except RuntimeError:
        pass
    return f"{n} CPU thread{'s' if n != 1 else ''} ({why}), {torch.get_num_interop_threads()} inter-op"


class ResumableSampler(DistributedSampler):
    """:class:`DistributedSampler` that can skip the first ``start`` batches' worth of
    indices of the current epoch on this rank (for resuming mid-epoch).

    The permutation depends only on ``(seed, epoch)``, never on global RNG state, so a
    resumed run sees exactly the samples an uninterrupted one would.
    """

    def __init__(self, n: int, info: DistInfo, seed: int, shuffle: bool = True) -> None:
        super().__init__(
            range(n),  # type: ignore[arg-type]  # only len() is used
            num_replicas=info.world_size,
            rank=info.rank,
            shuffle=shuffle,
            seed=seed,
            drop_last=False,
        )
        self._skip = 0

    def set_position(self, epoch: int, skip_samples: int) -> None:
        """Start ``epoch`` at its ``skip_samples``-th sample (of this rank)."""
        self.set_epoch(epoch)
        self._skip = int(skip_samples)

    def __iter__(self) -> Iterator[int]:
        idx = list(super().__iter__())
        return iter(idx[self._skip :])

    def __len__(self) -> int:
        return max(0, self.num_samples - self._skip)


def all_reduce_sum(values: torch.Tensor, info: DistInfo) -> torch.Tensor:
    """Sum a tensor over all ranks (identity for one process)."""
    if not info.distributed:
        return values
    t = values.detach().to(info.device, torch.float64).clone()
    dist.all_reduce(t, op=dist.ReduceOp.SUM)
    return t.cpu()


def broadcast_object(obj: object, info: DistInfo) -> object:
    """Rank 0's ``obj`` on every rank."""
    if not info.distributed:
        return obj
    box = [obj]
    dist.broadcast_object_list(box, src=0)
    return box[0]


def check_in_sync(model: torch.nn.Module, info: DistInfo) -> float:
    """Verify that every rank holds the same weights; returns this rank's checksum.

    Raises:
        RuntimeError: the replicas drifted apart (which DDP should never allow).
    """
    with torch.no_grad():
        total = torch.zeros((), dtype=torch.float64)
        for p in model.parameters():
            total += p.detach().double().abs().sum().cpu()
    if not info.distributed:
        return float(total)
    gathered = [torch.zeros((), dtype=torch.float64) for _ in range(info.world_size)]
    t = total.to(info.device)
    if info.backend == "nccl":
        out = [g.to(info.device) for g in gathered]
        dist.all_gather(out, t)
        gathered = [g.cpu() for g in out]
    else:
        dist.all_gather(gathered, t)
    vals = [float(g) for g in gathered]
    if max(vals) - min(vals) > 1e-9 * max(1.0, abs(vals[0])):
        raise RuntimeError(f"DDP replicas are out of sync: parameter checksums per rank {vals}")
    return float(total)
