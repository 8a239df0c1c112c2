"""``sarr-viz compare``: train every representation on one rendered dataset and tabulate AR_C / AR_S."""

from __future__ import annotations

import argparse
import sys

from .common import positive_int


def _key_value(text: str) -> tuple[str, str]:
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    k, v = text.split("=", 1)
    return k.strip().replace("-", "_"), v.strip()


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "compare",
        help="the representation comparison: train every representation on rendered glyphs (and group solids), "
             "tables of AR_C / AR_S per group",
        description=(
            "Render a dataset of the T-LESS class glyphs (classes I-V, each in its rotation space T / T1) and, for the "
            "groups presets, the solids of the groups T, O, I, D6, Cinf, Dinf at poses uniform on SO(3); train every "
            "representation (euler, matrix, 6d, quaternion, trig; their canonic |C forms; SARR; matrix|min and 6d|min, "
            "trained with the loss minimised over the symmetries; harmonic) under identical settings (cpu and the "
            "groups presets: one rotation output block per class for every representation, as harmonic has; "
            "--train class_heads=false is the paper's shared output), predict the test split with each best checkpoint and score SiSo AR_C (canonic ground "
            "truth, where a kappa exists), AR_S, the median d_G and the accuracy at 5 / 15 deg per group. SARR and the "
            "|C forms train on the objects that have a kappa. Writes OUT/compare.md, OUT/compare.json and, for several "
            "groups, OUT/compare_recall.png; run it again to resume after an interruption (finished runs are not repeated)."
        ),
        epilog=(
            "examples: sarr-viz compare --preset cpu --out runs/compare; "
            "sarr-viz compare --preset cpu --representations sarr --train class_heads=false --out runs/compare-shared; "
            "sarr-viz compare --preset groups-cpu --out runs/groups; "
            "sarr-viz compare --preset groups-gpu --seeds 3 --device cuda --out runs/groups-gpu; "
            "sarr-viz compare --representations 'sarr,trig|C,trig' --train epochs=4 --out runs/quick"
        ),
    )
    p.add_argument("--out", "-o", required=True, metavar="DIR", help="output folder (dataset, runs, compare.md, compare.json)")
    p.add_argument("--preset", choices=("cpu", "paper", "groups-cpu", "groups-gpu"), default="cpu",
                   help="cpu: the T-LESS classes, 64x64 depth, all 14 representations, under 45 min on 2 cores; paper: "
                        "384x384, 40 epochs, the paper's 11 (GPU); groups-cpu: T-LESS classes and the T, O, I, D6, Cinf, Dinf solids, all 14 "
                        "representations, under 45 min on 2 cores; groups-gpu: the same, larger (GPU) [cpu]")
    p.add_argument("--seeds", type=int, default=1, help="training seeds per representation; the table shows mean ± std [1]")
    p.add_argument("--representations", metavar="LIST",
                   help="comma-separated subset, e.g. 'sarr,trig|C,harmonic,6d|min' (default: the preset's: all 14, or "
                        "the paper's 11 for paper)")
    p.add_argument("--scope", choices=("dataset", "dataset*"), default="dataset", help="one network for all classes (dataset*: with a class head) [dataset]")
    p.add_argument("--device", choices=("auto", "cpu", "cuda"), default="auto", help="where to train [auto]")
    p.add_argument("--jobs", type=positive_int, default=1, metavar="N",
                   help="representations trained at once, each in its own process, with the same numbers as one at a "
                        "time (the cpu presets use one torch thread per process: --jobs 2 on two cores) [1]")
    p.add_argument("--train", action="append", type=_key_value, default=[], metavar="KEY=VALUE",
                   help="override a training config key for every run (e.g. epochs=8); repeatable")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..train.compare import compare  # lazy: torch, not for --help
    from ..train.loop import TrainingInterrupted  # lazy: torch

    reps = [r.strip() for r in args.representations.split(",") if r.strip()] if args.representations else None
    try:
        res = compare(args.out, preset=args.preset, seeds=args.seeds, representations=reps, scope=args.scope,
                      device=args.device, train_overrides=dict(args.train), progress=not args.no_progress,
                      jobs=args.jobs)
    except TrainingInterrupted as exc:
        print(f"sarr-viz compare: {exc}", file=sys.stderr)
        return exc.exit_code
    print(res.markdown, end="")
    fig = res.out / "compare_recall.png"
    also = f", {fig}" if fig.is_file() else ""
    print(f"wrote {res.out / 'compare.md'}, {res.out / 'compare.json'}{also} ({res.config['seconds'] / 60:.1f} min now, "
          f"{res.config['train_seconds_total'] / 60:.1f} min of training in all)")
    return 0
