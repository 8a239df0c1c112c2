"""AR_G speed: ``sarr-viz eval --grouped-primitives`` on the 6423-instance T-LESS file, whole process.

Target (issue 19): AR_G for both tasks (SiSo and ViVo) on 6,423 instances in under 2 s, as a
whole process (``python -m sarr_viz eval ... --grouped-primitives ES6D_tless_gp.json``:
start-up, reading both CSVs and the JSON, AR_C, AR_S and AR_G).  Printed, in one run:

* the load average before and after (the machine is shared: figures vary with it);
* the whole process with and without ``--grouped-primitives`` (wall, best of ``--runs``, and
  the child's CPU time), so the AR_G share is visible;
* in-process: the batched A(M)GPD distances of both tasks' matches and their AUC, next to the
  authors' per-instance ``calc_amgpd_distance`` loop on the same pairs (when
  ``../shared/reference/authors/amgpd.py`` is there), and that both give the same AR_G.

    python benchmarks/bench_ar_g.py [--runs 5] [--pred FILE.csv] [--as-published]

Needs ``../shared/data/reference/tless`` (the published files and ES6D_tless_gp.json).
"""

from __future__ import annotations

import argparse
import copy
import importlib.util
import os
import resource
import subprocess
import sys
import time
import types
from pathlib import Path

import numpy as np

from sarr_viz.amgpd import amgpd_auc, amgpd_distance, load_grouped_primitives
from sarr_viz.evaluate import evaluate

REPO = Path(__file__).resolve().parents[1]
REF = REPO.parent / "shared" / "data" / "reference" / "tless"
AUTHORS = REPO.parent / "shared" / "reference" / "authors" / "amgpd.py"
TARGET_S = 2.0


def whole_process(argv: list[str], runs: int) -> tuple[float, float]:
    """Best wall time and the CPU time of that run, of ``python -m sarr_viz`` with ``argv``."""
    best = (float("inf"), 0.0)
    for _ in range(runs):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "sarr_viz", *argv], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        best = min(best, (wall, cpu))
    return best


def authors_module() -> types.ModuleType | None:
    if not AUTHORS.is_file():
        return None
    for name in ("source", "source.utils", "source.utils.result_utils"):
        sys.modules.setdefault(name, types.ModuleType(name))
    for attr in ("rotational_error", "unpack_csv_gt", "unpack_csv_pred"):  # imported, not used here
        setattr(sys.modules["source.utils.result_utils"], attr, None)
    spec = importlib.util.spec_from_file_location("authors_amgpd", AUTHORS)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--pred", default=str(REF / "predictions" / "vidal-sensors18_tless-test.csv"))
    ap.add_argument("--as-published", action="store_true")
    args = ap.parse_args()
    gt, gp = REF / "tless_gt_bop19_canonic-test.csv", REF / "ES6D_tless_gp.json"
    if not gp.is_file():
        print(f"no reference data at {REF}")
        return 1
    print(f"load average before: {os.getloadavg()}")
    base = ["eval", "--gt", str(gt), "--pred", args.pred, "--dataset", "tless"] + (["--as-published"] if args.as_published else [])
    wall0, cpu0 = whole_process(base, args.runs)
    wall, cpu = whole_process(base + ["--grouped-primitives", str(gp)], args.runs)
    print(f"whole process, eval without AR_G: {wall0:.2f} s wall ({cpu0:.2f} s CPU)")
    print(f"whole process, eval with AR_G:    {wall:.2f} s wall ({cpu:.2f} s CPU)  target < {TARGET_S} s: "
          f"{'met' if wall < TARGET_S else 'MISSED'}")

    prims = load_grouped_primitives(gp)
    res = evaluate(gt, args.pred, "tless", as_published=args.as_published)
    pairs = {}
    for t in ("siso", "vivo"):
        r = res[t]
        ok = r.pred_index >= 0
        pairs[t] = (res.pred.R[r.pred_index[ok]], res.gt.R[r.gt_index[ok]], r.obj_id[ok])
    t_ours = cpu_ours = float("inf")
    for _ in range(args.runs):
        t0, c0 = time.perf_counter(), time.process_time()
        ours = {t: amgpd_distance(Rp, Rg, prims.index_of(o), prims) for t, (Rp, Rg, o) in pairs.items()}
        ar = {t: amgpd_auc(d) for t, d in ours.items()}
        t_ours, cpu_ours = min(t_ours, time.perf_counter() - t0), min(cpu_ours, time.process_time() - c0)
    n = sum(len(d) for d in ours.values())
    print(f"in-process, batched A(M)GPD + AUC, both tasks ({n} pairs), best of {args.runs}: {1e3 * t_ours:.1f} ms wall, "
          f"{1e3 * cpu_ours:.1f} ms CPU; AR_G SiSo {ar['siso']:.2f}, ViVo {ar['vivo']:.2f}")
    authors = authors_module()
    if authors is not None:
        theirs = authors.load_grouped_primitives(str(gp))
        zero = np.zeros(3)
        t0 = time.perf_counter()
        ref = {t: np.array([authors.calc_amgpd_distance(g, zero, p, zero, copy.deepcopy(theirs[o - 1]))
                            for p, g, o in zip(Rp, Rg, obj.tolist())]) for t, (Rp, Rg, obj) in pairs.items()}
        t_ref = time.perf_counter() - t0
        same = max(float(np.abs(ours[t] - ref[t]).max()) for t in ours)
        print(f"the authors' per-instance loop, same pairs: {1e3 * t_ref:.0f} ms ({t_ref / t_ours:.0f}x); "
              f"max |difference| {same:.2e} m; AR_G SiSo {authors.compute_auc(ref['siso'])[0]:.2f}, "
              f"ViVo {authors.compute_auc(ref['vivo'])[0]:.2f}")
    print(f"load average after: {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
