"""``sarr-viz eval --gt GT.csv --pred PRED.csv``: AR_C / AR_S for SiSo and ViVo."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from ..errors import InputError
from ..evaluate import evaluate
from ..io.atomic import check_writable
from .common import add_class_map_args, add_lenient_arg, class_map_from_args, print_warnings


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "eval",
        help="score rotation estimates: AR_C (symmetry-sensitive) and AR_S (d_G), SiSo and ViVo",
        description=(
            "Rotational error e of every ground-truth instance and AR_C = mean recall at 2, 5, 10, 15, 25, 40 deg "
            "against the (canonic) ground truth; missing, nan or unmatched predictions count 180 deg. SiSo scores "
            "one instance per (scene_id, im_id, obj_id) against the first prediction of that key; ViVo matches all "
            "instances to the predictions of their key by minimum-cost assignment. With symmetry classes "
            "(--dataset/--classes/--kappa) it also reports AR_S, the same recalls on the symmetry-invariant visual "
            "distance d_G, and a per-class breakdown. Predictions are scored as given unless --canonicalize-pred."
        ),
        epilog=(
            "example (the paper's T-LESS figures, AR_C 22.6 / 19.5): sarr-viz eval "
            "--gt tless_gt_bop19_canonic-test.csv --pred vidal-sensors18_tless-test.csv --dataset tless; "
            "from the raw BOP ground truth: sarr-viz eval --gt gt_tless-test.csv --canonicalize-gt "
            "--targets test_targets_bop19.json --pred vidal-sensors18_tless-test.csv --dataset tless; "
            "a rotation-matrix network's file as the authors scored it, with AR_G (AR_C 38.8 / 36.3, AR_G 64.1 / 63.7): "
            "sarr-viz eval --gt tless_gt_bop19_canonic-test.csv --pred rotmat-canon-object_tless-test.csv --dataset tless "
            "--as-published --grouped-primitives ES6D_tless_gp.json"
        ),
    )
    p.add_argument("--gt", metavar="GT.csv", help="ground truth, BOP results CSV (canonic, or raw with --canonicalize-gt); not with --bop")
    p.add_argument("--pred", required=True, metavar="PRED.csv", help="predictions, BOP results CSV")
    add_class_map_args(p, required=False)
    p.add_argument("--task", choices=("siso", "vivo", "both"), default="both", help="which task(s) to score (default both)")
    p.add_argument(
        "--siso",
        choices=("first", "most-visible"),
        default="first",
        help="SiSo instance per key: the first ground-truth row in file order (default; the published figures) "
        "or the most visible one (visib_fract from --gt-info, else the ground truth's score column)",
    )
    p.add_argument("--gt-info", metavar="PATH", help="scene_gt_info.json, or a BOP split folder holding <scene>/scene_gt_info.json")
    p.add_argument("--targets", metavar="FILE.json", help="BOP targets: keep the first inst_count ground-truth rows per target")
    p.add_argument("--canonicalize-gt", action="store_true", help="canonicalize the ground truth first (a raw BOP ground truth)")
    p.add_argument(
        "--canonicalize-pred",
        action="store_true",
        help="canonicalize the predictions first (scores a method that ignores symmetry by its canonic pose)",
    )
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--strict", action="store_true", help="fail on skipped predictions, nan rotations or instances without a prediction")
    add_lenient_arg(mode, "predicted or ground-truth matrices that are not rotations (det < 0, off SO(3)) score 180 deg "
                    "(a file where more than half of the predictions are not rotations is refused: see --as-published, --project)")
    _add_published_args(p)
    p.add_argument("--json", metavar="OUT.json", help="also write the figures as JSON (AR values in percent, unrounded)")
    p.add_argument("--no-per-object", action="store_true", help="leave the per-object rows out of the printed table")
    _add_bop_args(p)
    p.set_defaults(func=run)


def _add_published_args(p: argparse.ArgumentParser) -> None:
    """``--as-published``, ``--project`` and ``--grouped-primitives`` (AR_G)."""
    how = p.add_mutually_exclusive_group()
    how.add_argument(
        "--as-published",
        action="store_true",
        help="the authors' released semantics, to reproduce the paper's figures from their files: predicted matrices "
        "scored as given by the trace formula arccos(clip((tr(R_pred R_gt^-1) - 1) / 2, -1, 1)) even where they are "
        "not rotations (AR_S on their SVD projection), nan predictions are no candidates, SiSo keeps the first row of "
        "each run of (im_id, obj_id) and then the best match, files read as --lenient does with a one-number R as the "
        "identity, AR_G leaves out instances without a prediction; one warning counts what it did. "
        "The default refuses non-rotations: they are not poses (docs/eval.md, 'Reproducing the paper')",
    )
    how.add_argument(
        "--project",
        action="store_true",
        help="score the SVD projection onto SO(3) of each predicted matrix that is not a rotation (counted in a warning)",
    )
    p.add_argument(
        "--grouped-primitives",
        metavar="FILE.json",
        help="ES6D grouped primitives (e.g. ES6D_tless_gp.json, points in metres): adds AR_G, the A(M)GPD(-S) AUC "
        "(0-10 cm, distances above 5 cm fail) of the AR_C matches: overall, class mean, the authors' '<2cm' rate "
        "(their code's threshold is 1 cm), per class and per object; an instance without a prediction fails "
        "(--as-published: left out)",
    )


def _add_bop_args(p: argparse.ArgumentParser) -> None:
    """``--bop DATASET_DIR``: BOP's own errors (VSD, MSSD, MSPD) beside AR_C / AR_S."""
    g = p.add_argument_group(
        "BOP-19 scores (AR_VSD, AR_MSSD, AR_MSPD, AR_BOP)",
        "with --bop the split's scene_gt.json is the ground truth (no --gt); predictions need translations; "
        "matching is BOP's (greedy by score, per threshold), see docs/eval.md",
    )
    g.add_argument("--bop", metavar="DATASET_DIR", help="a BOP dataset folder: models/ with models_info.json and the split's "
                   "scenes (scene_gt.json, scene_camera.json, depth/); AR_S uses its classes.json unless --dataset/--classes/--kappa")
    g.add_argument("--split", default="test", help="the split folder of --bop (default test; train for a rendered dataset)")
    g.add_argument("--models-info", metavar="FILE.json", help="models_info.json instead of DATASET_DIR/models/models_info.json")
    g.add_argument("--models", metavar="DIR", help="the folder of obj_<id:06d>.ply (default: the folder of models_info.json)")
    g.add_argument("--no-progress", action="store_true", help="no progress bar while rendering for VSD")
    g.add_argument("--vsd-delta", metavar="MM", help="VSD's visibility tolerance delta in mm (a positive number), instead of "
                   "BOP-19's for the dataset folder's name (itodd 5, the other BOP datasets and unknown names 15)")


