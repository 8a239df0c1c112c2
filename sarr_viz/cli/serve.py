"""``sarr-viz serve``: the interactive explorer in the browser."""

from __future__ import annotations

import argparse

from ..app import serve_from_options
from .common import positive_int


def _port(text: str) -> int:
    """``--port``: an integer in 0..65535 (0: any free port)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number (an integer in 0..65535)") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"{value} is outside 0..65535")
    return value



def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "serve",
        help="start the interactive 3D explorer (a viser web app) and print its URL",
        description=(
            "Start the SARR explorer: the rotation grid as points in Euler-angle space (degrees) or poses on the "
            "sphere of viewing directions, coloured by a SARR or harmonic component, for a kappa class or any rotation "
            "group, with the object drawn at sparse poses, symmetry boundaries, the P2/P4 check, a click-to-inspect "
            "panel with a rendered depth image and the pose's whole orbit as ghost glyphs, and a predictions panel. It binds 127.0.0.1 "
            "(this machine only) unless --host says otherwise, moves to the next free port when --port is taken, "
            "prints one line 'sarr-viz explorer ready: URL' when ready, and stops cleanly on Ctrl-C."
        ),
        epilog=(
            "examples: sarr-viz serve   |   sarr-viz serve --class itodd:IX --space so3 --mesh part.ply   |   "
            "sarr-viz serve --data-root ../data --gt gt.csv --pred pred.csv --dataset tless   |   "
            "sarr-viz serve --pred pred.csv --bop data/solids --split train --vsd (BOP's MSSD, MSPD, VSD per instance)"
        ),
    )
    p.add_argument("--host", default="127.0.0.1", help="interface to bind (default 127.0.0.1; 0.0.0.0 exposes it to the network)")
    p.add_argument("--port", type=_port, default=8080, help="port to try first (default 8080; the next free port is used if taken; 0: any)")
    p.add_argument("--mesh", action="append", default=[], metavar="FILE", help="a mesh (PLY/OBJ/STL/OFF/GLB) offered as a glyph; repeatable")
    p.add_argument("--data-root", metavar="DIR", help="folder the browser may read CSVs, class maps and models from")
    p.add_argument(
        "--class", dest="sym", default="tless:II", metavar="CLASS",
        help="first symmetry shown: a class name (II, itodd:IX, CUBOID), a kappa such as 1,1,6, or a group group:SPEC (group:T, group:D6@0.1,0.2,0.3) (default tless:II)",
    )
    p.add_argument("--space", choices=("T", "T1", "T2", "so3"), help="first rotation grid (default: T for T-LESS classes, the class's own space otherwise)")
    p.add_argument("--step", type=float, help="grid step in degrees (T spaces: 5 or 10; so3: 5, 10, 15, 20, 30)")
    p.add_argument("--component", default="s_gamma", help="component that colours the points: SARR (s_gamma, ...) or harmonic ('h:l3 m0', ...) (default s_gamma; a group without a kappa: its first harmonic one)")
    p.add_argument("--view", choices=("euler", "sphere"), default="euler", help="first scene view: the Euler box or the sphere of viewing directions (default euler)")
    p.add_argument("--gt", metavar="CSV", help="ground-truth CSV to open in the predictions panel (needs --pred)")
    p.add_argument("--pred", metavar="CSV", help="prediction CSV to open in the predictions panel (needs --gt)")
    p.add_argument("--dataset", choices=("tless", "itodd"), help="classes of the objects in --gt/--pred")
    p.add_argument("--classes", metavar="FILE.json", help="class map of the objects in --gt/--pred (instead of --dataset)")
    p.add_argument("--models", metavar="DIR", help="BOP models folder (obj_XXXXXX.ply) for the predictions panel")
    p.add_argument("--targets", metavar="JSON", help="BOP test_targets_*.json: score only the ground-truth instances it lists")
    p.add_argument(
        "--bop", metavar="DATASET_DIR",
        help="a BOP dataset folder instead of --gt: its split's scene_gt.json is the ground truth (classes from its classes.json "
        "unless --dataset/--classes, meshes from its models/), and each instance also shows BOP's MSSD (mm) and MSPD (px) "
        "of its matched prediction (--pred needs translations)",
    )
    p.add_argument("--split", default="test", help="the split folder of --bop (default test; train for a rendered dataset)")
    p.add_argument("--vsd", action="store_true", help="with --bop, also VSD (tau 0.2) per instance: renders each pose once, slower")
    p.add_argument(
        "--point-budget", type=positive_int, default=None, metavar="N",
        help="most grid points sent to one browser (default 100000); larger grids send the faces of the Euler box",
    )
    p.add_argument(
        "--no-envmap", action="store_true",
        help="never use viser's environment lighting (it is already off for browsers with software WebGL)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    serve_from_options(
        host=args.host,
        port=args.port,
        meshes=args.mesh,
        data_root=args.data_root,
        sym=args.sym,
        space=args.space,
        step=args.step,
        component=args.component,
        gt=args.gt,
        pred=args.pred,
        dataset=args.dataset,
        classes=args.classes,
        models=args.models,
        environment_map=not args.no_envmap,
        targets=args.targets,
        point_budget=args.point_budget,
        view=args.view,
        bop=args.bop,
        split=args.split,
        vsd=args.vsd,
    )
    return 0
