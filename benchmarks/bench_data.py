"""Data pipeline speed: rendered depth images per second, and loader samples per second.

    python benchmarks/bench_data.py            # ~1 minute on 2 CPU cores
    python benchmarks/bench_data.py --quick    # fewer frames

Prints, side by side in one run:

* offscreen depth renders per second (``Renderer.render_depth``, a shipped glyph) at 128x128
  and 384x384, against the target of 200/s per process at 128x128 (issue 7);
* ``render_dataset`` images per second end to end (render + masks + PNG writes + JSON);
* ``BopDataset`` samples per second through a torch ``DataLoader`` with 0 and 2 workers at
  128x128 and 384x384 (the dataset rendered at the same size: crop, fill, clamp, invert,
  resize-pad, standardise, SARR targets).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def bench_render(size: int, frames: int) -> float:
    from sarr_viz.geometry import glyph_for_class, load_asset
    from sarr_viz.grids import random_so3
    from sarr_viz.render import fit_distance, get_renderer

    mesh = load_asset(glyph_for_class("tless:II"))
    r = get_renderer(size, size)
    d = fit_distance(mesh, r.K, size)
    R = random_so3(frames, seed=0).matrices
    r.render_depth(mesh, R[0], [0, 0, d])  # start the context, upload the mesh
    t0 = time.perf_counter()
    for Ri in R:
        r.render_depth(mesh, Ri, [0, 0, d])
    return frames / (time.perf_counter() - t0)


def bench_loader(root: Path, size: int, workers: int, samples: int) -> float:
    import torch
    from torch.utils.data import DataLoader

    from sarr_viz.train.data import BopDataset

    torch.set_num_threads(1)
    ds = BopDataset(root, "train", size=size, representation="sarr", stats_samples=32)
    loader = DataLoader(ds, batch_size=32, shuffle=True, num_workers=workers, generator=torch.Generator().manual_seed(0))
    n = 0
    t0 = None
    while n < samples:
        for batch in loader:
            if t0 is None:  # exclude worker start-up and the first batch
                t0 = time.perf_counter()
                continue
            n += len(batch["image"])
            if n >= samples:
                break
    return n / (time.perf_counter() - t0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer frames and samples")
    args = ap.parse_args()
    frames = 300 if args.quick else 1000
    samples = 300 if args.quick else 1200

    from sarr_viz.datasets import RenderConfig, parse_objects, render_dataset

    print(f"sarr-viz data benchmark (cpu cores: {os.cpu_count()}, PYOPENGL_PLATFORM={os.environ.get('PYOPENGL_PLATFORM', 'egl')})")
    print("\n== offscreen depth rendering (one process) ==")
    target = 200.0
    for size in (128, 384):
        fps = bench_render(size, frames)
        note = f"  ({fps / target:.1f}x the 200/s target)" if size == 128 else ""
        print(f"  {size}x{size}: {fps:8.0f} depth images/s  ({1000 / fps:.2f} ms/frame){note}")

    with tempfile.TemporaryDirectory() as tmp:
        roots = {}
        print("\n== render_dataset end to end (depth + mask + mask_visib PNGs, JSON) ==")
        for size in (128, 384):
            n = 60 if args.quick else 150
            cfg = RenderConfig(objects=parse_objects("II,IV"), n=n, size=size, space="T", seed=0)
            s = render_dataset(Path(tmp) / f"ds{size}", cfg, progress=False)
            roots[size] = Path(tmp) / f"ds{size}"
            print(f"  {size}x{size}: {s.images_per_second:8.0f} images/s  ({s.rendered} images)")
            cfg_occ = RenderConfig(objects=parse_objects("II,IV"), n=n // 2, size=size, space="T", seed=0, occluders=2, gray=True,
                                   depth_noise_mm=1.0, split="occ")
            s = render_dataset(Path(tmp) / f"ds{size}", cfg_occ, progress=False)
            print(f"  {size}x{size}: {s.images_per_second:8.0f} images/s  with 2 occluders + gray + noise")

        print("\n== BopDataset through a DataLoader (batch 32, SARR targets) ==")
        for size in (128, 384):
            row = []
            for workers in (0, 2):
                sps = bench_loader(roots[size], size, workers, samples)
                row.append(sps)
                print(f"  {size}x{size}, {workers} workers: {sps:8.0f} samples/s")
            print(f"  {size}x{size}: 2 workers / 0 workers = {row[1] / row[0]:.2f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
