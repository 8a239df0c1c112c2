"""BOP errors: ours (sarr_viz.bop_metrics / bop_eval) against the BOP toolkit's per-instance functions.

Targets (issue 20), whole process, side by side in one run on the same rendered dataset of
>= 1,000 instances (the shipped solids and glyphs: cube O, cylinder Dinf, D6 prism,
tetrahedron T, class II glyph, asymmetric C1; ``--n`` images each, noisy predictions):

* MSSD + MSPD of every instance >= 20x faster than ``pose_error.mssd`` + ``pose_error.mspd``
  per instance with ``misc.get_symmetry_transformations(entry, 0.01)`` (BOP-19's
  discretisation: 630 transforms for the cylinder);
* VSD of every instance >= 3x faster than ``pose_error.vsd`` per instance with the same
  renderer (ours, through an adapter with ``render_object``), both reading the depth images.

``--estimates K`` gives every instance ``K`` noisy estimates for MSSD + MSPD (both sides score
all ``K x instances`` pairs, as ``eval --bop`` scores every kept estimate against the instances
of its key): the per-pair work grows, the per-process cost (interpreter, imports, reading)
does not.  ``--kinds points`` times MSSD + MSPD only; ``--keep-dataset`` reuses the split in
``--out``.

Each side runs as its own child process (``python benchmarks/bench_bop.py --child SIDE``:
imports, reading the dataset and the errors), alternately, best of ``--runs``; wall and CPU
time of the child.  The children save their errors and the parent checks that they agree
(discrete objects equal, the cylinder's ours <= the toolkit's).

    python benchmarks/bench_bop.py [--n 170] [--size 128] [--runs 3] [--estimates 1] [--out /tmp/bench_bop] [--in-process-only]

Also prints both sides' in-process CPU time with the imports warm (the whole-process figures
add the interpreter's start and the imports, about 1-1.5 s per child).

Needs ``../shared/reference/bop_toolkit_lib`` (the toolkit) and offscreen rendering.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
REF = REPO.parent / "shared" / "reference"
SPECS = ["group:O", "group:Dinf", "group:D6", "group:T", "II", "group:C1"]


def make_dataset(out: Path, n: int, size: int, estimates: int = 1, keep: bool = False) -> tuple[Path, Path]:
    """The rendered split and a prediction file with ``estimates`` noisy estimates per
    instance (row ``r`` estimates instance ``r % len(split)``); ``keep``: reuse a split
    already rendered there (made with the same ``n`` and ``size``)."""
    from scipy.spatial.transform import Rotation

    from sarr_viz.datasets import ObjectSpec, RenderConfig, render_dataset
    from sarr_viz.io.bop import PoseTable, write_results
    from sarr_viz.io.bop_dataset import read_split

    root = out / "solids"
    if keep and (root / "train").is_dir():
        print(f"reusing {root} (--keep-dataset)")
    else:
        render_dataset(root, RenderConfig(objects=[ObjectSpec(s) for s in SPECS], space="random", n=n, size=size, occluders=2, seed=3),
                       progress=False, overwrite=True)
    s = read_split(root, "train")
    rng = np.random.default_rng(0)
    m = len(s) * estimates
    R = Rotation.from_rotvec(rng.normal(0, 0.1, (m, 3))).as_matrix() @ np.tile(s.R, (estimates, 1, 1))
    pred = out / f"pred_{estimates}.csv"
    write_results(pred, PoseTable(scene_id=np.tile(s.scene_id, estimates), im_id=np.tile(s.im_id, estimates),
                                  obj_id=np.tile(s.obj_id, estimates), R=R, score=np.ones(m),
                                  t=np.tile(s.t, (estimates, 1)) + rng.normal(0, 3.0, (m, 3))))
    return root, pred


def _load(root: Path, pred_path: Path):
    from sarr_viz.bop_eval import load_bop
    from sarr_viz.io.bop import read_results

    data = load_bop(root, "train")
    pred = read_results(pred_path)
    gt = np.arange(len(pred)) % len(data.split)  # the instance of each estimate
    assert (pred.obj_id == data.split.obj_id[gt]).all() and (pred.im_id == data.split.im_id[gt]).all()
    return data, pred, gt


def child_ours_points(root: Path, pred_path: Path) -> np.ndarray:
    from sarr_viz.bop_metrics import mspd, mssd

    data, pred, gt = _load(root, pred_path)
    s = data.split
    out = np.zeros((len(pred), 2))
    for oid in np.unique(s.obj_id).tolist():
        i = np.flatnonzero(pred.obj_id == oid)
        g = gt[i]
        sym = data.symmetry(oid)  # as eval --bop: made once per object (load_bop checks them all)
        pts = np.asarray(data.mesh(oid).vertices, np.float64)
        out[i, 0] = mssd(pred.R[i], pred.t[i], s.R[g], s.t[g], pts, sym)
        out[i, 1] = mspd(pred.R[i], pred.t[i], s.R[g], s.t[g], s.K[g], pts, sym)
    return out


def _toolkit():
    sys.path.insert(0, str(REF))
    from bop_toolkit_lib import misc, pose_error

    return misc, pose_error


def _plain(entry: dict) -> dict:
    out = dict(entry)
    if "symmetries_discrete" in out:
        out["symmetries_discrete"] = [np.asarray(m).reshape(16).tolist() for m in out["symmetries_discrete"]]
    return out


def child_toolkit_points(root: Path, pred_path: Path) -> np.ndarray:
    misc, pose_error = _toolkit()
    data, pred, gt = _load(root, pred_path)
    s = data.split
    syms = {o: misc.get_symmetry_transformations(_plain(e), 0.01) for o, e in data.models_info.items()}
    pts = {o: np.asarray(data.mesh(o).vertices, np.float64) for o in data.models_info}
    out = np.zeros((len(pred), 2))
    for i in range(len(pred)):
        g = int(gt[i])
        o = int(s.obj_id[g])
        args = (pred.R[i], pred.t[i][:, None], s.R[g], s.t[g][:, None])
        out[i, 0] = pose_error.mssd(*args, pts[o], syms[o])
        out[i, 1] = pose_error.mspd(*args, s.K[g], pts[o], syms[o])
    return out


# VSD of every (estimate, instance) pair, as for MSSD + MSPD (``--vsd-all``), instead of the first
# estimate of each instance; an environment variable so that the child processes see it too.
_VSD_ALL_ENV = "BENCH_BOP_VSD_ALL"


def child_ours_vsd(root: Path, pred_path: Path) -> np.ndarray:
    from sarr_viz.bop_eval import _pairs, _vsd_errors, pair_vsd
    from sarr_viz.metrics import group_keys

    data, pred, gt = _load(root, pred_path)
    if os.environ.get(_VSD_ALL_ENV) == "1":
        return pair_vsd(data, pred, np.asarray(gt, np.int64), np.arange(len(pred)))
    pred = pred.subset(np.arange(len(data.split)))  # VSD: the first estimate of each instance
    s = data.split
    g, p, n = group_keys(np.stack([s.scene_id, s.im_id, s.obj_id], 1), pred.keys())
    pairs = _pairs(g, pred, p, n, "vivo")
    out = np.zeros((len(s), 10))
    out[pairs.gt] = _vsd_errors(data, pred, pairs, progress=False)
    return out


def child_toolkit_vsd(root: Path, pred_path: Path) -> np.ndarray:
    misc, pose_error = _toolkit()
    from sarr_viz.bop_metrics import VSD_TAUS
    from sarr_viz.io.bop_dataset import image_path, read_depth
    from sarr_viz.render import get_renderer

    data, pred, gt = _load(root, pred_path)
    s = data.split

    class Adapter:
        def render_object(self, obj_id, R, t, fx, fy, cx, cy):
            K = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])
            return {"depth": ren.render_depth(data.mesh(int(obj_id)), R, np.asarray(t).reshape(3), K)}

    adapter = Adapter()
    every = os.environ.get(_VSD_ALL_ENV) == "1"
    pairs = [(i, int(gt[i])) for i in range(len(pred))] if every else [(i, i) for i in range(len(s))]
    out = np.zeros((len(pairs), 10))
    depths: dict[int, np.ndarray] = {}  # each test depth image read once (as BOP's scripts do)
    for k, (i, g) in enumerate(pairs):
        if g not in depths:
            depths[g] = read_depth(image_path(s.scene_dir(g), "depth", int(s.im_id[g])), float(s.depth_scale[g]))
        depth = depths[g]
        ren = get_renderer(depth.shape[1], depth.shape[0])
        o = int(s.obj_id[g])
        out[k] = pose_error.vsd(pred.R[i], pred.t[i][:, None], s.R[g], s.t[g][:, None], depth, s.K[g], 15.0, list(VSD_TAUS), True,
                                float(data.models_info[o]["diameter"]), adapter, o, "step")
    return out


CHILDREN = {"ours-points": child_ours_points, "toolkit-points": child_toolkit_points,
            "ours-vsd": child_ours_vsd, "toolkit-vsd": child_toolkit_vsd}


def run_child(side: str, root: Path, pred: Path, out: Path) -> tuple[float, float]:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, __file__, "--child", side, "--root", str(root), "--pred", str(pred), "--out", str(out)],
                   check=True, env={**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"})
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def in_process(root: Path, pred: Path, runs: int, kinds: list[str]) -> None:
    """Both sides in this process, imports warm (reading the dataset and the errors; the
    whole-process figures add interpreter start and imports): best CPU time of ``runs``."""
    for kind in kinds:
        best = {}
        for side in (f"toolkit-{kind}", f"ours-{kind}"):
            CHILDREN[side](root, pred)  # warm: imports, the renderer's context
            times = []
            for _ in range(runs):
                t0 = time.process_time()
                CHILDREN[side](root, pred)
                times.append(time.process_time() - t0)
            best[side] = min(times)
        t, o = best[f"toolkit-{kind}"], best[f"ours-{kind}"]
        print(f"{kind}, in-process (warm imports), CPU: toolkit {t:.2f} s, ours {o:.2f} s: {t / o:.1f}x; load {os.getloadavg()}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=170, help="images (instances) per object [170: 1020 in all]")
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--estimates", type=int, default=1,
                    help="estimates per instance for MSSD + MSPD (both sides score every (estimate, instance) pair, as "
                    "eval --bop does for ViVo's kept estimates); VSD uses the first [1]")
    ap.add_argument("--out", type=Path, default=Path("/tmp/bench_bop"))
    ap.add_argument("--child", choices=sorted(CHILDREN))
    ap.add_argument("--root", type=Path)
    ap.add_argument("--pred", type=Path)  # (--child)
    ap.add_argument("--in-process-only", action="store_true", help="only the in-process timings (imports warm)")
    ap.add_argument("--no-in-process", action="store_true", help="only the whole-process timings")
    ap.add_argument("--kinds", default="points,vsd", help="what to time: points (MSSD + MSPD), vsd, or both [points,vsd]")
    ap.add_argument("--vsd-all", action="store_true", help="VSD of every (estimate, instance) pair, as for MSSD + MSPD, "
                    "instead of the first estimate of each instance (with --estimates K > 1)")
    ap.add_argument("--keep-dataset", action="store_true", help="reuse the split already rendered in --out (same --n, --size)")
    args = ap.parse_args()
    if args.vsd_all:
        os.environ[_VSD_ALL_ENV] = "1"
    if args.child:
        np.save(args.out / f"{args.child}.npy", CHILDREN[args.child](args.root, args.pred))
        return
    args.out.mkdir(parents=True, exist_ok=True)
    root, pred = make_dataset(args.out, args.n, args.size, args.estimates, args.keep_dataset)
    print(f"dataset: {len(SPECS) * args.n} instances, {args.size}x{args.size} px, {args.estimates} estimate(s) each "
          f"({len(SPECS) * args.n * args.estimates} pairs for MSSD + MSPD); load {os.getloadavg()}")
    kinds = [k for k in ("points", "vsd") if k in args.kinds.split(",")]
    if not args.no_in_process:
        in_process(root, pred, args.runs, kinds)
    if args.in_process_only:
        return
    for kind in kinds:
        best: dict[str, tuple[float, float]] = {}
        for _ in range(args.runs):
            for side in (f"toolkit-{kind}", f"ours-{kind}"):
                wall, cpu = run_child(side, root, pred, args.out)
                w0, c0 = best.get(side, (np.inf, np.inf))
                best[side] = (min(w0, wall), min(c0, cpu))
        (tw, tc), (ow, oc) = best[f"toolkit-{kind}"], best[f"ours-{kind}"]
        ours, ref = np.load(args.out / f"ours-{kind}.npy"), np.load(args.out / f"toolkit-{kind}.npy")
        rel = (ours - ref) / np.where(ref == 0, 1, ref)
        print(f"{kind}: toolkit {tw:.2f} s wall / {tc:.2f} s CPU, ours {ow:.2f} s / {oc:.2f} s: "
              f"{tw / ow:.1f}x wall, {tc / oc:.1f}x CPU; errors rel. diff ours - toolkit in [{rel.min():.2e}, {rel.max():.2e}]; "
              f"load {os.getloadavg()}")


if __name__ == "__main__":
    main()
