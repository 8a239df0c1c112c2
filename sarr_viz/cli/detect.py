"""``sarr-viz detect MESH``: estimate kappa of a mesh; BOP models_info.json in and out."""

from __future__ import annotations

import argparse
import json


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "detect",
        help="estimate a mesh's symmetry class kappa (n-fold up to 36 and continuous, about x, y, z)",
        description=(
            "Turn the mesh about its x, y and z axes by 360/n degrees (n = 2 .. --max-fold, every multiple checked) "
            "and by irregular angles (continuous symmetry) and compare it with itself: by default strictly "
            "(vertex-to-surface Hausdorff distance below 0.2%% of the diameter), or with BOP's rule (vertex Hausdorff "
            "distance below max(15 mm, 0.1 x diameter)), or with --tol-mm. Tests about the origin and the surface "
            "centroid and reports off-centre symmetry. Prints kappa, the matching shipped class and the distance per "
            "candidate. --write-models-info writes/merges the mesh's BOP models_info.json entry; --models-info reads "
            "a models_info.json and turns its symmetry annotations into kappa."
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
    p.add_argument("--max-fold", type=int, default=36, metavar="N", help="largest n-fold turn tested per axis (default 36)")
    p.add_argument("--centre", choices=("auto", "origin", "centroid"), default="auto", help="symmetry centre to test (default: both, report off-centre)")
    p.add_argument("--scale", type=float, metavar="S", help="multiply coordinates first (e.g. 1000 for a mesh in metres)")
    p.add_argument("--json", action="store_true", help='print one JSON object ("kappa": [kx, ky, kz] with "inf", "class", ...)')
    p.add_argument("--write-models-info", metavar="FILE.json", help="write or merge this mesh's entry into a BOP models_info.json")
    p.add_argument("--obj-id", type=int, metavar="ID", help="object id for --write-models-info (default: from obj_NNNNNN in the file name); filter for --models-info")
    p.add_argument("--models-info", metavar="FILE.json", help="read a BOP models_info.json and print kappa per object from its symmetry annotations")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..errors import InputError

    if args.models_info:
        if args.mesh or args.write_models_info:
            raise InputError("--models-info reads annotations; give it without MESH and --write-models-info")
        return _from_models_info(args)
    if not args.mesh:
        raise InputError("give a MESH file to detect, or --models-info FILE.json")
    from ..geometry import load_mesh
    from ..geometry.detect import detect_symmetry

    mesh = load_mesh(args.mesh, scale=args.scale)
    det = detect_symmetry(
        mesh,
        rule="bop" if args.bop_rule else "strict",
        tol_mm=args.tol_mm,
        max_fold=args.max_fold,
        metric=args.metric,
        centre=args.centre,
    )
    det.path = str(args.mesh)
    record = det.to_dict()
    if args.write_models_info:
        from ..io.models_info import entry_for_mesh, merge_models_info, object_id_from_path

        oid = args.obj_id if args.obj_id is not None else object_id_from_path(args.mesh)
        if oid is None:
            raise InputError(f"{args.mesh}: cannot tell the object id from the file name (obj_NNNNNN); pass --obj-id")
        entry = entry_for_mesh(mesh, det.kappa if any(k > 1 for k in det.kappa) else None, centre=det.centre_mm)
        merge_models_info(args.write_models_info, oid, entry)
        record["models_info"] = {"file": str(args.write_models_info), "obj_id": int(oid), "entry": entry}
    if args.json:
        print(json.dumps(record))
    else:
        print(det.summary())
        if args.write_models_info:
            print(f"\n{args.write_models_info}: wrote object {record['models_info']['obj_id']}")
    return 0


def _from_models_info(args: argparse.Namespace) -> int:
    from ..io.models_info import kappa_from_models_info

    ids = [args.obj_id] if args.obj_id is not None else None
    results = kappa_from_models_info(args.models_info, ids)
    if args.json:
        print(json.dumps({"models_info": str(args.models_info), "objects": [r.to_dict() for r in results]}))
        return 0
    for r in results:
        d = r.to_dict()
        if r.kappa is not None:
            k = ",".join(str(v) for v in d["kappa"])
            cls = f"  class: {', '.join(r.classes)}" if r.classes else "  class: none shipped"
            line = f"obj {r.obj_id:>3}: kappa {k}{cls}"
        else:
            line = f"obj {r.obj_id:>3}: not a kappa group: {r.why}"
        if r.notes:
            line += "  (" + "; ".join(r.notes) + ")"
        print(line)
    return 0
