"""ViVo at scale (issue 24.7): 200k ground-truth and 200k prediction rows, 200 instances per
(scene, image, object) key (1000 keys), T-LESS classes (AR_C and AR_S, i.e. two assignments).

Target: ``evaluate(task="vivo")`` under 10 s and under 1 GB peak memory.  Each measurement runs
in a fresh process (peak resident memory is the child's ``ru_maxrss``); the tables are made
in that process before the clock starts and their size is reported (the baseline, before the
assignment was built per key: 120 s and 10.8 GB at 200k rows, 2.3 GB at 40k).

    python benchmarks/bench_vivo.py [--rows 200000] [--per-key 200] [--objects 5,1,27]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
TARGET_S, TARGET_GB = 10.0, 1.0


def _tables(rows: int, per_key: int, objects: list[int], seed: int = 0):
    from scipy.spatial.transform import Rotation

    from sarr_viz.io.bop import PoseTable

    keys = rows // per_key
    im = np.repeat(np.arange(keys), per_key) + 1
    obj = np.asarray(objects)[np.arange(keys) % len(objects)][im - 1]
    R_gt = Rotation.random(len(im), random_state=seed).as_matrix()
    noise = Rotation.from_rotvec(np.random.default_rng(seed).normal(scale=0.1, size=(len(im), 3))).as_matrix()
    perm = np.random.default_rng(seed + 1).permutation(len(im))  # predictions in another order
    R_pred = (R_gt @ noise)[perm]

    def table(R, im_, obj_):
        n = len(R)
        return PoseTable(scene_id=np.ones(n, np.int64), im_id=im_, obj_id=obj_, R=R, score=np.ones(n), t=np.zeros((n, 3)))

    return table(R_gt, im, obj), table(R_pred, im[perm], obj[perm])


def child(rows: int, per_key: int, objects: list[int]) -> None:
    from sarr_viz.evaluate import evaluate

    gt, pred = _tables(rows, per_key, objects)
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0, c0 = time.perf_counter(), time.process_time()
    res = evaluate(gt, pred, class_map="tless", task="vivo")
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(json.dumps({"wall_s": wall, "cpu_s": cpu, "peak_gb": peak / 2**20, "tables_gb": base / 2**20,
                      "ar_c": res["vivo"].ar_c, "ar_s": res["vivo"].ar_s, "matched": int((res["vivo"].pred_index >= 0).sum())}))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=200_000)
    ap.add_argument("--per-key", type=int, default=200)
    ap.add_argument("--objects", default="5,1,27", help="T-LESS object ids, one per key in turn (II, I, III by default)")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    objects = [int(v) for v in a.objects.split(",")]
    if a.child:
        child(a.rows, a.per_key, objects)
        return
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    cmd = [sys.executable, __file__, "--child", "--rows", str(a.rows), "--per-key", str(a.per_key), "--objects", a.objects]
    r = json.loads(subprocess.run(cmd, capture_output=True, text=True, check=True, env=env).stdout.strip().splitlines()[-1])
    load = os.getloadavg()[0]
    ok = r["wall_s"] < TARGET_S and r["peak_gb"] < TARGET_GB
    print(f"ViVo, {a.rows:,} + {a.rows:,} rows, {a.per_key} instances per key (load {load:.1f}):")
    print(f"  evaluate(task='vivo') {r['wall_s']:.2f} s wall, {r['cpu_s']:.2f} s CPU (target < {TARGET_S:g} s), peak memory {r['peak_gb']:.2f} GB "
          f"(target < {TARGET_GB:g} GB; {r['tables_gb']:.2f} GB with the tables alone), AR_C {r['ar_c']:.1f}, AR_S {r['ar_s']:.1f}, "
          f"{r['matched']:,} matched: {'met' if ok else 'NOT met'}")


if __name__ == "__main__":
    main()
