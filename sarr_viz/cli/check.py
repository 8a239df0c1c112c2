"""``sarr-viz check``: where SARR and the harmonic embedding hold (P1-P4, P6 on a rotation grid), per class or group and space."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from ..analysis import DEFAULT_SPACES, REPRESENTATIONS, check, check_all, format_table
from ..errors import InputError
from ..geometry.detect import detect_symmetry
from ..io.jsonfile import write_json
from ..representations import get_representation
from ..symmetry import resolve_group

REPRS = REPRESENTATIONS  # the codecs sarr-viz check measures


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "check",
        help="measure P1-P4 and P6 of SARR or the harmonic embedding on a rotation grid (the 'where it holds' table)",
        description=(
            "For a class (or kappa, or mesh) or a rotation group and a rotation space, measure on the grid: P1 worst "
            "d_G(R, decode(encode(R))) in degrees; P2 pairs of visually identical poses (R and R @ g for g in G, and grid "
            "poses that look the same) whose values differ; P3 worst idempotence error; P4 the local Lipschitz constant "
            "w.r.t. d_G at every pose (rotations within one grid step on the whole grid, across every seam, and small turns "
            "across the symmetry boundary) with a jump test; P6 the injectivity margin min |dvalue| / d_G over neighbour, "
            "random grid, coinciding and random SO(3) pairs (must be > 0). --repr harmonic measures the harmonic embedding "
            "(SPEC §9), which exists for every group. Gimbal-lock neighbourhoods are reported separately. --mesh judges "
            "P1/P2 from the geometry too (does the kappa fit the mesh?). Exit 0 when every property holds or fails only "
            "where SPEC/the paper say it must (table: no*), 1 when one fails unexpectedly (NO!) or, with --strict, at all."
        ),
        epilog="examples: sarr-viz check --class II --space T | sarr-viz check --group I --repr harmonic | "
        "sarr-viz check --all --json --out holds.json | sarr-viz check --all --repr sarr | "
        "sarr-viz check --kappa 1,1,6 --mesh gear.ply --space so3",
    )
    what = p.add_mutually_exclusive_group()
    what.add_argument("--class", "--kappa", dest="sym", metavar="C", help="class name (II, tless:II, itodd:IX, CUB_XY) or kappa (1,1,inf)")
    what.add_argument(
        "--group", metavar="SPEC",
        help="a rotation group: C4, D6, T, O, I (icosahedral), Cinf, Dinf, SO3, NAME@rx,ry,rz (frame as a rotation vector, "
        "radians), NAME@axis=x,y,z, group:FILE.json (default space so3)",
    )
    what.add_argument(
        "--all", action="store_true",
        help="every shipped class on T and SO(3) (10 deg grid unless --step), SARR and harmonic, and the harmonic embedding "
        "of C2-C12, D2-D12, T, O, I, Cinf, Dinf, SO3 aligned and in 3 fixed random frames on SO(3)",
    )
    p.add_argument("--repr", choices=REPRS, help="the representation: sarr (default) or harmonic; with --all only that one's rows")
    p.add_argument("--mesh", metavar="MESH", help="also judge from this mesh's geometry whether the kappa fits (kappa detected if no --class)")
    p.add_argument("--mesh-tol-mm", type=float, metavar="X", help="distance tolerance for --mesh (default: strict detection tolerance)")
    p.add_argument("--space", action="append", metavar="S", help="T, T1, T2, so3 or random (repeatable; default T, so3 for --group, T and so3 with --all)")
    p.add_argument(
        "--step", type=float, metavar="DEG",
        help="grid step in degrees, a divisor of 360 (SO(3): 2..90, default 10; T: gamma step 0.5..90, default 5)",
    )
    p.add_argument("-n", type=int, default=5000, metavar="N", help="poses of a random grid (default 5000)")
    p.add_argument("--seed", type=int, default=0, help="seed of a random grid")
    p.add_argument("--json", action="store_true", help="print JSON: one record per representation, class or group and space")
    p.add_argument("--out", metavar="FILE.json", help="also write the JSON records to this file (atomic)")
    p.add_argument("--per-pose", action="store_true", help="include the per-pose arrays in the JSON")
    p.add_argument(
        "--frame-change",
        action="store_true",
        help="CUB_XZ / CUB_YZ: compute SARR in the frame that puts the 4-fold axis on z (SPEC §3's fix)",
    )
    p.add_argument("--strict", action="store_true", help="exit 1 on any failure, expected or not")
    p.set_defaults(func=run)


def _target(args: argparse.Namespace, rep: str) -> Any:
    """The class, kappa or group the flags name (a kappa detected from --mesh when none is given)."""
    if args.group is not None:
        group = resolve_group(args.group, prefer="group")
        if get_representation(rep).needs_kappa and group.exact_kappa() is None:
            raise InputError(
                f"--group {args.group}: {group.type_name} (order {group.to_json()['order']}) has no per-axis kappa, "
                "so SARR cannot express it; use --repr harmonic"
            )
        return group
    if args.sym is not None:
        return args.sym
    if not args.mesh:
        raise InputError("give --class C (or a kappa), --group SPEC, --all, or --mesh MESH")

    det = detect_symmetry(args.mesh)
    if not det.kappa_exact:  # a kappa that is only part of the mesh's group is not its symmetry
        raise InputError(
            f"{args.mesh}: detected group {det.group.type_name}; {det.covers}, so SARR cannot express it: "
            f"check the group with --repr harmonic --group {det.group.spec()}"
        )
    print(f"{args.mesh}: detected kappa {det.kappa_str}", file=sys.stderr)
    return det.kappa


def _results(args: argparse.Namespace) -> list:
    if args.all:
        if args.mesh:
            raise InputError("--mesh checks one kappa; give --class with it, not --all")
        return check_all(
            spaces=tuple(args.space) if args.space else DEFAULT_SPACES, step=10 if args.step is None else args.step,
            n=args.n, seed=args.seed, progress=sys.stderr.isatty(), frame_change=args.frame_change,
            representations=(args.repr,) if args.repr else REPRS,
        )
    rep = args.repr or "sarr"
    per_kappa = get_representation(rep).needs_kappa  # SARR: one kappa class; harmonic: any group
    if not per_kappa and args.mesh:
        raise InputError(f"--mesh judges SARR's canonic poses against the geometry; it does not apply to --repr {rep}")
    if not per_kappa and args.frame_change:
        raise InputError("--frame-change applies to SARR; the harmonic embedding needs no frame change")
    target = _target(args, rep)
    spaces = tuple(args.space) if args.space else (("so3",) if args.group is not None else ("T",))
    return [
        check(
            target, s, step=args.step, n=args.n, seed=args.seed, mesh=args.mesh, mesh_tol_mm=args.mesh_tol_mm,
            frame_change=args.frame_change, representation=rep,
        )
        for s in spaces
    ]


def run(args: argparse.Namespace) -> int:
    results = _results(args)
    records = [r.to_dict(per_pose=args.per_pose) for r in results]
    if args.out:
        write_json(args.out, records, indent=1)
    if args.json:
        print(json.dumps(records))
    else:
        print(format_table(results))
        if args.out:
            print(f"\n{args.out}: wrote {len(records)} records")
    failed = any(not r.all_hold for r in results) if args.strict else any(not r.ok for r in results)
    return 1 if failed else 0
