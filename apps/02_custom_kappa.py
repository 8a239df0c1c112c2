"""02 — Type a new kappa and see where SARR breaks.

Starts the explorer on SO(3) with a kappa of your choice and the P2/P4 check switched on:
red points are poses whose SARR differs from that of a pose that looks identical (P2,
uniqueness), orange points are where SARR jumps between neighbouring poses (P4,
continuity).  The default, the cube ``4,4,4``, is a class SARR is known not to handle: its
24 turns cannot be folded one Euler angle at a time.  Type another kappa into the
"Custom kappa" box of the running app to compare (``2,2,4`` holds everywhere).

    python apps/02_custom_kappa.py --kappa 4,4,4
    python apps/02_custom_kappa.py --kappa 1,1,7 --step 10
"""

from __future__ import annotations

import argparse
import sys

from sarr_viz.app import ExplorerServer, initial_settings


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--kappa", default="4,4,4", help="kappa_x,kappa_y,kappa_z, e.g. 1,1,6 or 2,2,inf")
    p.add_argument("--step", type=float, default=20.0, help="SO(3) grid step in degrees (5, 10, 15, 20, 30)")
    p.add_argument("--port", type=int, default=8080)
    p.add_argument("--smoke", action="store_true", help="no browser: run the check, print the counts, exit")
    args = p.parse_args(argv)

    # Every browser tab starts on the typed kappa, with the check on.
    settings = initial_settings(args.kappa, "so3", args.step, "s_gamma").with_(check=True)
    server = ExplorerServer(port=0 if args.smoke else args.port, settings=settings, environment_map=not args.smoke)
    server.run((lambda s: compare(s, [args.kappa, "2,2,4"])) if args.smoke else None)
    return 0


def compare(s, kappas: list[str]) -> None:
    """Type each kappa into the session and print where P2 and P4 fail."""
    for k in kappas:
        s.set_kappa(k)
        c = s.set_check(True)
        print(
            f"kappa {s.sym.kappa_str} on {s.layout.grid.name}: P2 fails at {c['p2']} of {c['n']} poses, "
            f"P4 at {c['p4']} (gimbal-lock poses: {c['gimbal']})"
        )


if __name__ == "__main__":
    sys.exit(main())
