"""``sarr-viz track PRED.csv --out OUT.csv``: the same symmetric copy of each object over the frames."""

from __future__ import annotations

import argparse
import sys

from ..mapping import ClassMap, resolve_object_class
from ..track import FLIP_DG_DEG, FLIP_RAW_DEG, MAX_LINK_MM, track_file
from .common import add_class_map_args, add_lenient_arg, class_map_from_args, print_warnings


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "track",
        help="remove flips between symmetric copies: each prediction becomes the copy nearest its track's last one",
        description=(
            "Read a BOP results CSV of predictions. Within each scene, frames are taken in im_id order and each "
            "object's instances are linked across frames by translation (the camera motion between frames is fitted "
            "to the objects and the tracks carried along; minimum-cost assignment; a new track where no instance is "
            "near). Every R is replaced by the member R@g of its symmetry class nearest the previous output of its "
            "track (closed form for continuous symmetries); the first pose of a track is its canonic pose (or, without "
            "a valid kappa fold, the member nearest the identity). d_G to the input is 0 on every row, so nothing "
            "changes visually and AR_S is the same. Writes the same CSV atomically and prints per object the flips "
            f"removed (a consecutive raw change over {FLIP_RAW_DEG:g} deg while d_G is under {FLIP_DG_DEG:g} deg)."
        ),
        epilog="example: sarr-viz track vidal-sensors18_tless-test.csv --dataset tless --out tracked.csv",
    )
    p.add_argument("input", metavar="PRED.csv", help="BOP results CSV (predictions over the frames of scenes)")
    p.add_argument("--out", "-o", required=True, metavar="OUT.csv", help="where to write the tracked CSV")
    g = add_class_map_args(p)
    g.add_argument("--group", metavar="G", help="one rotation group for every row: O, D6, T@0.1,0.2,0.3, group:FILE.json")
    p.add_argument(
        "--max-distance", type=float, default=MAX_LINK_MM, metavar="MM",
        help=f"farthest an instance may be from a track's carried translation to continue it (mm; default {MAX_LINK_MM:g}; inf links all)",
    )
    p.add_argument(
        "--motion", choices=("camera", "none"), default="camera",
        help="camera (default): carry tracks by the camera motion fitted between frames (static scenes, as in BOP); "
        "none: objects move, the camera does not",
    )
    p.add_argument("--track-ids", action="store_true", help="add a 'track' column (track id of each row, -1 untracked)")
    add_lenient_arg(p, "matrices that are not rotations are written as nan")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.group is not None:
        cmap = ClassMap.from_args(kappa=resolve_object_class(args.group, prefer="group"))
    else:
        cmap = class_map_from_args(args)
    with print_warnings("track"):
        report = track_file(
            args.input, args.out, cmap, max_distance=args.max_distance, lenient=args.lenient, with_track_ids=args.track_ids, motion=args.motion
        )
    if report.invalid_rows:
        print(f"sarr-viz track: warning: {report.invalid_rows} rows are not rotations (first {report.first_invalid}); "
              "written as nan (--lenient)", file=sys.stderr)
    for obj in report.per_object:
        print(obj.line())
    print(f"{args.out}: {report.summary()}")
    return 0
