"""Evaluation speed: SiSo + ViVo on the 6423-instance T-LESS file, and whole-process ``eval`` on 64k rows.

Part 1, target (issue 6): both tasks in-process at least 10x faster than the authors'
evaluation, which takes about 0.5 s, i.e. <= 50 ms.  Measured side by side in one run:

* ``evaluate`` (AR_C only, and AR_C + AR_S with the T-LESS classes) -- the library call;
* a direct per-group loop (arccos of the trace per pair, an assignment for every group),
  the straightforward way to write it, as a baseline computed on the same tables.

Part 2, target (issue 13.4): ``python -m sarr_viz eval`` as a whole process on a generated
64k-row ground truth and 64k-row predictions (BOP-submission number format) in <= 1.5 s and
>= 4x faster than the per-row parser of commit ``BASELINE`` (main before the change,
extracted with ``git archive`` into a temporary folder and run the same way, alternately,
best of ``--runs``; wall time, and CPU time of the child, which other jobs on a shared
machine disturb less).  Also ``read_results`` alone, old and new, on the plain file and on
one in the style of the authors' files (CRLF, quoted line breaks, class columns), and that
both versions print the same table.

    python benchmarks/bench_eval.py [--repeats 7] [--rows 64000] [--runs 5] [--skip-large]

Uses ``../shared/data/reference/tless`` (the published files); without it, synthetic tables
of the same size and group structure.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.optimize import linear_sum_assignment

from sarr_viz.evaluate import evaluate
from sarr_viz.io.bop import PoseTable, read_results
from sarr_viz.metrics import THRESHOLDS_DEG

REPO = Path(__file__).resolve().parents[1]
REF = REPO.parent / "shared" / "data" / "reference" / "tless"
BASELINE = "d263a94"  # main before issue 13.4: the per-row CSV parser
AUTHORS_SECONDS = 0.5  # the authors' in-process evaluation of both tasks (issue 6)


def best_of(fn, repeats: int) -> tuple[float, object]:
    """Least CPU time of ``repeats`` calls (this process; other jobs on a shared machine
    inflate wall time, not this), and the last result."""
    out, times = None, []
    for _ in range(repeats):
        t0 = time.process_time()
        out = fn()
        times.append(time.process_time() - t0)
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


def write_large(folder: Path, n: int, seed: int = 0) -> tuple[Path, Path]:
    """``n`` ground-truth rows and ``n`` predictions (noisy, some keys with several instances),
    numbers written as BOP submissions write them (R 8 decimals, t 4, score 4 digits)."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    keys = np.stack([rng.integers(1, 21, n), np.arange(n) // 3, rng.integers(1, 31, n)], 1)
    R = Rotation.random(n, random_state=seed).as_matrix()
    t = rng.normal(0, 100, (n, 3)) + [0, 0, 700]
    noise = Rotation.from_rotvec(rng.normal(0, 0.1, (n, 3))).as_matrix()

    def write(path: Path, RR: np.ndarray, score: np.ndarray, secs: float, authors: bool = False) -> None:
        # authors=True: the style of the paper's files (CRLF, a quoted line break in time, class columns).
        head, time, tail, nl = "", f"{secs:.3f}", "", "\n"
        if authors:
            head, time, tail, nl = ",pred_sym_cls,gt_sym_cls,sym_cls_predicted", f'"{secs:.3f}\r\n"', ",II,II,1", "\r\n"
        rows = [
            f"{k[0]},{k[1]},{k[2]},{sc:.4g},{' '.join(f'{v:.8f}' for v in r)},{' '.join(f'{v:.4f}' for v in tt)},{time}{tail}"
            for k, r, tt, sc in zip(keys.tolist(), RR.reshape(n, 9).tolist(), t.tolist(), score.tolist())
        ]
        path.write_bytes(("scene_id,im_id,obj_id,score,R,t,time" + head + nl + nl.join(rows) + nl).encode())

    write(folder / "gt.csv", R, np.ones(n), -1.0)
    write(folder / "pred.csv", R @ noise, rng.random(n), 1.798)
    write(folder / "pred_authors.csv", R @ noise, rng.random(n), 1.798, authors=True)
    return folder / "gt.csv", folder / "pred.csv"


def old_package(folder: Path) -> Path | None:
    """``sarr_viz`` as of :data:`BASELINE`, extracted under ``folder`` (None without git)."""
    try:
        tar = subprocess.run(["git", "-C", str(REPO), "archive", BASELINE, "sarr_viz"], capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(folder)], input=tar, check=True)
    except (OSError, subprocess.CalledProcessError) as exc:
        print(f"baseline {BASELINE} not available ({exc}); old-vs-new not measured")
        return None
    return folder


