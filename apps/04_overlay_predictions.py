"""04 — Overlay a prediction file on its ground truth.

Scores a BOP results CSV against a ground truth (ViVo, the ground truth canonicalized by
the objects' symmetry classes), lists the instances from the largest error down, and
shows the selected one as meshes with axes: ground truth (green), canonic ground truth
(orange) and prediction (blue).  Tick "All instances in Euler space" to see every
instance as a point with a line from ground truth to prediction.  Defaults to the
authors' T-LESS canonic ground truth and the Vidal et al. submission in ../shared/data.

    python apps/04_overlay_predictions.py --gt gt.csv --pred pred.csv --dataset tless
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sarr_viz.app import ExplorerServer, initial_settings

REF = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "reference" / "tless"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--gt", default=str(REF / "tless_gt_bop19_canonic-test.csv"), help="ground-truth CSV")
    p.add_argument("--pred", default=str(REF / "predictions" / "vidal-sensors18_tless-test.csv"), help="prediction CSV")
    p.add_argument("--dataset", default="tless", choices=("tless", "itodd"), help="the objects' classes")
    p.add_argument("--models", help="BOP models folder (obj_XXXXXX.ply); default: the class glyphs")
    p.add_argument("--port", type=int, default=8080)
    p.add_argument("--smoke", action="store_true", help="no browser: score, print the worst instances, exit")
    args = p.parse_args(argv)

    for f in (args.gt, args.pred):
        if not Path(f).is_file():
            print(f"{f}: no such file (give --gt and --pred)", file=sys.stderr)
            return 2
    server = ExplorerServer(port=0 if args.smoke else args.port, settings=initial_settings("tless:II"), environment_map=not args.smoke)
    try:
        server.preload_predictions(args.gt, args.pred, dataset=args.dataset, models=args.models)
    except Exception:
        server.stop()
        raise
    server.run((lambda s: worst_and_best(s, server.preloaded)) if args.smoke else None)
    return 0


def worst_and_best(s, ps) -> None:
    """Show the scored file in a session; print the worst instances and the best one."""
    s.show_prediction_set(ps)
    print(ps.summary_markdown().replace("**", ""))
    for r in (0, 1, 2, len(ps) - 1):
        inst = s.select_instance(r)
        print(f"  {inst.label}  (d_G {inst.visual_error_deg:.1f} deg, class {inst.class_name})")
    s.show_all_instances(True)


if __name__ == "__main__":
    sys.exit(main())
