"""The harmonic embedding (SPEC §9): speed against scipy, and the measured properties per group.

Speed (issue 11): ``encode`` of 1e6 rotations <= 5x scipy's ``Rotation.from_matrix(R).as_euler("XYZ")``
on the same batch (scipy is timed right before each group, so machine load hits both alike);
``decode`` >= 100k rotations/s.

Quality (``--quality``): per group the dimension, bands, the injectivity margin (P6: the minimum
of ``|h(R1) - h(R2)| / d_G(R1, R2)``, d_G in radians) on pairs 1 deg apart, on pairs of a 5-deg
SO(3) Euler grid (each pose with its neighbours along alpha, beta, gamma, and 100k random
pairs of grid poses) and on 100k random pairs; the Lipschitz constant (P4, the maximum of the
same ratio) on the 1-deg pairs and the grid neighbours; and the round-trip error (P1) of
``decode(encode(R))`` on 100k random rotations.  Prints a markdown table (docs/harmonic.md).

    python benchmarks/bench_harmonic.py [--n 1000000] [--n-decode 100000] [--repeats 2] [--groups 'O;I;D6@0.1,0.2,0.3']
    python benchmarks/bench_harmonic.py --quality [--groups ...]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from scipy.spatial.transform import Rotation

from sarr_viz import harmonic as H
from sarr_viz.grids import so3_grid
from sarr_viz.groups import group_distance
from sarr_viz.symmetry import ALL_CLASSES, resolve_group

NAMED = ["C1", *[f"C{n}" for n in range(2, 13)], *[f"D{n}" for n in range(2, 13)], "T", "O", "I", "Cinf", "Dinf", "SO3"]
DEFAULT = NAMED + ["O@0.3,-1.1,2.0", "I@1,2,3", "C7@0.3,-1.2,2.0"] + sorted(ALL_CLASSES)


def best_of(fn, repeats: int, clock=time.perf_counter) -> float:
    times = []
    for _ in range(repeats):
        t0 = clock()
        fn()
        times.append(clock() - t0)
    return min(times)


def speed(groups: list[str], n: int, n_decode: int, repeats: int) -> None:
    R = Rotation.random(n, random_state=0).as_matrix()
    Rd = R[:n_decode]
    print(f"encode: {n:,} random rotations; decode: {n_decode:,}; best of {repeats}")
    print("decode rot/s by wall clock and by this process's CPU time (the machine may be shared)")
    print(f"{'group':16s} {'type':5s} {'dim':>4s} {'scipy ms':>9s} {'encode ms':>10s} {'ratio':>6s} {'decode rot/s':>13s} {'(CPU time)':>11s}")
    for spec in groups:
        g = resolve_group(spec, prefer="group")
        y = H.encode(Rd, g)
        H.decode(y[:10], g)  # build the plan and the lookup grid outside the timing
        t_scipy = best_of(lambda: Rotation.from_matrix(R).as_euler("XYZ"), repeats)
        t_enc = best_of(lambda: H.encode(R, g), repeats)  # noqa: B023
        t_dec = best_of(lambda: H.decode(y, g), repeats)  # noqa: B023
        c_dec = best_of(lambda: H.decode(y, g), repeats, time.process_time)  # noqa: B023
        print(
            f"{spec:16s} {g.type_name:5s} {H.dim(g):4d} {t_scipy * 1e3:9.1f} {t_enc * 1e3:10.1f} "
            f"{t_enc / t_scipy:6.2f} {n_decode / t_dec:13,.0f} {n_decode / max(c_dec, 1e-9):11,.0f}",
            flush=True,
        )


def _neighbour_pairs(step: float) -> tuple[np.ndarray, np.ndarray]:
    grid = so3_grid(step)
    E = grid.euler
    base = Rotation.from_euler("XYZ", E).as_matrix()
    others = [Rotation.from_euler("XYZ", E + math.radians(step) * np.eye(3)[k]).as_matrix() for k in range(3)]
    return np.concatenate([base] * 3), np.concatenate(others)


def quality(groups: list[str], n_pairs: int, step: float) -> None:
    rng = np.random.default_rng(0)
    A = Rotation.random(n_pairs, random_state=1).as_matrix()
    B = Rotation.random(n_pairs, random_state=2).as_matrix()
    axes = rng.normal(size=(n_pairs, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    A1 = Rotation.from_rotvec(axes * math.radians(1.0)).as_matrix() @ A
    G0, G1 = _neighbour_pairs(step)
    grid = so3_grid(step).matrices
    gi, gj = rng.integers(0, len(grid), n_pairs), rng.integers(0, len(grid), n_pairs)
    print(f"pairs: {n_pairs:,} random, {n_pairs:,} 1 deg apart, {len(G0):,} {step:g}-deg grid neighbours, {n_pairs:,} random grid pairs")
    print("| group | type | dim | bands | margin 1° | margin grid | margin random | Lipschitz 1° | Lipschitz grid | P1 max error (deg) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for spec in groups:
        g = resolve_group(spec, prefer="group")
        bands = ",".join(str(b) for b in H.embedding_info(g).bands) or "-"
        if H.dim(g) == 0:
            print(f"| {spec} | {g.type_name} | 0 | - | n/a | n/a | n/a | 0 | 0 | 0 |", flush=True)
            continue
        near = H.distance_ratios(A, A1, g)
        neigh = H.distance_ratios(G0, G1, g)
        far_grid = H.distance_ratios(grid[gi], grid[gj], g)
        far = H.distance_ratios(A, B, g)
        err = np.degrees(group_distance(H.decode(H.encode(A, g), g), A, g)).max()
        print(
            f"| {spec} | {g.type_name} | {H.dim(g)} | {bands} | {np.nanmin(near):.3f} | "
            f"{min(np.nanmin(neigh), np.nanmin(far_grid)):.3f} | {np.nanmin(far):.3f} | {np.nanmax(near):.2f} | "
            f"{np.nanmax(neigh):.2f} | {err:.1e} |",
            flush=True,
        )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=1_000_000)
    ap.add_argument("--n-decode", type=int, default=100_000)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--groups", default=";".join(DEFAULT), help="group specs separated by ';' (default: all)")
    ap.add_argument("--quality", action="store_true", help="measure margins, Lipschitz constants and round trips instead")
    ap.add_argument("--pairs", type=int, default=100_000)
    ap.add_argument("--step", type=float, default=5.0)
    args = ap.parse_args()
    groups = _split(args.groups)
    if args.quality:
        quality(groups, args.pairs, args.step)
    else:
        speed(groups, args.n, args.n_decode, args.repeats)
    return 0


def _split(text: str) -> list[str]:
    """Group specs separated by ';' (a spec's frame has commas)."""
    return [t.strip() for t in text.split(";") if t.strip()]


if __name__ == "__main__":
    raise SystemExit(main())