def run_python(pythonpath: Path, args: list[str]) -> tuple[float, float, str]:
    """One ``python ARGS`` with ``pythonpath`` first on the path: wall seconds, CPU seconds
    (user + system of the child: robust to other jobs on a shared machine) and its stdout."""
    env = dict(os.environ, PYTHONPATH=str(pythonpath))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    # Run outside the checkout: python puts the working folder first on sys.path.
    r = subprocess.run([sys.executable, *args], env=env, capture_output=True, text=True, cwd=tempfile.gettempdir())
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(args)} failed: {r.stderr.strip()[-500:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, r.stdout


READ_ONLY = (
    "import sys, time; from sarr_viz.io.bop import read_results; "
    "t = time.process_time(); read_results(sys.argv[1]); print(time.process_time() - t)"
)


def same_figures(old: str, new: str) -> bool:
    """The old table's figures, unchanged, in the new one: the new ``eval`` adds the median
    ``d_G`` line and columns at the end of each class row (for any group), nothing else."""
    kept = [line for line in new.splitlines() if not line.startswith("  median d_G")]
    was = old.splitlines()
    return len(kept) == len(was) and all(n.startswith(o.rstrip()) for o, n in zip(was, kept))


def large(rows: int, runs: int) -> bool:
    """Part 2: whole-process eval on ``rows`` rows, old and new alternately; True if the targets are met."""
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        gt, pred = write_large(folder, rows)
        (folder / "old").mkdir()
        old = old_package(folder / "old")
        cmd = ["-m", "sarr_viz", "eval", "--gt", str(gt), "--pred", str(pred), "--dataset", "tless", "--no-per-object"]
        versions = {"new": REPO} | ({"old": old} if old else {})
        wall: dict[str, list[float]] = {v: [] for v in versions}
        cpu: dict[str, list[float]] = {v: [] for v in versions}
        read: dict[str, list[float]] = {v: [] for v in versions}
        read_a: dict[str, list[float]] = {v: [] for v in versions}
        out: dict[str, str] = {}
        for _ in range(runs):
            for v, path in versions.items():
                w, c, out[v] = run_python(path, cmd)
                wall[v].append(w)
                cpu[v].append(c)
                read[v].append(float(run_python(path, ["-c", READ_ONLY, str(pred)])[2]))
                read_a[v].append(float(run_python(path, ["-c", READ_ONLY, str(folder / "pred_authors.csv")])[2]))
    best = {v: (min(wall[v]), min(cpu[v]), min(read[v]), min(read_a[v])) for v in versions}
    print(f"\nwhole process, python -m sarr_viz eval --dataset tless on {rows} + {rows} rows, best of {runs}:")
    print(f"  {'':18s} {'wall':>8s} {'CPU':>8s}   read_results({rows} rows), CPU: plain / authors' style")
    for v in versions:
        w, c, rd, ra = best[v]
        print(f"  {v:3s} ({'this tree' if v == 'new' else BASELINE:9s}) {w:6.2f} s {c:6.2f} s   {rd:6.3f} s / {ra:6.3f} s")
    ok = best["new"][0] <= 1.5
    if "old" in versions:
        same = same_figures(out["old"], out["new"])
        r_wall, r_cpu, r_read, r_auth = (best["old"][i] / best["new"][i] for i in range(4))
        print(
            f"  new is {r_wall:.2f}x faster (wall), {r_cpu:.2f}x (CPU); read_results {r_read:.2f}x (plain), "
            f"{r_auth:.2f}x (authors' style); old figures unchanged in the new table: {same}"
        )
        rest = best["new"][1] - 2 * best["new"][2]
        print(
            f"  the rest of the process (interpreter, imports incl. scipy.optimize, evaluation) takes {rest:.2f} s CPU: "
            f"a parser taking no time would make it at most {best['old'][1] / rest:.1f}x faster than the old one"
        )
        ok = ok and r_wall >= 4 and same
    print(f"target <= 1.5 s and >= 4x: {'met' if ok else 'NOT met'}")
    return ok


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--rows", type=int, default=64000, help="rows of the generated files of part 2")
    ap.add_argument("--runs", type=int, default=5, help="whole-process runs per version in part 2 (best counts)")
    ap.add_argument("--skip-large", action="store_true", help="skip part 2")
    args = ap.parse_args()
    gt_path = REF / "tless_gt_bop19_canonic-test.csv"
    pred_path = REF / "predictions" / "vidal-sensors18_tless-test.csv"
    if gt_path.is_file() and pred_path.is_file():
        t_read_gt, gt = best_of(lambda: read_results(gt_path), 3)
        t_read_pred, pred = best_of(lambda: read_results(pred_path), 3)
        print(f"data: {gt_path.name} ({len(gt)} rows) vs {pred_path.name} ({len(pred)} rows)")
        print(f"CSV parsing (read_results, CPU, best of 3): gt {t_read_gt * 1e3:.1f} ms, pred {t_read_pred * 1e3:.1f} ms")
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
    print(f"\nboth tasks, in-process, CPU time, best of {args.repeats}:")
    print(f"  evaluate, AR_C only             {t_c * 1e3:7.1f} ms   {AUTHORS_SECONDS / t_c:5.1f}x faster than the authors' 0.5 s")
    print(f"  evaluate, AR_C + AR_S (tless)   {t_cs * 1e3:7.1f} ms   {AUTHORS_SECONDS / t_cs:5.1f}x faster than the authors' 0.5 s")
    print(f"  direct per-group loop, AR_C     {t_loop * 1e3:7.1f} ms   (ours {t_loop / t_c:.1f}x faster, same run)")
    ok = AUTHORS_SECONDS / t_c >= 10 and AUTHORS_SECONDS / t_cs >= 10
    print(f"\ntarget >= 10x (<= {AUTHORS_SECONDS / 10 * 1e3:.0f} ms): {'met' if ok else 'NOT met'}")
    ok_large = args.skip_large or large(args.rows, args.runs)
    return 0 if ok and ok_large else 1


if __name__ == "__main__":
    raise SystemExit(main())
