"""``sarr-viz render-dataset``: render a synthetic depth dataset in the BOP layout."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..datasets import RenderConfig, parse_objects, render_splits
from ..geometry import load_mesh
from ..geometry.mesh import mesh_units
from .common import add_units_arg


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "render-dataset",
        help="render depth (and gray) images of class glyphs or CAD meshes at sampled poses, in the BOP layout",
        description=(
            "Render each object (the shipped glyph of a symmetry class, the shipped solid of a rotation group -- T "
            "tetrahedron, O cube, I icosahedron, D6 hexagonal prism, Cinf cone, Dinf cylinder, in the group's frame -- "
            "or your mesh in mm with a given or detected group) at --n poses sampled "
            "from a rotation space (uniform on SO(3) for groups), camera on the optical axis at a fixed distance, and write a BOP dataset "
            "(scene_gt.json, scene_gt_info.json, scene_camera.json, depth/, mask/, mask_visib/, models/ with "
            "models_info.json, plus classes.json) that `sarr-viz train` and the BOP loader read. Resumable: run the "
            "same command again to continue after an interruption. Needs offscreen OpenGL (EGL)."
        ),
        epilog=(
            "example: sarr-viz render-dataset --classes II,III,IV --space T --n 2000 --size 128 --out data/glyphs\n"
            "         sarr-viz render-dataset --groups T,O,I,D6,Cinf,Dinf --n 1000 --out data/solids\n"
            "         sarr-viz render-dataset --classes 1,1,6 --mesh gear.ply --space random --n 500 --out data/gear\n"
            "         sarr-viz render-dataset --mesh part.ply --n 500 --out data/part     (its group detected)"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--classes", metavar="LIST",
                   help="comma-separated symmetry classes, one object each: II,III,IV, itodd:IX, or a kappa like 1,1,6")
    p.add_argument("--groups", metavar="LIST",
                   help="comma-separated rotation groups, one object each (after the classes): T,O,I,D6,Cinf,Dinf, a "
                        "frame as T@rx,ry,rz or C4@axis=x,y,z (a bare I is the icosahedral group here), or 'detect' "
                        "(the group of that object's --mesh); recorded in classes.json as group:SPEC")
    p.add_argument("--mesh", action="append", metavar="FILE",
                   help="mesh file (mm unless --units; with no --units, one under 5 mm across is read as metres, with a warning) for the objects instead of the glyphs; repeat once per object, in order "
                        "(classes, then groups); meshes alone: each one's group is detected")
    add_units_arg(p, "Applies to every --mesh; the dataset (models, depth, poses) is written in mm whatever the input unit")
    p.add_argument("--space", default="auto",
                   help="rotation space: T, T1, T2, so3 (Euler grid), random (uniform on SO(3)) or auto (each class's own: "
                        "T1 for class V, T for T-LESS classes, random otherwise, e.g. for groups) [auto]")
    p.add_argument("--n", type=int, default=1000, help="images per object [1000]")
    p.add_argument("--size", type=int, default=128, help="image width and height in pixels [128]")
    p.add_argument("--out", "-o", required=True, metavar="DIR", help="dataset root folder")
    p.add_argument("--split", default="train", help="split folder name [train]")
    p.add_argument("--val-n", type=int, default=0, metavar="N",
                   help="also render a 'val' split with N images per object (another seed) [0]")
    p.add_argument("--fov", type=float, default=30.0, help="horizontal field of view in degrees [30]")
    p.add_argument("--fill", type=float, default=0.8, help="fraction of the half-image the object spans [0.8]")
    p.add_argument("--distance", type=float, default=None, metavar="MM", help="fixed camera distance in mm (overrides --fill)")
    p.add_argument("--inplane", type=float, default=0.0, metavar="DEG", help="in-plane jitter about the optical axis, +-DEG [0]")
    p.add_argument("--noise", type=float, default=0.0, metavar="MM", help="Gaussian depth noise std in mm [0]")
    p.add_argument("--occluders", type=int, default=0, metavar="K", help="up to K random occluding boxes per image [0]")
    p.add_argument("--gray", action="store_true", help="also render shaded grayscale images (gray/)")
    p.add_argument("--seed", type=int, default=0, help="random seed [0]")
    p.add_argument("--depth-scale", type=float, default=0.1, help="mm per depth PNG unit (BOP depth_scale) [0.1]")
    p.add_argument("--workers", type=int, default=0, metavar="N",
                   help="rendering processes, one renderer each; the output does not depend on it "
                        "(0: the free cores, one per 1000 images at most) [0]")
    p.add_argument("--overwrite", action="store_true", help="re-render a folder made with other settings")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _unit_warnings(meshes: list[str] | None, units: str | None) -> None:
    """One line on stderr per mesh whose unit is guessed, or implausible for the ``--units`` given."""
    for m in meshes or []:
        if Path(m).is_file():
            w = mesh_units(load_mesh(m).vertices, units, m).warning
            if w:
                print(f"warning: {w}", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    _unit_warnings(args.mesh, args.units)
    objects = parse_objects(args.classes, args.mesh, args.groups, args.units)
    cfg = RenderConfig(
        objects=objects, space=args.space, n=args.n, size=args.size,
        fov_deg=args.fov, fill=args.fill, distance_mm=args.distance, inplane_deg=args.inplane,
        depth_noise_mm=args.noise, occluders=args.occluders, gray=args.gray, seed=args.seed,
        split=args.split, depth_scale=args.depth_scale,
    )
    for s in render_splits(args.out, cfg, val_n=args.val_n, overwrite=args.overwrite, progress=not args.no_progress,
                           workers=args.workers):
        objs = ", ".join(f"{k}={v}" for k, v in s.obj_ids.items())
        rate = f", {s.images_per_second:.0f} images/s with {s.workers} worker{'s' if s.workers != 1 else ''}" if s.rendered else ""
        print(f"{s.split_dir}: {s.rendered} images rendered, {s.skipped} already there, {s.total} in all "
              f"({s.seconds:.1f} s{rate}); objects {objs}")
    return 0
