"""``sarr-viz predict``: checkpoint(s) + a BOP split -> a BOP results CSV."""

from __future__ import annotations

import argparse

from .common import print_warnings


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "predict",
        help="estimate rotations of a BOP split with trained checkpoints; write a BOP results CSV",
        description=(
            "Run trained networks over a BOP split and write a BOP results CSV: the decoded rotation of every "
            "instance (canonic for SARR and the |C forms; for dataset* networks the predicted symmetry class picks "
            "kappa and the columns pred_sym_cls, gt_sym_cls, sym_cls_predicted are added) with the ground-truth "
            "translation, as the paper scores rotations. `sarr-viz eval` scores the file; `sarr-viz serve` overlays it. "
            "Several --checkpoint (e.g. one per object for the object scope) each predict the objects they were "
            "trained on."
        ),
        epilog=(
            "example: sarr-viz predict --checkpoint runs/sarr/best.pt --dataset data/glyphs --split test "
            "--out pred.csv --gt-out gt.csv && sarr-viz eval --gt gt.csv --pred pred.csv --classes data/glyphs/classes.json"
        ),
    )
    p.add_argument("--checkpoint", "-c", action="append", required=True, metavar="CKPT",
                   help="a checkpoint from `sarr-viz train` (best.pt or last.pt); repeat for several")
    p.add_argument("--dataset", metavar="DIR", help="BOP dataset root (default: the one the checkpoint was trained on)")
    p.add_argument("--split", default="test", help="split folder to predict [test]")
    p.add_argument("--out", "-o", required=True, metavar="PRED.csv", help="results CSV to write")
    p.add_argument("--gt-out", metavar="GT.csv", help="also write the split's canonic ground truth as a BOP CSV (for eval)")
    p.add_argument("--batch-size", type=int, default=32, help="images per forward pass [32]")
    p.add_argument("--device", choices=("auto", "cpu", "cuda"), default="auto", help="where to run [auto]")
    p.add_argument("--workers", type=int, default=0, help="data-loader worker processes [0]")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..train.predict import predict  # lazy: torch, not for --help

    with print_warnings("predict", UserWarning):  # the library's warnings as one line each
        res = predict(args.checkpoint, dataset=args.dataset, split=args.split, out=args.out, gt_out=args.gt_out,
                      batch_size=args.batch_size, device=args.device, workers=args.workers, progress=not args.no_progress)
    msg = f"wrote {res.path}: {len(res.table)} predictions"
    if res.class_accuracy is not None:
        msg += f", symmetry-class accuracy {100 * res.class_accuracy:.1f}%"
    if args.gt_out:
        msg += f"; ground truth {args.gt_out}"
    print(msg)
    return 0
