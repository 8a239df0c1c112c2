"""Make the README figures in ``docs/img/`` with the ``sarr-viz plot`` library calls.

Every figure is byte-identical on every run (deterministic save).  The recall, overlay and
so3_tless_vidal figures need the reference data in ``../shared/data/reference/tless`` (and EGL for the
overlay); they are skipped with a message where it is missing.

    python scripts/make_figures.py [--out docs/img] [--only NAME ...]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from sarr_viz.mapping import ClassMap

REPO = Path(__file__).resolve().parents[1]
REFERENCE = REPO.parent / "shared" / "data" / "reference" / "tless"


def figures(out: Path) -> dict[str, tuple[str, object]]:
    """name -> (the equivalent command line, a function making the file)."""
    from sarr_viz.mapping import ClassMap
    from sarr_viz.plot.check import plot_check
    from sarr_viz.plot.curves import plot_curves
    from sarr_viz.plot.grid import plot_grid
    from sarr_viz.plot.overlay import plot_overlay
    from sarr_viz.plot.so3 import plot_so3, plot_sphere

    gt_c = REFERENCE / "tless_gt_bop19_canonic-test.csv"
    vidal = REFERENCE / "predictions" / "vidal-sensors18_tless-test.csv"
    tless = ClassMap.from_args(dataset="tless")

    def need_data() -> None:
        if not gt_c.is_file():
            raise FileNotFoundError(f"reference data not found at {REFERENCE}")

    def recall() -> None:
        need_data()
        _recall_two(out, gt_c, vidal, tless)

    def overlay() -> None:
        need_data()
        plot_overlay(out / "overlay_tless_vidal.png", gt_c, vidal, class_map=tless, select="random", count=6, seed=1)

    def so3_vidal() -> None:
        need_data()
        plot_so3(out / "so3_tless_vidal.png", gt=gt_c, pred=vidal, class_map=tless, dpi=110)

    return {
        "fig2_class_II": ("sarr-viz plot --class II --out docs/img/fig2_class_II.png", lambda: plot_grid(out / "fig2_class_II.png", sym="II")),
        "fig2_class_II_all": (
            "sarr-viz plot --class II --component all --dpi 100 --out docs/img/fig2_class_II_all.png",
            lambda: plot_grid(out / "fig2_class_II_all.png", sym="II", component="all", dpi=100),
        ),
        "fig2_itodd_IX_so3": (
            "sarr-viz plot --class itodd:IX --dpi 100 --out docs/img/fig2_itodd_IX_so3.png",
            lambda: plot_grid(out / "fig2_itodd_IX_so3.png", sym="itodd:IX", dpi=100),
        ),
        "fig2_group_O_harmonic": (
            "sarr-viz plot --group O --repr harmonic --component 'l4 m0' --dpi 100 --out docs/img/fig2_group_O_harmonic.png",
            lambda: plot_grid(out / "fig2_group_O_harmonic.png", group="O", repr_name="harmonic", component="l4 m0", dpi=100),
        ),
        "curves_class_II": ("sarr-viz plot curves --class II --out docs/img/curves_class_II.png", lambda: plot_curves(out / "curves_class_II.png", sym="II")),
        "check_V_so3": (
            "sarr-viz plot check --class V --space so3 --dpi 100 --out docs/img/check_V_so3.png",
            lambda: plot_check(out / "check_V_so3.png", sym="V", space="so3", dpi=100),
        ),
        "so3_orbits_cube_II": (
            "sarr-viz plot so3 --class CUBE --class II --out docs/img/so3_orbits_cube_II.png",
            lambda: plot_so3(out / "so3_orbits_cube_II.png", symmetries=["CUBE", "II"]),
        ),
        "so3_orbits_continuous": (
            "sarr-viz plot so3 --class IV --class itodd:IX --axis x --dpi 110 --out docs/img/so3_orbits_continuous.png",
            lambda: plot_so3(out / "so3_orbits_continuous.png", symmetries=["IV", "itodd:IX"], axis="x", dpi=110),
        ),
        "sphere_class_II": (
            "sarr-viz plot sphere --class II --dpi 110 --out docs/img/sphere_class_II.png",
            lambda: plot_sphere(out / "sphere_class_II.png", sym="II", dpi=110),
        ),
        "sphere_class_V": (
            "sarr-viz plot sphere --class V --inplane=0,90 --dpi 110 --out docs/img/sphere_class_V.png",
            lambda: plot_sphere(out / "sphere_class_V.png", sym="V", inplane=[0.0, 90.0], dpi=110),
        ),
        "so3_tless_vidal": (
            "sarr-viz plot so3 --gt tless_gt_bop19_canonic-test.csv --pred vidal-sensors18_tless-test.csv --dataset tless "
            "--dpi 110 --out docs/img/so3_tless_vidal.png",
            so3_vidal,
        ),
        "recall_tless_vidal": (
            "sarr-viz plot recall --gt tless_gt_bop19_canonic-test.csv --pred vidal-sensors18_tless-test.csv "
            "(and the same predictions canonicalized with sarr-viz map) --dataset tless --out docs/img/recall_tless_vidal.png",
            recall,
        ),
        "overlay_tless_vidal": (
            "sarr-viz plot overlay --gt tless_gt_bop19_canonic-test.csv --pred vidal-sensors18_tless-test.csv --dataset tless "
            "--select random --seed 1 --out docs/img/overlay_tless_vidal.png",
            overlay,
        ),
    }


def _recall_two(out: Path, gt_c: Path, vidal: Path, tless: ClassMap) -> None:
    """Vidal et al. as submitted beside the same predictions canonicalized first (sarr-viz map)."""
    import tempfile

    from sarr_viz.io.bop import read_results, write_results
    from sarr_viz.mapping import canonicalize_table
    from sarr_viz.plot.recall import plot_recall

    with tempfile.TemporaryDirectory() as tmp:
        mapped = Path(tmp) / "vidal_canonic.csv"
        table, _ = canonicalize_table(read_results(vidal), tless)
        write_results(mapped, table)
        plot_recall(
            out / "recall_tless_vidal.png", gt_c, [vidal, mapped],
            labels=["Vidal et al. 2018, as submitted", "the same, canonicalized (sarr-viz map)"], class_map=tless,
        )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=str(REPO / "docs" / "img"), help="output folder (default docs/img)")
    ap.add_argument("--only", nargs="*", help="make only these figures")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    todo = figures(out)
    missing = [n for n in (args.only or []) if n not in todo]
    if missing:
        print(f"unknown figure(s) {', '.join(missing)}; known: {', '.join(todo)}", file=sys.stderr)
        return 2
    for name, (cmd, make) in todo.items():
        if args.only and name not in args.only:
            continue
        t0 = time.perf_counter()
        try:
            make()  # type: ignore[operator]
        except FileNotFoundError as exc:
            print(f"skipped {name}: {exc}")
            continue
        print(f"{name}.png  {time.perf_counter() - t0:5.2f} s   ({cmd})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
