"""``sarr-viz detect MESH``: the rotation symmetry group of a mesh and its kappa; BOP models_info.json in and out."""

from __future__ import annotations

import argparse
import json
import sys

from ..errors import InputError
from ..geometry import entry_for_mesh, load_mesh
from ..geometry.detect import MAX_FOLD, detect_symmetry, sweep_text, tolerance_sweep
from ..geometry.mesh import to_mm
from ..io.atomic import check_writable
from ..io.models_info import check_models_info, merge_models_info, object_id_from_path, symmetry_from_models_info
from .common import add_units_arg


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "detect",
        help="find a mesh's whole rotation symmetry group (C_n, D_n, T, O, I, continuous) and its largest kappa",
        description=(
            "Find the mesh's rotation symmetry group: candidate axes come from the geometry (principal axes, convex-hull "
            "vertices, edge midpoints and face centres, cross products of axes found) as well as x, y, z; each is turned "
            "by 360/n degrees (n = 2 .. --max-fold, every multiple checked) and by irregular angles (continuous symmetry) "
            "and compared with itself: by default strictly (vertex-to-surface Hausdorff distance below 0.2% of the "
            "diameter), or with BOP's rule (vertex Hausdorff distance below max(15 mm, 0.1 x diameter)), or with "
            "--tol-mm. The accepted turns are closed into a group and identified. Prints the group type, order and axes, "
            "the largest kappa subgroup (the folds about x, y, z) and what it covers, the matching shipped class when the "
            "kappa is the whole group, off-centre symmetry, and the distance per candidate turn about x, y, z. "
            "--write-models-info writes/merges the mesh's BOP models_info.json entry with the full group; --models-info "
            "reads a models_info.json and reports each object's group and kappa from its symmetry annotations."
        ),
        epilog=(
            "examples: sarr-viz detect obj_000005.ply --json | "
            "sarr-viz detect obj_000005.ply --write-models-info models/models_info.json | "
            "sarr-viz detect --models-info models/models_info.json"
        ),
    )
    p.add_argument("mesh", nargs="?", metavar="MESH", help="PLY/OBJ/STL/GLB/OFF mesh in mm")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--tol-mm", type=float, metavar="X", help="tolerance in mm (vertex-to-surface distance unless --metric)")
    g.add_argument("--bop-rule", action="store_true", help="BOP's rule: vertex Hausdorff distance < max(15 mm, 0.1 x diameter)")
    p.add_argument("--metric", choices=("surface", "vertex"), help="distance: vertex-to-surface (strict default) or vertex-to-vertex (BOP)")
    p.add_argument("--max-fold", type=int, default=36, metavar="N", help=f"largest n-fold turn tested per axis, 2 .. {MAX_FOLD} (default 36)")
    p.add_argument("--centre", choices=("auto", "origin", "centroid"), default="auto", help="symmetry centre to test (default: both, report off-centre)")
    add_units_arg(p, "Distances are reported and --write-models-info written in mm whatever the input unit")
    p.add_argument("--scale", type=float, metavar="S", help="multiply coordinates first (e.g. 1000 for a mesh in metres)")
    p.add_argument("--sweep", action="store_true",
                   help="also report the group as a function of the tolerance, from 1e-5 to 1e-2 of the diameter: the "
                        "thresholds (mm) where it changes and the deviation of each turn that breaks there (in --json: \"sweep\")")
    p.add_argument("--json", action="store_true", help='print one JSON object ("group": {"type", "order", "axes"}, "kappa", "class", ...)')
    p.add_argument("--write-models-info", metavar="FILE.json", help="write or merge this mesh's entry (full group) into a BOP models_info.json")
    p.add_argument("--obj-id", type=int, metavar="ID", help="object id for --write-models-info (default: from obj_NNNNNN in the file name); filter for --models-info")
    p.add_argument("--models-info", metavar="FILE.json", help="read a BOP models_info.json and print each object's group and kappa from its symmetry annotations")
    p.set_defaults(func=run)


def _check_args(args: argparse.Namespace) -> None:
    """Every value checked before any work (one line naming the value, nothing written)."""
    if args.obj_id is not None and args.obj_id < 0:
        raise InputError(f"--obj-id must be a non-negative object id, got {args.obj_id}")
    if not 2 <= args.max_fold <= MAX_FOLD:
        raise InputError(f"--max-fold must be between 2 and {MAX_FOLD}, got {args.max_fold}")
    if args.models_info:
        if args.mesh or args.write_models_info:
            raise InputError("--models-info reads annotations; give it without MESH and --write-models-info")
        return
    if not args.mesh:
        raise InputError("give a MESH file to detect, or --models-info FILE.json")
    if args.write_models_info:
        check_models_info(args.write_models_info)
        check_writable(args.write_models_info)
        if args.obj_id is None and object_id_from_path(args.mesh) is None:
            raise InputError(f"{args.mesh}: cannot tell the object id from the file name (obj_NNNNNN); pass --obj-id")


def run(args: argparse.Namespace) -> int:
    _check_args(args)
    if args.models_info:
        return _from_models_info(args)
    mesh = load_mesh(args.mesh, scale=args.scale)
    mesh, units = to_mm(mesh, args.units, str(args.mesh))
    if units.warning:
        print(f"warning: {units.warning}", file=sys.stderr)
    det = detect_symmetry(
        mesh,
        rule="bop" if args.bop_rule else "strict",
        tol_mm=args.tol_mm,
        max_fold=args.max_fold,
        metric=args.metric,
        centre=args.centre,
    )
    det.path = str(args.mesh)
    det.units = units.to_json()
    record = det.to_dict()
    if args.sweep:
        record["sweep"] = tolerance_sweep(mesh, max_fold=args.max_fold, metric=det.metric)  # the detection's own default
    if args.write_models_info:
        oid = args.obj_id if args.obj_id is not None else object_id_from_path(args.mesh)
        assert oid is not None  # checked before the detection
        entry = entry_for_mesh(mesh, det.group, centre=det.centre_mm)
        merge_models_info(args.write_models_info, oid, entry)
        record["models_info"] = {"file": str(args.write_models_info), "obj_id": int(oid), "entry": entry}
    if args.json:
        print(json.dumps(record))
    else:
        print(det.summary())
        if args.sweep:
            print("\n" + sweep_text(record["sweep"]))
        if args.write_models_info:
            print(f"\n{args.write_models_info}: wrote object {record['models_info']['obj_id']} (group {det.group.type_name})")
    return 0


def _from_models_info(args: argparse.Namespace) -> int:
    ids = [args.obj_id] if args.obj_id is not None else None
    results = symmetry_from_models_info(args.models_info, ids)
    if args.json:
        print(json.dumps({"models_info": str(args.models_info), "objects": [r.to_dict() for r in results]}))
        return 0
    for r in results:
        view = r.view
        if view.exact:
            cls = f"  class: {', '.join(view.classes)}" if view.classes else "  class: none shipped"
            kappa = f"kappa {','.join(str(v) for v in r.to_dict()['kappa'])}{cls}"
        else:
            kappa = f"{view.covers} (not a kappa class)"
        line = f"obj {r.obj_id:>3}: group {r.group.describe()}; {kappa}"
        if r.notes:
            line += "  (" + "; ".join(r.notes) + ")"
        print(line)
    return 0
