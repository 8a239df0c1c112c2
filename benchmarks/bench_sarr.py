"""Canonicalization speed: rotations/s for every shipped class, and the ratio to scipy's
``Rotation.from_matrix(R).as_euler("XYZ")`` measured in the same run on the same batch.

Target (issue 2): ratio <= 3 for every class (the Euler extraction is the irreducible part).

    python benchmarks/bench_sarr.py [--n 1000000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import time
import warnings

from scipy.spatial.transform import Rotation

import sarr_viz
from sarr_viz.symmetry import ALL_CLASSES


def best_of(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=1_000_000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    R = Rotation.random(args.n, random_state=0).as_matrix()
    t_scipy = best_of(lambda: Rotation.from_matrix(R).as_euler("XYZ"), args.repeats)
    print(f"{args.n:,} random rotations, best of {args.repeats}")
    print(f"scipy from_matrix().as_euler('XYZ'): {t_scipy * 1e3:8.1f} ms  ({args.n / t_scipy / 1e6:.2f} M rot/s)")
    print(f"{'class':12s} {'kappa':12s} {'canonicalize ms':>16s} {'us/rot':>8s} {'M rot/s':>8s} {'ratio':>6s}   forward ms")
    worst = 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for name, cls in ALL_CLASSES.items():
            t_can = best_of(lambda c=cls: sarr_viz.canonicalize(R, c), args.repeats)
            t_fwd = best_of(lambda c=cls: sarr_viz.forward(R, c), args.repeats)
            ratio = t_can / t_scipy
            worst = max(worst, ratio)
            print(f"{name:12s} {cls.kappa_str:12s} {t_can * 1e3:16.1f} {t_can / args.n * 1e6:8.3f} {args.n / t_can / 1e6:8.2f} {ratio:6.2f}   {t_fwd * 1e3:8.1f}")
    print(f"worst ratio to scipy: {worst:.2f} (target <= 3): {'OK' if worst <= 3 else 'MISSED'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
