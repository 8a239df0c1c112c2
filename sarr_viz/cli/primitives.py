"""``sarr-viz primitives --out DIR``: regenerate the shipped primitives and glyphs."""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from ..geometry import ASSETS_DIR, asset_info, generate_primitives, manifest


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "primitives",
        help="write the primitive meshes, Platonic solids and symmetry-class glyphs (PLY + GLB + manifest.json)",
        description=(
            "Build every shipped asset with trimesh (mm, centred at its symmetry centre, exactly the rotation group "
            "its manifest lists: G(kappa), or T, O, I for the Platonic solids) and write NAME.ply, NAME.glb and "
            "manifest.json. Deterministic: the same bytes on every run. --check compares a folder with the generator "
            "instead of writing."
        ),
        epilog="example: sarr-viz primitives --out assets/primitives",
    )
    p.add_argument("--out", "-o", metavar="DIR", help="output folder (default: the package's assets/primitives)")
    p.add_argument("--name", action="append", metavar="NAME", help="only this asset (repeatable)")
    p.add_argument("--check", action="store_true", help="exit 1 if the files in DIR differ from what the generator writes")
    p.add_argument("--list", action="store_true", help="print the manifest (name, group, kappa, size, faces, description) and exit")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.list:
        wanted = {asset_info(n)["name"] for n in args.name} if args.name else None  # unknown names: one-line error
        for r in manifest():
            if wanted is not None and r["name"] not in wanted:
                continue
            k = ",".join(str(v) for v in r["kappa"]) + ("" if r["kappa_exact"] else " (part)")
            dims = " x ".join(f"{v:g}" for v in r["dims_mm"])
            print(f"{r['name']:<11} {r['group']['type']:<5} {k:<19} {dims:<22} {r['faces']:>5} faces  {r['description']}")
        return 0
    out = Path(args.out) if args.out else ASSETS_DIR
    if args.check:
        with tempfile.TemporaryDirectory() as tmp:
            fresh = generate_primitives(tmp, names=args.name)
            bad = [f.name for f in fresh if not (out / f.name).is_file() or (out / f.name).read_bytes() != f.read_bytes()]
        if bad:
            print(f"{out}: {len(bad)} files differ from the generator: {', '.join(bad)}; rerun `sarr-viz primitives --out {out}`")
            return 1
        print(f"{out}: all {len(fresh)} files match the generator")
        return 0
    written = generate_primitives(out, names=args.name)
    total = sum(p.stat().st_size for p in written)
    print(f"{out}: wrote {len(written)} files ({total / 1e6:.2f} MB)")
    return 0