def _run_bop(args: argparse.Namespace, cmap: Any, options: dict[str, Any]) -> Any:
    from ..bop_eval import evaluate_bop  # lazy: the renderer and the models only where --bop asks

    if args.gt:
        raise InputError("--gt and --bop exclude each other: with --bop the split's scene_gt.json is the ground truth")
    return evaluate_bop(args.bop, args.pred, split=args.split, class_map=cmap, models_info=args.models_info,
                        models=args.models, progress=not args.no_progress, vsd_delta=args.vsd_delta, **options)


def run(args: argparse.Namespace) -> int:

    if args.json:
        check_writable(args.json)  # before the work, not after
    cmap = class_map_from_args(args, optional=True)
    options = dict(task=args.task, siso=args.siso, gt_info=args.gt_info, canonicalize_gt=args.canonicalize_gt,
                   canonicalize_pred=args.canonicalize_pred, targets=args.targets, strict=args.strict, lenient=args.lenient,
                   as_published=args.as_published, project=args.project, grouped_primitives=args.grouped_primitives)
    if not args.gt and not args.bop:
        raise InputError("give the ground truth: --gt GT.csv, or --bop DATASET_DIR (its split's scene_gt.json)")
    if args.vsd_delta is not None and not args.bop:
        raise InputError("--vsd-delta needs --bop DATASET_DIR (it is VSD's tolerance)")
    with print_warnings("eval"):
        result = _run_bop(args, cmap, options) if args.bop else evaluate(args.gt, args.pred, cmap, **options)
    for w in result.warnings:
        print(f"sarr-viz eval: warning: {w}", file=sys.stderr)
    sys.stdout.write(result.format_table(per_object=not args.no_per_object))
    if args.json:
        result.write_json(args.json)
        print(f"wrote {args.json}")
    return 0
