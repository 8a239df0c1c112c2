"""03 — Load a CAD mesh, detect its symmetry, and explore it.

Reads a mesh (PLY/OBJ/STL/OFF/GLB, millimetres), estimates its kappa with
``sarr_viz.geometry.detect.detect_symmetry`` (Hausdorff distance of the model to itself
under turns about its axes), and starts the explorer with that kappa and the mesh itself
as the glyph, on SO(3).  The default mesh is the shipped five-tooth rim (kappa 1,1,5).

    python apps/03_cad_mesh_symmetry.py path/to/part.ply
    python apps/03_cad_mesh_symmetry.py            # assets/primitives/itodd_IV.ply
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sarr_viz.app import ExplorerServer, initial_settings
from sarr_viz.geometry import ASSETS_DIR
from sarr_viz.geometry.detect import detect_symmetry


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("mesh", nargs="?", default=str(Path(ASSETS_DIR) / "itodd_IV.ply"), help="mesh file (mm)")
    p.add_argument("--rule", choices=("strict", "bop"), default="strict", help="symmetry tolerance rule")
    p.add_argument("--step", type=float, default=10.0, help="SO(3) grid step in degrees")
    p.add_argument("--port", type=int, default=8080)
    p.add_argument("--smoke", action="store_true", help="no browser: detect, build the view, print, exit")
    args = p.parse_args(argv)

    found = detect_symmetry(args.mesh, rule=args.rule)
    print(found.summary().splitlines()[2])  # "kappa: ...  class: ..."
    settings = initial_settings(found.class_name or found.kappa_str, "so3", args.step)
    settings = settings.with_(obj=f"mesh:{Path(args.mesh).name}", glyph_pose="canonic")
    server = ExplorerServer(
        port=0 if args.smoke else args.port, meshes=[args.mesh], settings=settings, environment_map=not args.smoke
    )
    server.run(describe if args.smoke else None)
    return 0


def describe(s) -> None:
    """Print what the explorer shows for the detected class."""
    g = s.glyph()
    print(
        f"explorer: {s.sym.name} (kappa {s.sym.kappa_str}) on {s.layout.grid.name}, glyph {g.name} "
        f"({len(g.faces)} faces), {len(s.view.glyph_index)} glyphs in canonic pose, "
        f"{len(s.planes)} symmetry boundary planes"
    )


if __name__ == "__main__":
    sys.exit(main())
