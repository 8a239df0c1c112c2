"""Data pipeline speed: rendered images per second (in the loop and whole-process), and loader samples/s.

    python benchmarks/bench_data.py                         # a few minutes on 2 CPU cores
    python benchmarks/bench_data.py --quick                 # fewer repeats, no loader part
    python benchmarks/bench_data.py --baseline /path/to/old-checkout   # the old code side by side

Prints, side by side in one run:

* ``render-dataset`` whole-process images/s (``python -m sarr_viz render-dataset`` in a
  subprocess: start-up, imports, EGL, rendering, PNGs, JSON) and CPU milliseconds per image
  (user + system of the process and its workers: the figure the load moves least) for 400
  images at 128x128
  (2 objects x 200) with ``--workers 1`` and ``--workers 2`` -- and with an older checkout
  given by ``--baseline`` (its own code path: one process, a PNG thread pool, one fsync per
  file) -- interleaved and repeated, median reported, with the rate inside the loop that the
  command prints; the same for 2000 images, where the workers' start-up is amortised;
* offscreen depth renders per second in one process (``Renderer.render_depth``), 128x128 and
  384x384 (the render target of 200/s per process at 128x128);
* ``BopDataset`` samples per second through a torch ``DataLoader`` with 0 and 2 workers.

The machine's load average is printed with every figure: on a shared machine the
figures move with it (the 2-core development machine is shared by several sessions).
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def _load() -> str:
    try:
        return f"load {os.getloadavg()[0]:.1f}"
    except OSError:  # pragma: no cover
        return "load ?"


def render_cli(tree: Path, out: Path, n: int, size: int, workers: int | None) -> tuple[float, float, float]:
    """``(whole-process images/s, in-loop images/s as printed, CPU ms per image)`` of one
    render-dataset run of ``tree``'s code (CPU: user + system of the process and its workers)."""
    cmd = [sys.executable, "-m", "sarr_viz", "render-dataset", "--classes", "II,IV", "--n", str(n), "--size", str(size),
           "--space", "T", "--out", str(out), "--no-progress"]
    if workers is not None:
        cmd += ["--workers", str(workers)]
    env = {**os.environ, "PYTHONPATH": str(tree), "PYOPENGL_PLATFORM": os.environ.get("PYOPENGL_PLATFORM", "egl")}
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    # cwd outside any checkout: `python -m` puts the cwd first on sys.path.
    proc = subprocess.run(cmd, cwd=out.parent, env=env, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    if proc.returncode != 0:
        raise SystemExit(f"render-dataset failed ({tree}):\n{proc.stderr[-2000:]}")
    m = re.search(r"(\d+) images/s", proc.stdout)
    return 2 * n / wall, float(m.group(1)) if m else float("nan"), 1000 * cpu / (2 * n)


def bench_whole_process(baseline: Path | None, n: int, repeats: int) -> None:
    variants: list[tuple[str, Path, int | None]] = []
    if baseline is not None:
        variants.append((f"baseline {baseline.name}", baseline, None))
    variants += [("--workers 1", REPO, 1), ("--workers 2", REPO, 2)]
    results: dict[str, list[tuple[float, float, float]]] = {name: [] for name, _, _ in variants}
    loads = [_load()]
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(repeats):
            for name, tree, workers in variants:  # interleaved: the load drifts equally over all
                out = Path(tmp) / f"ds{r}{abs(hash(name))}"
                results[name].append(render_cli(tree, out, n, 128, workers))
        loads.append(_load())
    print(f"\n== render-dataset, {2 * n} images at 128x128, whole process (median of {repeats}; {loads[0]} -> {loads[1]}) ==")
    ref = None
    for name, _, _ in variants:
        whole = statistics.median(w for w, _, _ in results[name])
        loop = statistics.median(i for _, i, _ in results[name])
        cpu = statistics.median(c for _, _, c in results[name])
        ref = ref or whole
        note = f"  ({whole / ref:.2f}x the first row)" if ref != whole else ""
        print(f"  {name:>22}: {whole:6.0f} images/s whole-process, {loop:6.0f} in the loop, {cpu:5.2f} ms CPU per image{note}")
    if 2 * n == 400:
        print("  (target: >= 150 images/s whole-process for 400 images at 128x128 on this machine)")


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
    ap.add_argument("--quick", action="store_true", help="fewer repeats; skip the 2000-image run and the loader")
    ap.add_argument("--baseline", type=Path, help="an older sarr-viz checkout to time side by side (e.g. `git worktree add`)")
    ap.add_argument("--repeats", type=int, default=0, help="whole-process repeats per variant (default 5, --quick 3)")
    args = ap.parse_args()
    repeats = args.repeats or (3 if args.quick else 5)
    from sarr_viz.resources import available_cores

    print(f"sarr-viz data benchmark ({available_cores()} cores available, {_load()}, "
          f"PYOPENGL_PLATFORM={os.environ.get('PYOPENGL_PLATFORM', 'egl')})")
    bench_whole_process(args.baseline, 200, repeats)
    if not args.quick:
        bench_whole_process(args.baseline, 1000, max(1, repeats // 2))

    print(f"\n== offscreen depth rendering in one process ({_load()}) ==")
    for size in (128, 384):
        fps = bench_render(size, 300 if args.quick else 1000)
        note = f"  ({fps / 200:.1f}x the 200/s target)" if size == 128 else ""
        print(f"  {size}x{size}: {fps:8.0f} depth images/s  ({1000 / fps:.2f} ms/frame){note}")
    if args.quick:
        return 0

    from sarr_viz.datasets import RenderConfig, parse_objects, render_dataset

    with tempfile.TemporaryDirectory() as tmp:
        print(f"\n== BopDataset through a DataLoader (batch 32, SARR targets; {_load()}) ==")
        for size in (128, 384):
            root = Path(tmp) / f"ds{size}"
            render_dataset(root, RenderConfig(objects=parse_objects("II,IV"), n=150, size=size, space="T"), progress=False)
            row = [bench_loader(root, size, w, 1200) for w in (0, 2)]
            print(f"  {size}x{size}: {row[0]:8.0f} samples/s with 0 workers, {row[1]:8.0f} with 2 ({row[1] / row[0]:.2f}x)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
