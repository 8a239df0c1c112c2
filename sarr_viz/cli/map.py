"""``sarr-viz map IN.csv --out OUT.csv``: canonicalize the rotations of a BOP results CSV."""

from __future__ import annotations

import argparse
import sys

from .common import add_class_map_args, class_map_from_args


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "map",
        help="canonicalize every rotation of a BOP results CSV with its object's symmetry class",
        description=(
            "Read a BOP results CSV (columns by header name; extra columns, CRLF and quoted line breaks are kept "
            "or accepted), replace each R by its canonic rotation R|C for the object's symmetry class, and write the "
            "same CSV atomically. Matrices off SO(3) by less than 1e-3 are re-orthonormalised silently; nan "
            "rotations pass through."
        ),
        epilog="example: sarr-viz map gt_tless-test.csv --dataset tless --targets test_targets_bop19.json --out canonic.csv",
    )
    p.add_argument("input", metavar="IN.csv", help="BOP results CSV (ground truth or predictions)")
    p.add_argument("--out", "-o", required=True, metavar="OUT.csv", help="where to write the canonic CSV")
    add_class_map_args(p)
    p.add_argument("--targets", metavar="FILE.json", help="BOP-19 targets: keep the first inst_count rows per target, drop the rest")
    p.add_argument("--sarr", action="store_true", help="add the six SARR components and the kappa as extra columns")
    p.add_argument("--repair", action="store_true", help="project matrices far off SO(3) (or with det < 0) instead of failing")
    p.add_argument(
        "--frame-change",
        action="store_true",
        help="for CUB_XZ / CUB_YZ, canonicalize in the frame that puts the 4-fold axis on z (correct on SO(3))",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import warnings

    from ..mapping import map_file

    cmap = class_map_from_args(args)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RuntimeWarning)
        report = map_file(
            args.input, args.out, cmap, targets=args.targets, repair=args.repair, with_sarr=args.sarr, frame_change=args.frame_change
        )
    for w in caught:
        print(f"sarr-viz map: warning: {w.message}", file=sys.stderr)
    if report.nan_rows:
        print(f"sarr-viz map: warning: {report.nan_rows} rows have nan rotations (passed through as nan)", file=sys.stderr)
    print(f"{args.out}: {report.summary()}")
    return 0
