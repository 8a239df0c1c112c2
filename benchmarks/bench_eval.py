"""Evaluation speed: SiSo + ViVo on the 6423-instance T-LESS file, CSV parsing reported apart.

Target (issue 6): both tasks in-process at least 10x faster than the authors' evaluation,
which takes about 0.5 s, i.e. <= 50 ms.  Measured side by side in one run:

* ``evaluate`` (AR_C only, and AR_C + AR_S with the T-LESS classes) -- the library call;
* a direct per-group loop (arccos of the trace per pair, an assignment for every group),
  the straightforward way to write it, as a baseline computed on the same tables.

    python benchmarks/bench_eval.py [--repeats 7]

Uses ``../shared/data/reference/tless`` (the published files); without it, synthetic tables
of the same size and group structure.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from scipy.optimize import linear_sum_assignment

from sarr_viz.evaluate import evaluate
from sarr_viz.io.bop import PoseTable, read_results
from sarr_viz.metrics import THRESHOLDS_DEG

REF = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "reference" / "tless"
AUTHORS_SECONDS = 0.5  # the authors' in-process evaluation of both tasks (issue 6)


def best_of(fn, repeats: int) -> tuple[float, object]:
    out, times = None, []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def direct_loop(gt: PoseTable, pred: PoseTable) -> tuple[float, float]:
    """AR_C SiSo / ViVo with a dict of groups and a cost matrix per group (the baseline)."""
    groups: dict[tuple, list[int]] = {}
    for i, k in enumerate(map(tuple, gt.keys().tolist())):
        groups.setdefault(k, []).append(i)
    preds: dict[tuple, list[int]] = {}
    for i, k in enumerate(map(tuple, pred.keys().tolist())):
        preds.setdefault(k, []).append(i)

    def e(a: np.ndarray, b: np.ndarray) -> float:
        c = (np.trace(a @ b.T) - 1) / 2
        v = float(np.degrees(np.arccos(np.clip(c, -1, 1))))
        return v if np.isfinite(v) else 180.0

    siso, vivo = [], []
    for k, gi in groups.items():
        pi = preds.get(k, [])
        if not pi:
            siso.append(180.0)
            vivo += [180.0] * len(gi)
            continue
        C = np.array([[e(pred.R[p], gt.R[g]) for p in pi] for g in gi])
        siso.append(C[0, 0])
        r, c = linear_sum_assignment(C)
        vivo += C[r, c].tolist() + [180.0] * (len(gi) - len(r))

    def ar(x: list[float]) -> float:
        a = np.asarray(x)
        return 100 * float(np.mean([(a < t).mean() for t in THRESHOLDS_DEG]))

    return ar(siso), ar(vivo)


def synthetic() -> tuple[PoseTable, PoseTable]:
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(0)
    sizes = rng.choice([1, 1, 1, 1, 2, 3, 4], size=4904)
    sizes = sizes[np.cumsum(sizes) <= 6423]
    keys = np.repeat(np.stack([np.ones(len(sizes)), np.arange(len(sizes)), rng.integers(1, 31, len(sizes))], 1), sizes, 0)
    R = Rotation.random(len(keys), random_state=1).as_matrix()
    noise = Rotation.from_rotvec(rng.normal(0, 0.2, (len(keys), 3))).as_matrix()
    mk = lambda RR: PoseTable(scene_id=keys[:, 0], im_id=keys[:, 1], obj_id=keys[:, 2], R=RR)  # noqa: E731
    return mk(R), mk(R @ noise)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    gt_path = REF / "tless_gt_bop19_canonic-test.csv"
    pred_path = REF / "predictions" / "vidal-sensors18_tless-test.csv"
    if gt_path.is_file() and pred_path.is_file():
        t_read_gt, gt = best_of(lambda: read_results(gt_path), 3)
        t_read_pred, pred = best_of(lambda: read_results(pred_path), 3)
        print(f"data: {gt_path.name} ({len(gt)} rows) vs {pred_path.name} ({len(pred)} rows)")
        print(f"CSV parsing (read_results, best of 3): gt {t_read_gt * 1e3:.1f} ms, pred {t_read_pred * 1e3:.1f} ms")
    else:
        gt, pred = synthetic()
        print(f"data: synthetic ({len(gt)} instances; {REF} not found), no CSV parsing measured")

    evaluate(gt, pred, None)  # warm-up: imports, scipy
    t_c, res_c = best_of(lambda: evaluate(gt, pred, None), args.repeats)
    t_cs, res_cs = best_of(lambda: evaluate(gt, pred, "tless"), args.repeats)
    t_loop, (loop_siso, loop_vivo) = best_of(lambda: direct_loop(gt, pred), max(1, args.repeats // 3))
    ours = (res_c["siso"].ar_c, res_c["vivo"].ar_c)  # type: ignore[index]
    assert abs(ours[0] - loop_siso) < 1e-6 and abs(ours[1] - loop_vivo) < 1e-6, (ours, loop_siso, loop_vivo)
    print(f"AR_C SiSo {ours[0]:.2f}  ViVo {ours[1]:.2f}  (direct loop agrees)")
    print(f"\nboth tasks, in-process, best of {args.repeats}:")
    print(f"  evaluate, AR_C only             {t_c * 1e3:7.1f} ms   {AUTHORS_SECONDS / t_c:5.1f}x faster than the authors' 0.5 s")
    print(f"  evaluate, AR_C + AR_S (tless)   {t_cs * 1e3:7.1f} ms   {AUTHORS_SECONDS / t_cs:5.1f}x faster than the authors' 0.5 s")
    print(f"  direct per-group loop, AR_C     {t_loop * 1e3:7.1f} ms   (ours {t_loop / t_c:.1f}x faster, same run)")
    ok = AUTHORS_SECONDS / t_c >= 10 and AUTHORS_SECONDS / t_cs >= 10
    print(f"\ntarget >= 10x (<= {AUTHORS_SECONDS / 10 * 1e3:.0f} ms): {'met' if ok else 'NOT met'}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
