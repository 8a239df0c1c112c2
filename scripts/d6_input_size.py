"""Does a larger input help on D6?  D6 and Dinf alone at 64x64 and at 128x128 (issue 23).

Every representation fails on the D6 prism at the groups presets' 64x64 input (AR_S <= 12.5,
median d_G 41-67 deg), and docs/train.md guessed it was resolution.  This trains SARR,
matrix|min and harmonic on the D6 prism and the Dinf cylinder only (500 train / 40 val / 100
test images each, rendered at 160x160, poses uniform on SO(3)), once with a 64x64 input and once
with 128x128, the same epochs, one seed, best.pt by validation AR_S, and prints the two tables
(AR_S and median d_G per group).  Runs resume (``compare``'s rule).

    python scripts/d6_input_size.py --out runs/d6 --jobs 2
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from sarr_viz.train.compare import ComparePreset, compare

REPRESENTATIONS = ("sarr", "matrix|min", "harmonic")


def preset(input_size: int, epochs: int) -> ComparePreset:
    """The D6 / Dinf dataset at one network input size (everything else as ``groups-cpu``)."""
    return ComparePreset(
        classes=(), groups=("D6", "Dinf"), n_train=500, n_val=40, n_test=100, render_size=160,
        representations=REPRESENTATIONS,
        train=dict(input_size=input_size, epochs=epochs, batch_size=32, width=16, depth=1, stages=4, workers=0,
                   threads=1, best_metric="ar_s", class_heads=True),
    )


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True, help="output folder (one sub-folder per input size)")
    p.add_argument("--epochs", type=int, default=8, help="epochs at both sizes [8]")
    p.add_argument("--jobs", type=int, default=1, help="representations trained at once [1]")
    args = p.parse_args()
    summary = {}
    for size in (64, 128):
        res = compare(Path(args.out) / f"input{size}", preset=preset(size, args.epochs), jobs=args.jobs)
        summary[size] = [{k: r.get(k) for k in ("label", "group", "ar_s", "median_dg", "acc15")} for r in res.rows]
        summary[f"{size}_train_seconds"] = res.config["train_seconds_total"]
        print(res.markdown)
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
