"""05 — Any rotation group on the sphere: orbits of the tetrahedron, the cube, the icosahedron.

Starts the explorer on a rotation group that no per-axis kappa expresses (the tetrahedral
group ``T`` by default, SPEC §9) in the sphere view: every point is the pose whose main axis
points along that direction, turned by the in-plane angle, coloured by a component of the
harmonic embedding (SARR has none for ``T``).  Click a point or a glyph: the pose's whole
orbit ``{R g}`` -- the 12 poses of the tetrahedron that look identical -- appears as ghost
glyphs, on the sphere and in the Euler box.

    python apps/05_group_orbits.py                      # T, sphere view
    python apps/05_group_orbits.py --group I --psi 30   # the icosahedral group (60 poses per orbit)
    python apps/05_group_orbits.py --group T@0.1,0.2,0.3

Open the printed URL; Ctrl-C stops.  ``--smoke`` runs the same steps without a browser and
prints what a user would see (used by the tests).
"""

from __future__ import annotations

import argparse
import sys

from sarr_viz.app import ExplorerServer, initial_settings
from sarr_viz.app.choice import group_name, parse_typed_group
from sarr_viz.errors import SarrVizError


def tour(s) -> None:
    """Pick the direction facing +x, show its orbit, and walk the in-plane angle."""
    c = s.choice
    kappa = f"kappa {c.cls.kappa_str}" if c.cls is not None else "no kappa"
    print(f"{c.group.describe()}; {kappa}; {len(c.harmonic)} harmonic components")
    sph = s.sphere
    i = int((sph.layout.directions @ [1.0, 0.0, 0.0]).argmax())
    info = s.select_direction(i)
    print(f"  {info.title}: orbit of {s.orbit_shown} poses (|G| = {c.order_text}), ghosts in both views")
    for psi in (0.0, 60.0, 120.0):
        s.set_psi(psi)
        distinct = len({tuple(v) for v in sph.points.colors.tolist()})
        print(f"  psi {psi:g} deg: {distinct} distinct colours of {s.settings.component}, {1e3 * s.timings.last.get('psi', 0.0):.1f} ms")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--group", default="T", help="group spec: T, O, I, D6, C4, Cinf, Dinf, T@rx,ry,rz (default T)")
    p.add_argument("--psi", type=float, default=0.0, help="in-plane angle in degrees")
    p.add_argument("--port", type=int, default=8080)
    p.add_argument("--smoke", action="store_true", help="no browser: build the view, print it, exit")
    args = p.parse_args(argv)
    try:
        name = group_name(parse_typed_group(args.group))
        settings = initial_settings(name, "so3", 10, view="sphere").with_(psi=args.psi % 360.0)
    except SarrVizError as exc:
        print(f"05_group_orbits: error: {exc}", file=sys.stderr)
        return 2
    server = ExplorerServer(port=0 if args.smoke else args.port, settings=settings, environment_map=not args.smoke)
    server.run(tour if args.smoke else None)
    return 0


if __name__ == "__main__":
    sys.exit(main())
