"""Benchmark: ``sarr-viz check --all`` (every shipped class x {T, SO(3) 10 deg grid}).

Target (issue 3): under a minute on the project machine.  Prints the time per class and
space, the total, and the core's canonicalization rate measured in the same run, so the
ratio check-time / core-time is comparable across machines.

    python benchmarks/bench_check.py [--step 10]
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--step", type=float, default=10.0, help="SO(3) grid step (deg)")
    args = p.parse_args()

    from sarr_viz import sarr
    from sarr_viz.analysis import check_all
    from sarr_viz.grids import so3_grid

    R = so3_grid(args.step).matrices
    t0 = time.perf_counter()
    for _ in range(5):
        sarr.canonicalize(R, "tless:II")
    core = 5 * len(R) / (time.perf_counter() - t0)

    t0 = time.perf_counter()
    results = check_all(spaces=("T", "so3"), step=args.step)
    total = time.perf_counter() - t0
    per_space: dict[str, float] = {}
    for r in results:
        per_space[r.space] = per_space.get(r.space, 0.0) + r.seconds
    slow = sorted(results, key=lambda r: -r.seconds)[:5]
    print(f"core canonicalize: {core / 1e6:.2f} M rotations/s ({len(R)} poses)")
    print(f"check --all: {len(results)} (class, space) checks in {total:.1f} s "
          f"(T {per_space.get('T', 0):.1f} s, so3@{args.step:g} {per_space.get('so3', 0):.1f} s); target < 60 s: "
          f"{'met' if total < 60 else 'MISSED'}")
    print("slowest: " + ", ".join(f"{r.sym.name} {r.space} {r.seconds:.2f} s" for r in slow))
    rot = sum(len(r.grid) for r in results)
    print(f"poses checked: {rot}; check time / core time for the same poses: {total / (rot / core):.0f}x")
    print(f"unexpected failures: {sum(not r.ok for r in results)}; expected failures: "
          f"{sum((not r.all_hold) and r.ok for r in results)}; all hold: {sum(r.all_hold for r in results)}")
    assert np.isfinite(total)


if __name__ == "__main__":
    main()
