"""Wall time of the figure commands, start-up included, against the issue's targets.

Targets (issue 4): ``sarr-viz plot --class II --out fig.png`` under 5 s, the
all-components figure under 10 s, on the project machine; (issue 15) ``sarr-viz plot so3``
"a few seconds": 5 s for the orbit view of the cube and class II.  Each command runs in a fresh
process (as a user runs it); the best and the median of ``--repeats`` runs are printed with
their ratio to the target, beside the bare interpreter start-up (``python -c pass``) and the
import of sarr_viz plus matplotlib measured in the same run.

``--harmonic`` times the figures coloured by the harmonic embedding (``--repr harmonic``) beside
their SARR counterparts in the same run.

    python benchmarks/bench_plot.py [--repeats 3] [--all] [--harmonic]
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CLI = [sys.executable, "-m", "sarr_viz"]
REFERENCE = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "reference" / "tless"


def wall(cmd: list[str], repeats: int) -> list[float]:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        times.append(time.perf_counter() - t0)
    return times


def _harmonic_rows(tmp: Path) -> list[tuple[str, list[str], float | None]]:
    """The --repr harmonic figures, each after the SARR figure it extends."""
    cases = [
        ("plot --group O", ["plot", "--group", "O"]),
        ("plot --group O --repr harmonic", ["plot", "--group", "O", "--repr", "harmonic"]),
        ("plot --group T --repr harmonic", ["plot", "--group", "T", "--repr", "harmonic"]),
        ("plot --group O --component all", ["plot", "--group", "O", "--component", "all"]),
        ("plot --group O --repr harmonic --component all", ["plot", "--group", "O", "--repr", "harmonic", "--component", "all"]),
        ("plot curves --class II", ["plot", "curves", "--class", "II"]),
        ("plot curves --class II --repr harmonic", ["plot", "curves", "--class", "II", "--repr", "harmonic"]),
    ]
    return [(f"sarr-viz {name}", CLI + argv + ["--out", str(tmp / f"h{i}.png")], None) for i, (name, argv) in enumerate(cases)]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--all", action="store_true", help="also time the other figure commands (no targets)")
    ap.add_argument("--harmonic", action="store_true", help="also time --repr harmonic beside SARR (no targets)")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench_plot_"))
    try:
        rows = [
            ("python -c pass", [sys.executable, "-c", "pass"], None),
            ("import sarr_viz.cli + matplotlib Agg", [sys.executable, "-c", "import sarr_viz.cli, matplotlib.backends.backend_agg"], None),
            ("sarr-viz plot --class II --out fig.png", CLI + ["plot", "--class", "II", "--out", str(tmp / "fig.png")], 5.0),
            ("sarr-viz plot --class II --component all", CLI + ["plot", "--class", "II", "--component", "all", "--out", str(tmp / "all.png")], 10.0),
            ("sarr-viz plot so3 --class CUBE --class II", CLI + ["plot", "so3", "--class", "CUBE", "--class", "II", "--out", str(tmp / "so3.png")], 5.0),
        ]
        if args.all:
            rows += [
                ("sarr-viz plot --class itodd:II (so3 slices)", CLI + ["plot", "--class", "itodd:II", "--out", str(tmp / "so3.png")], None),
                ("sarr-viz plot curves --class II", CLI + ["plot", "curves", "--class", "II", "--out", str(tmp / "curves.png")], None),
                ("sarr-viz plot check --class V --space so3", CLI + ["plot", "check", "--class", "V", "--space", "so3", "--out", str(tmp / "check.png")], None),
                ("sarr-viz plot so3 --class IV --class itodd:IX --axis x", CLI + ["plot", "so3", "--class", "IV", "--class", "itodd:IX", "--axis", "x", "--out", str(tmp / "so3c.png")], None),
                ("sarr-viz plot sphere --class II", CLI + ["plot", "sphere", "--class", "II", "--out", str(tmp / "sphere.png")], None),
            ]
            if (REFERENCE / "tless_gt_bop19_canonic-test.csv").is_file():
                rows.append(
                    (
                        "sarr-viz plot so3 --gt ... --pred vidal ... --dataset tless",
                        CLI + ["plot", "so3", "--gt", str(REFERENCE / "tless_gt_bop19_canonic-test.csv"), "--pred", str(REFERENCE / "predictions" / "vidal-sensors18_tless-test.csv"),
                               "--dataset", "tless", "--out", str(tmp / "so3v.png")],
                        None,
                    )
                )
        if args.harmonic:
            rows += _harmonic_rows(tmp)
        print(f"best / median of {args.repeats} runs, fresh process each, wall seconds")
        print(f"{'command':58s} {'best':>7s} {'median':>7s} {'target':>7s} {'ratio':>6s}")
        failed = False
        for name, cmd, target in rows:
            t = wall(cmd, args.repeats)
            best, med = min(t), statistics.median(t)
            if target is None:
                print(f"{name:58s} {best:7.2f} {med:7.2f}")
            else:
                ok = med < target
                failed |= not ok
                print(f"{name:58s} {best:7.2f} {med:7.2f} {target:7.1f} {med / target:6.2f}  {'ok' if ok else 'OVER TARGET'}")
        return 1 if failed else 0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
