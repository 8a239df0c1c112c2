"""Benchmark: ``sarr-viz check --all`` (every shipped class x {T, SO(3) 10 deg grid}).

Targets: under a minute on the project machine (issue 3), and a per-class cost low enough
that ~40 more groups fit the 2-minute budget of a later ``check --all``.  Prints, in one run:

* the core's canonicalization rate (so check-time / core-time compares across machines);
* the neighbour graph P4 uses, built the new way (rotation distance on the whole grid, a
  KD-tree on quaternions; issue 13.1) side by side with the old way (index arithmetic
  inside each product block, which missed T's T1/T2 seam), and how many pairs each finds;
* the check itself: total, per space, the slowest checks, and the mean per class.

* with ``--baseline DIR`` (a checkout of the code before), its ``check_all`` timed in a
  subprocess in the same run.

    python benchmarks/bench_check.py [--step 10] [--baseline ../main]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

import numpy as np


def index_neighbours(grid) -> np.ndarray:
    """The old P4 graph: neighbours along each axis inside each product block (for comparison)."""
    pairs = []
    for start, axes in grid.blocks:
        shape = tuple(len(a) for a in axes)
        idx = np.arange(int(np.prod(shape))).reshape(shape) + start
        for ax in range(3):
            n = shape[ax]
            if n < 2:
                continue
            a, b = idx, np.roll(idx, -1, axis=ax)
            if not grid.periodic[ax]:
                sl = [slice(None)] * 3
                sl[ax] = slice(0, n - 1)
                a, b = a[tuple(sl)], b[tuple(sl)]
            pairs.append(np.stack([a.ravel(), b.ravel()], axis=1))
    return np.concatenate(pairs) if pairs else np.zeros((0, 2), dtype=np.int64)


def graph_times(spaces: list[tuple[str, float | None]]) -> None:
    from sarr_viz.grids import make_grid, rotation_pairs

    rotation_pairs(make_grid("T1").matrices[:10], 10.0)  # warm up (scipy imports)
    print(f"{'grid':10s} {'poses':>8s} {'old: index pairs':>17s} {'ms':>7s} {'new: KD-tree pairs':>19s} {'ms':>7s}")
    for space, step in spaces:
        g = make_grid(space, step)
        _ = g.matrices
        t0 = time.perf_counter()
        old = index_neighbours(g)
        t_old = time.perf_counter() - t0
        t0 = time.perf_counter()
        new = g.neighbours()
        t_new = time.perf_counter() - t0
        print(f"{g.name:10s} {len(g):8d} {len(old):17d} {t_old * 1e3:7.1f} {len(new):19d} {t_new * 1e3:7.1f}")


def baseline_seconds(root: str, step: float) -> float:
    """``check_all`` of another checkout, timed in its own process (the same grids and classes)."""
    code = ("import time; from sarr_viz.analysis import check_all; t = time.perf_counter(); "
            f"check_all(spaces=('T', 'so3'), step={step}); print(time.perf_counter() - t)")
    env = {**os.environ, "PYTHONPATH": os.path.abspath(root)}
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=root, capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--step", type=float, default=10.0, help="SO(3) grid step (deg)")
    p.add_argument("--baseline", metavar="DIR", help="also time check_all of this checkout (the code before)")
    args = p.parse_args()

    from sarr_viz import sarr
    from sarr_viz.analysis import check_all
    from sarr_viz.grids import so3_grid

    R = so3_grid(args.step).matrices
    t0 = time.perf_counter()
    for _ in range(5):
        sarr.canonicalize(R, "tless:II")
    core = 5 * len(R) / (time.perf_counter() - t0)
    print(f"core canonicalize: {core / 1e6:.2f} M rotations/s ({len(R)} poses)\n")

    graph_times([("T", None), ("so3", args.step), ("so3", 5.0)])

    t0 = time.perf_counter()
    results = check_all(spaces=("T", "so3"), step=args.step)
    total = time.perf_counter() - t0
    per_space: dict[str, float] = {}
    for r in results:
        per_space[r.space] = per_space.get(r.space, 0.0) + r.seconds
    n_cls = len({r.sym.name for r in results})
    slow = sorted(results, key=lambda r: -r.seconds)[:5]
    print(f"\ncheck --all: {len(results)} (class, space) checks in {total:.1f} s "
          f"(T {per_space.get('T', 0):.1f} s, so3@{args.step:g} {per_space.get('so3', 0):.1f} s); target < 60 s: "
          f"{'met' if total < 60 else 'MISSED'}")
    per_class = total / n_cls
    print(f"per class (T + so3): {per_class:.2f} s mean; 40 more groups at this cost: {40 * per_class:.0f} s more")
    print("slowest: " + ", ".join(f"{r.sym.name} {r.space} {r.seconds:.2f} s" for r in slow))
    rot = sum(len(r.grid) for r in results)
    print(f"poses checked: {rot}; check time / core time for the same poses: {total / (rot / core):.0f}x")
    if args.baseline:
        t_old = baseline_seconds(args.baseline, args.step)
        print(f"baseline {args.baseline}: check --all in {t_old:.1f} s; this tree / baseline: {total / t_old:.2f}x")
    print(f"unexpected failures: {sum(not r.ok for r in results)}; expected failures: "
          f"{sum((not r.all_hold) and r.ok for r in results)}; all hold: {sum(r.all_hold for r in results)}")
    assert np.isfinite(total)


if __name__ == "__main__":
    main()
