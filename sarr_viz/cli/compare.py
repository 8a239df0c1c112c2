"""``sarr-viz compare``: train every representation on one rendered dataset and tabulate AR_C / AR_S."""

from __future__ import annotations

import argparse


def _key_value(text: str) -> tuple[str, str]:
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    k, v = text.split("=", 1)
    return k.strip().replace("-", "_"), v.strip()


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "compare",
        help="the paper's representation comparison: train all 11 representations on rendered glyphs, table of AR_C / AR_S",
        description=(
            "Render a dataset of the T-LESS class glyphs (classes I-V, each in its rotation space T / T1), train every "
            "representation (euler, matrix, 6d, quaternion, trig; their canonic |C forms; SARR) under identical "
            "settings, predict the test split with each best checkpoint and score SiSo AR_C (canonic ground truth) and "
            "AR_S (d_G). Writes OUT/compare.md and OUT/compare.json; run it again to resume after an interruption "
            "(finished runs are not repeated)."
        ),
        epilog=(
            "examples: sarr-viz compare --preset cpu --out runs/compare; "
            "sarr-viz compare --preset paper --seeds 3 --device cuda --out runs/compare-paper; "
            "sarr-viz compare --representations 'sarr,trig|C,trig' --train epochs=4 --out runs/quick"
        ),
    )
    p.add_argument("--out", "-o", required=True, metavar="DIR", help="output folder (dataset, runs, compare.md, compare.json)")
    p.add_argument("--preset", choices=("cpu", "paper"), default="cpu",
                   help="cpu: 64x64 depth, 5 x 800 images, minutes per representation on 2 cores; paper: 384x384, 40 epochs (GPU) [cpu]")
    p.add_argument("--seeds", type=int, default=1, help="training seeds per representation; the table shows mean ± std [1]")
    p.add_argument("--representations", metavar="LIST",
                   help="comma-separated subset, e.g. 'sarr,trig|C,trig' (default: all 11)")
    p.add_argument("--scope", choices=("dataset", "dataset*"), default="dataset", help="one network for all classes (dataset*: with a class head) [dataset]")
    p.add_argument("--device", choices=("auto", "cpu", "cuda"), default="auto", help="where to train [auto]")
    p.add_argument("--train", action="append", type=_key_value, default=[], metavar="KEY=VALUE",
                   help="override a training config key for every run (e.g. epochs=8); repeatable")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import sys

    from ..train.compare import compare
    from ..train.loop import TrainingInterrupted

    reps = [r.strip() for r in args.representations.split(",") if r.strip()] if args.representations else None
    try:
        res = compare(args.out, preset=args.preset, seeds=args.seeds, representations=reps, scope=args.scope,
                      device=args.device, train_overrides=dict(args.train), progress=not args.no_progress)
    except TrainingInterrupted as exc:
        print(f"sarr-viz compare: {exc}", file=sys.stderr)
        return exc.exit_code
    print(res.markdown, end="")
    print(f"wrote {res.out / 'compare.md'} and {res.out / 'compare.json'} ({res.config['seconds'] / 60:.1f} min now, "
          f"{res.config['train_seconds_total'] / 60:.1f} min of training in all)")
    return 0
