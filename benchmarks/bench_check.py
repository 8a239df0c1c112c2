"""Benchmark: ``sarr-viz check --all`` (SARR and harmonic rows; every shipped class x {T, SO(3) 10 deg grid},
and the harmonic embedding of C2-C12, D2-D12, T, O, I, Cinf, Dinf, SO3 aligned and in 3 random frames on SO(3)).

Target (issue 11): ``check --all`` with the harmonic rows under 2 minutes, whole process, on the
project machine.  Prints, in one run:

* the load average before and after (the machine is shared: figures vary with it);
* reference rates: SARR's canonicalize and the harmonic decoder on the 10 deg SO(3) grid;
* the neighbour graph P4 uses (KD-tree on quaternions, whole grid; issue 13.1) next to the old
  index graph, and how many pairs each finds;
* ``python -m sarr_viz check --all --out FILE`` timed as a whole process (wall and CPU), and the
  rows' own times read back from FILE: per representation and kind of row, the slowest rows,
  how many rows repeat another's measurement;
* with ``--blas-default``, the same command with BLAS on its default thread count (analysis runs
  it on one thread through threadpoolctl), in the same run;
* with ``--baseline DIR`` (a checkout of the code before), its ``check_all`` timed in a
  subprocess in the same run.

    python benchmarks/bench_check.py [--step 10] [--baseline ../main] [--blas-default]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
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


def rates(step: float) -> None:
    """SARR canonicalize and harmonic decode on the SO(3) grid (rotations/s, wall)."""
    from sarr_viz import harmonic, sarr
    from sarr_viz.analysis import _one_blas_thread
    from sarr_viz.grids import so3_grid

    g = so3_grid(step)
    R = g.matrices
    t0 = time.perf_counter()
    for _ in range(3):
        sarr.canonicalize(R, "tless:II")
    print(f"SARR canonicalize: {3 * len(R) / (time.perf_counter() - t0) / 1e6:.2f} M rotations/s ({len(R)} poses)")
    Rd = R[g.reps]
    for group in ("O", "I"):
        y = harmonic.encode(Rd, group)
        harmonic.decode(y[:10], group)
        with _one_blas_thread():  # as analysis runs it
            t0 = time.perf_counter()
            harmonic.decode(y, group)
            rate = len(Rd) / (time.perf_counter() - t0)
        print(f"harmonic decode {group}: {rate / 1e3:.0f} k rotations/s on one BLAS thread ({len(Rd)} distinct rotations)")


def run_cli(step: float, out: str, blas_default: bool) -> tuple[float, float, int]:
    """``python -m sarr_viz check --all --out OUT`` as a whole process: (wall s, CPU s, exit code)."""
    args = ["check", "--all", "--step", f"{step:g}", "--out", out]
    if blas_default:
        code = ("import sys, sarr_viz.analysis.measurements as a; a.threadpool_limits = None; from sarr_viz.cli import main; "
                f"sys.exit(main({args!r}))")
        cmd = [sys.executable, "-c", code]
    else:
        cmd = [sys.executable, "-m", "sarr_viz", *args]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if proc.returncode not in (0, 1):
        raise SystemExit(f"check --all failed (exit {proc.returncode}): {proc.stderr.strip()}")
    return wall, cpu, proc.returncode


def kind_of(rec: dict) -> str:
    from sarr_viz.symmetry import ALL_CLASSES

    if rec["repr"] == "sarr":
        return f"sarr {rec['space']}"
    if rec["class"] in ALL_CLASSES:
        return f"harmonic classes {rec['space']}"
    return "harmonic groups, framed" if "@" in rec["class"] else "harmonic groups, aligned"


def breakdown(records: list[dict]) -> None:
    per_kind: dict[str, list[float]] = {}
    for r in records:
        per_kind.setdefault(kind_of(r), []).append(r["seconds"])
    print(f"  {'rows':28s} {'count':>5s} {'measured':>8s} {'s':>7s} {'s/row':>7s}")
    for k, secs in per_kind.items():
        measured = [s for s in secs if s > 0]
        print(f"  {k:28s} {len(secs):5d} {len(measured):8d} {sum(secs):7.1f} {sum(secs) / max(len(measured), 1):7.3f}")
    shared = sum(r["shared_with"] is not None for r in records)
    print(f"  rows repeating another row's measurement (same group and frame, same grid): {shared}")
    slow = sorted(records, key=lambda r: -r["seconds"])[:5]
    print("  slowest: " + ", ".join(f"{r['repr']} {r['class']} {r['space']} {r['seconds']:.2f} s" for r in slow))
    bad = [f"{r['repr']} {r['class']} {r['space']}" for r in records if not r["ok"]]
    print(f"  rows failing unexpectedly: {len(bad)}" + (f" (e.g. {', '.join(bad[:4])})" if bad else ""))


def sarr_rows_seconds(root: str, step: float, new_api: bool) -> float:
    """The SARR rows' ``check_all`` of a checkout, timed in its own process (the same grids and classes)."""
    only = ", representations=('sarr',)" if new_api else ""
    code = ("import time; from sarr_viz.analysis import check_all; t = time.perf_counter(); "
            f"check_all(spaces=('T', 'so3'), step={step}{only}); print(time.perf_counter() - t)")
    env = {**os.environ, "PYTHONPATH": os.path.abspath(root)}
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=root, capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--step", type=float, default=10.0, help="SO(3) grid step (deg)")
    p.add_argument("--baseline", metavar="DIR", help="also time check_all of this checkout (the code before)")
    p.add_argument("--blas-default", action="store_true", help="also time check --all with BLAS on its default thread count")
    args = p.parse_args()

    print("load average before: " + ", ".join(f"{v:.2f}" for v in os.getloadavg()))
    rates(args.step)
    graph_times([("T", None), ("so3", args.step), ("so3", 5.0)])
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "holds.json")
        wall, cpu, rc = run_cli(args.step, out, blas_default=False)
        records = json.load(open(out))
        print(f"\ncheck --all (whole process): {wall:.1f} s wall, {cpu:.1f} s CPU, {len(records)} rows, exit {rc}; "
              f"target < 120 s: {'met' if wall < 120 else 'MISSED'}")
        breakdown(records)
        if args.blas_default:
            wall_d, cpu_d, _ = run_cli(args.step, out, blas_default=True)
            print(f"the same with BLAS's default threads: {wall_d:.1f} s wall, {cpu_d:.1f} s CPU "
                  f"(one thread / default: wall {wall / wall_d:.2f}x, CPU {cpu / cpu_d:.2f}x)")
    if args.baseline:
        here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
        t_new = sarr_rows_seconds(here, args.step, new_api=True)
        t_old = sarr_rows_seconds(args.baseline, args.step, new_api=False)
        print(f"the 44 SARR rows alone, one after the other: this tree {t_new:.1f} s (P6 included), {args.baseline} "
              f"{t_old:.1f} s ({t_new / t_old:.2f}x)")
    print("load average after: " + ", ".join(f"{v:.2f}" for v in os.getloadavg()))


if __name__ == "__main__":
    main()
