"""01 — Explore one symmetry class in the browser.

Shows the rotation grid of a space (the T-LESS view sphere ``T`` by default) as points in
Euler-angle space, coloured by one SARR component, with the class's glyph drawn at sparse
grid poses.  Poses that look the same get the same colour: for T-LESS class II (two-fold
about z) the colours repeat every 180 degrees of gamma, and the orange plane at
gamma = 180 deg is where the canonic pose jumps.

    python apps/01_explore_class.py                       # T-LESS class II on T
    python apps/01_explore_class.py --class itodd:IX --space so3 --component c_beta

Open the printed URL; Ctrl-C stops.  ``--smoke`` runs the same steps without a browser
and prints what a user would see (used by the tests).
"""

from __future__ import annotations

import argparse
import sys

from sarr_viz.app import ExplorerServer, initial_settings
from sarr_viz.sarr import COMPONENTS


def tour(s) -> None:
    """What a first look does: every component, then one glyph inspected."""
    lay = s.layout
    print(f"{s.sym.name} (kappa {s.sym.kappa_str}) on {lay.grid.name}: {len(lay)} poses, {len(s.view.glyph_index)} glyphs")
    for comp in COMPONENTS:
        s.set_component(comp)
        distinct = len({tuple(c) for c in s.view.points.colors.tolist()})
        print(f"  {comp}: {distinct} distinct colours, sent in {1e3 * s.timings.last['component']:.1f} ms")
    info = s.select_glyph(len(s.view.glyph_index) // 2)
    print(
        f"  inspect pose #{info.index}: raw {info.euler_deg.round(1).tolist()} deg -> "
        f"canonic {info.canonic_deg.round(1).tolist()} deg, d_G {info.d_G_deg:.2g} deg"
    )


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--class", dest="sym", default="tless:II", help="class name or kappa (default tless:II)")
    p.add_argument("--space", choices=("T", "T1", "T2", "so3"), help="rotation grid (default: the class's)")
    p.add_argument("--step", type=float, help="grid step in degrees")
    p.add_argument("--component", default="s_gamma", choices=COMPONENTS)
    p.add_argument("--port", type=int, default=8080)
    p.add_argument("--smoke", action="store_true", help="no browser: build the view, print it, exit")
    args = p.parse_args(argv)

    settings = initial_settings(args.sym, args.space, args.step, args.component)
    server = ExplorerServer(port=0 if args.smoke else args.port, settings=settings, environment_map=not args.smoke)
    server.run(tour if args.smoke else None)
    return 0


if __name__ == "__main__":
    sys.exit(main())
