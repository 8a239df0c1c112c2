"""Training throughput (samples/s) at 64x64 and 128x128, and whether data loading keeps up.

For each input size it measures, side by side in one run:

* ``compute``: training steps (forward, loss, backward, Adam) of the network on ready tensors;
* ``loader``:  :class:`sarr_viz.train.data.BopDataset` items per second read from a rendered
  BOP dataset (PNG decode + crop + mask + resize-pad + standardise), 0 and 2 workers;
* ``loop``:    the trainer's own figure (``samples_per_s`` of :func:`sarr_viz.train.loop.train`)
  reading from disk, and with ``cache_data`` (preprocessed once, in memory).

``loader / compute`` above 1 means data loading is not the bottleneck.  On a machine with
CUDA the compute and loop figures are repeated on the GPU (with bfloat16 autocast too).

``threads`` (first): the trainer's samples/s with the default network and batch at 64x64
from disk with the old default (torch's own: one thread per core), the new default
(``threads=0``: the free cores, :mod:`sarr_viz.resources`) and one thread, interleaved, with
the machine's load average (the figures move with it on a shared machine).

``losses`` (``--losses``): what each representation adds to a training step on the objects of
the ``groups-cpu`` comparison (the five T-LESS classes and T, O, I, D6, Cinf, Dinf, each
sample with its own class): milliseconds per batch of 32 to encode the targets and to take
the loss with its gradient, beside the network's own step, interleaved, median of repeats.

    python benchmarks/bench_train.py            # a few minutes on 2 CPU cores
    python benchmarks/bench_train.py --quick    # fewer steps
    python benchmarks/bench_train.py --threads-only
    python benchmarks/bench_train.py --losses   # seconds
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def _compute(size: int, width: int, depth: int, batch: int, steps: int, device: str, amp: bool = False) -> float:
    from sarr_viz.representations import get_representation
    from sarr_viz.train.model import ModelSpec, build_model

    rep = get_representation("sarr")
    m = build_model(ModelSpec(width=width, depth=depth, stages=4, out_dim=rep.size)).to(device)
    opt = torch.optim.Adam(m.parameters(), lr=6e-4)
    x = torch.randn(batch, 1, size, size, device=device)
    target = torch.nn.functional.normalize(torch.randn(batch, 6, device=device), dim=-1)

    def step() -> None:
        with torch.autocast(device_type=device.split(":")[0], dtype=torch.bfloat16, enabled=amp):
            rot, _ = m(x)
        loss = rep.loss(rot.float(), target)
        opt.zero_grad()
        loss.backward()
        opt.step()

    for _ in range(2):
        step()
    if device.startswith("cuda"):
        torch.cuda.synchronize()
    t0 = time.perf_counter()
    for _ in range(steps):
        step()
    if device.startswith("cuda"):
        torch.cuda.synchronize()
    return steps * batch / (time.perf_counter() - t0)


def _loader(root: Path, size: int, workers: int, n: int) -> float:
    from torch.utils.data import DataLoader

    from sarr_viz.train.data import BopDataset

    ds = BopDataset(root, "train", size=size, min_visib=0.1)
    loader = DataLoader(ds, batch_size=32, shuffle=True, num_workers=workers, generator=torch.Generator().manual_seed(0))
    seen, t0 = 0, None
    for k, batch in enumerate(loader):
        if k == 1:  # the first batch pays for worker start-up
            t0, seen = time.perf_counter(), 0
        seen += len(batch["image"])
        if seen >= n and t0 is not None:
            break
    return seen / (time.perf_counter() - t0) if t0 else float("nan")


def _loop(root: Path, size: int, width: int, depth: int, cache: bool, device: str, epochs: int, batch: int = 32,
          threads: int = 0, max_samples: int = 0) -> float:
    from sarr_viz.train.config import load_config
    from sarr_viz.train.loop import train

    with tempfile.TemporaryDirectory() as tmp:
        cfg = load_config(overrides=dict(dataset=str(root), input_size=size, width=width, depth=depth, epochs=epochs, batch_size=batch,
                                         val_split="", val_fraction=0.05, out=str(Path(tmp) / "run"), progress=False,
                                         tensorboard=False, cache_data=cache, device=device, threads=threads,
                                         max_samples=max_samples))
        with contextlib.redirect_stderr(io.StringIO()):  # the trainer's log lines
            res = train(cfg)
    return float(res.history[-1]["samples_per_s"])


def _load() -> float:
    return os.getloadavg()[0]


def bench_threads(root: Path, repeats: int) -> None:
    """The default network and batch (what `sarr-viz train` runs without flags) at 64x64 from disk."""
    from sarr_viz.resources import cpu_budget
    from sarr_viz.train.config import TrainConfig

    d = TrainConfig()
    cores = os.cpu_count() or 1
    variants = {f"torch's default ({cores} threads, before)": cores, "threads=0 (auto, now)": 0, "threads=1": 1}
    got: dict[str, list[float]] = {k: [] for k in variants}
    seen = []
    for _ in range(repeats):
        for name, th in variants.items():
            seen.append(_load())
            got[name].append(_loop(root, 64, d.width, d.depth, False, "cpu", 1, batch=d.batch_size, threads=th, max_samples=160))
    b = cpu_budget()
    print(f"threads, default network (width {d.width}, depth {d.depth}, batch {d.batch_size}) 64x64 from disk, CPU, median of "
          f"{repeats}; load {min(seen):.1f}-{max(seen):.1f} (auto picks {b.per_process} now: {b.describe()})")
    for name, vals in got.items():
        print(f"  {name:>34}: {statistics.median(vals):6.1f} samples/s  (runs: {', '.join(f'{v:.1f}' for v in vals)})")


GROUP_MIX = ("tless:I", "tless:II", "tless:III", "tless:IV", "tless:V", "group:T", "group:O", "group:I", "group:D6",
             "group:Cinf", "group:Dinf")


def bench_losses(repeats: int) -> None:
    """Per batch of 32 (one thread): target encoding, loss + gradient, and the network step."""
    import numpy as np
    from scipy.spatial.transform import Rotation

    from sarr_viz.mapping import resolve_object_class
    from sarr_viz.representations import every_representation
    from sarr_viz.train.losses import LossSettings, batch_loss, encode_targets
    from sarr_viz.train.model import ModelSpec, build_model

    torch.set_num_threads(1)
    classes = tuple(resolve_object_class(c) for c in GROUP_MIX)
    kappa_classes = tuple(c for c in classes if c.kappa is not None)
    R = torch.tensor(Rotation.random(32, random_state=0).as_matrix())
    x = torch.randn(32, 1, 64, 64)
    print(f"per batch of 32, ms (median of {repeats}), one thread, objects: {', '.join(c.short_name for c in classes)}")
    print(f"{'representation':<16}{'outputs':>8}{'encode':>9}{'loss+grad':>11}{'network step':>14}{'overhead':>10}")
    for rep0 in every_representation():
        cls = kappa_classes if rep0.needs_kappa else classes
        rep = rep0.bind(cls)
        idx = np.arange(32) % len(cls)
        model = build_model(ModelSpec(width=16, depth=1, stages=4, out_dim=rep.size))
        opt = torch.optim.Adam(model.parameters())
        times: list[tuple[float, float, float]] = []
        for _ in range(repeats + 1):
            t0 = time.perf_counter()
            target = encode_targets(rep, R, idx, cls).float()
            t1 = time.perf_counter()
            pred = torch.randn(32, rep.size, requires_grad=True)
            batch_loss(rep, pred, None, target, idx, LossSettings(), classes=cls).backward()
            t2 = time.perf_counter()
            rot, _ = model(x)
            loss = batch_loss(rep, rot.float(), None, target, idx, LossSettings(), classes=cls)
            opt.zero_grad()
            loss.backward()
            opt.step()
            t3 = time.perf_counter()
            times.append((t1 - t0, t2 - t1, t3 - t2))
        enc, lg, net = (1e3 * statistics.median(t[k] for t in times[1:]) for k in range(3))
        print(f"{rep.label:<16}{rep.size:>8}{enc:>9.2f}{lg:>11.2f}{net:>14.1f}{(enc + lg) / net:>9.1%}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer steps")
    ap.add_argument("--width", type=int, default=16, help="network width (the cpu compare preset: 16)")
    ap.add_argument("--depth", type=int, default=1, help="blocks per stage (the cpu compare preset: 1)")
    ap.add_argument("--threads-only", action="store_true", help="only the threads comparison")
    ap.add_argument("--losses", action="store_true", help="only the cost of each representation's targets and loss")
    args = ap.parse_args()
    steps = 4 if args.quick else 10
    if args.losses:
        bench_losses(5 if args.quick else 15)
        return
    from sarr_viz.datasets import RenderConfig, parse_objects, render_dataset

    print(f"torch {torch.__version__}, {os.cpu_count()} CPUs, CUDA: {torch.cuda.is_available()}")
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "threads"
        render_dataset(root, RenderConfig(objects=parse_objects("II,IV"), space="T", n=100, size=96, inplane_deg=10), progress=False)
        bench_threads(root, 2 if args.quick else 3)
        if args.threads_only:
            return
        print(f"network: resnet width {args.width} depth {args.depth} stages 4, batch 32, SARR head")
        for size in (64, 128):
            root = Path(tmp) / f"glyphs{size}"
            n_img = 100 if args.quick else 300
            render_dataset(root, RenderConfig(objects=parse_objects("II,IV"), space="T", n=n_img, size=int(size * 1.5), inplane_deg=10), progress=False)
            comp = _compute(size, args.width, args.depth, 32, steps, "cpu")
            l0 = _loader(root, size, 0, 256)
            l2 = _loader(root, size, 2, 256)
            loop_disk = _loop(root, size, args.width, args.depth, False, "cpu", 3)
            loop_mem = _loop(root, size, args.width, args.depth, True, "cpu", 3)
            print(f"{size}x{size} CPU: compute {comp:7.0f} samples/s | loader {l0:7.0f} items/s (0 workers), {l2:7.0f} (2 workers) "
                  f"| loader/compute {l0 / comp:5.2f} (0 workers) | train loop {loop_disk:6.0f} samples/s from disk, "
                  f"{loop_mem:6.0f} cached ({loop_mem / loop_disk:4.2f}x)")
            if torch.cuda.is_available():
                g = _compute(size, args.width, args.depth, 32, steps * 5, "cuda")
                ga = _compute(size, args.width, args.depth, 32, steps * 5, "cuda", amp=True)
                gl = _loop(root, size, args.width, args.depth, True, "cuda", 3)
                print(f"{size}x{size} GPU: compute {g:7.0f} samples/s, {ga:7.0f} with bf16 autocast "
                      f"({g / comp:5.1f}x the CPU) | train loop cached {gl:6.0f} samples/s | loader/GPU compute {l2 / g:5.2f} (2 workers)")


if __name__ == "__main__":
    main()
