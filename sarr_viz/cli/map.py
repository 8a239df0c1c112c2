"""``sarr-viz map IN.csv --out OUT.csv``: canonicalize the rotations of a BOP results CSV."""

from __future__ import annotations

import argparse
import sys

from ..mapping import map_file
from .common import add_class_map_args, add_lenient_arg, class_map_from_args, print_warnings


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "map",
        help="canonicalize every rotation of a BOP results CSV with its object's symmetry class",
        description=(
            "Read a BOP results CSV (columns by header name; extra columns, CRLF and quoted line breaks are kept "
            "or accepted), replace each R by its canonic rotation R|C for the object's symmetry class, and write the "
            "same CSV atomically. Matrices off SO(3) by less than 1e-3 are re-orthonormalised silently; nan "
            "rotations pass through. Classes whose fold is not valid on SO(3) (measured: P1 on random poses, "
            "e.g. kappa 1,3,1) are refused unless --force."
        ),
        epilog="example: sarr-viz map gt_tless-test.csv --dataset tless --targets test_targets_bop19.json --out canonic.csv",
    )
    p.add_argument("input", metavar="IN.csv", help="BOP results CSV (ground truth or predictions)")
    p.add_argument("--out", "-o", required=True, metavar="OUT.csv", help="where to write the canonic CSV")
    add_class_map_args(p)
    p.add_argument("--targets", metavar="FILE.json", help="BOP-19 targets: keep the first inst_count rows per target, drop the rest")
    p.add_argument("--sarr", action="store_true", help="add the six SARR components and the kappa as extra columns")
    p.add_argument("--repair", action="store_true", help="project matrices far off SO(3) (or with det < 0) instead of failing")
    add_lenient_arg(p, "matrices that are not rotations are written as nan (unless --repair)")
    p.add_argument(
        "--force",
        action="store_true",
        help="map classes whose fold is not valid on SO(3) anyway (canonic poses may not look like the input)",
    )
    p.add_argument(
        "--frame-change",
        action="store_true",
        help="for CUB_XZ / CUB_YZ, canonicalize in the frame that puts the 4-fold axis on z (correct on SO(3))",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    cmap = class_map_from_args(args)
    with print_warnings("map"):
        report = map_file(
            args.input, args.out, cmap, targets=args.targets, repair=args.repair, with_sarr=args.sarr,
            frame_change=args.frame_change, lenient=args.lenient, force=args.force,
        )
    warn = lambda msg: print(f"sarr-viz map: warning: {msg}", file=sys.stderr)  # noqa: E731
    for line in report.forced:
        warn(line)
    if report.invalid_rows:
        warn(f"{report.invalid_rows} rows are not rotation matrices (first {report.first_invalid}); written as nan (--lenient)")
    if report.nan_rows:
        warn(f"{report.nan_rows} rows have nan rotations (passed through as nan)")
    print(f"{args.out}: {report.summary()}")
    return 0
