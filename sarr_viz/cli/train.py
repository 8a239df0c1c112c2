"""``sarr-viz train``: train a rotation regressor on a BOP dataset (one network per run).

Every key of :class:`sarr_viz.train.config.TrainConfig` is a flag here (``batch_size`` is
``--batch-size``); ``--config FILE.toml|json`` supplies a file of the same keys, flags win.
"""

from __future__ import annotations

import argparse
import sys
import typing
from typing import Any

from ..train.config import TrainConfig, config_fields


def add_config_flags(p: argparse.ArgumentParser, skip: tuple[str, ...] = ()) -> None:
    """One flag per config key (default None: only given flags override the file)."""
    hints = typing.get_type_hints(TrainConfig)
    g = p.add_argument_group("config keys (also valid in --config files)")
    for f in config_fields():
        if f.name in skip:
            continue
        hint = hints[f.name]
        flag = "--" + f.name.replace("_", "-")
        help_ = _flag_help(f.metadata.get("help", ""), f.default)
        if hint is bool:
            g.add_argument(flag, dest=f.name, action=argparse.BooleanOptionalAction, default=None, help=help_)
        elif typing.get_origin(hint) is typing.Literal:
            g.add_argument(flag, dest=f.name, choices=typing.get_args(hint), default=None, help=help_)
        else:
            meta = "LIST" if typing.get_origin(hint) is tuple else f.name.upper()
            g.add_argument(flag, dest=f.name, metavar=meta, default=None, help=help_)


def _flag_help(text: str, default: object) -> str:
    """The key's help with its default appended once (not where the text already gives it,
    nor for an empty default); ``%`` escaped for argparse."""
    shown = ",".join(map(str, default)) if isinstance(default, tuple) else default
    if "default" not in text and shown not in ("", None):
        text = f"{text} (default: {shown!r})"
    return text.replace("%", "%%")


def config_overrides(args: argparse.Namespace, skip: tuple[str, ...] = ()) -> dict[str, object]:
    return {f.name: getattr(args, f.name) for f in config_fields() if f.name not in skip and getattr(args, f.name, None) is not None}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "train",
        help="train a CNN to regress rotations in one representation (SARR, euler, matrix, 6d, quaternion, trig; |C forms)",
        description=(
            "Train one network on a BOP dataset (rendered with `sarr-viz render-dataset`, or real): depth or gray "
            "crops in, a rotation representation out, as the paper (appendix C): Adam lr 6e-4, ReduceLROnPlateau "
            "(factor 0.5, patience 2, threshold 0.15, cooldown 1), losses summed over the batch. Each epoch validates "
            "with AR_C and AR_S (SiSo), logs metrics.csv / metrics.jsonl (and TensorBoard when installed) and keeps "
            "last.pt / best.pt in --out. Ctrl-C or SIGTERM stop after the current step with last.pt at that point; "
            "--resume continues exactly. Multi-GPU / multi-node: start it with torchrun "
            "(torchrun --nproc-per-node N -m sarr_viz train ...)."
        ),
        epilog=(
            "examples: sarr-viz train --dataset data/glyphs --representation 'trig|C' --epochs 10 --batch-size 32 --out runs/trigC; "
            "sarr-viz train --config run.toml --resume"
        ),
    )
    p.add_argument("--config", metavar="FILE", help="a .toml or .json file of config keys")
    p.add_argument(
        "--resume",
        nargs="?",
        const=True,
        default=False,
        metavar="CKPT",
        help="continue the run in --out from its last.pt (or from the checkpoint given)",
    )
    add_config_flags(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..train.loop import TrainingInterrupted, train_from_args  # lazy: torch, not for --help

    try:
        result = train_from_args(args.config, config_overrides(args), resume=args.resume)
    except TrainingInterrupted as exc:
        print(f"sarr-viz train: {exc}", file=sys.stderr)
        return exc.exit_code
    msg = done_message(result)
    if msg:
        print(msg)
    return 0


def done_message(result: Any) -> str | None:
    """The final report line of a run; None on ranks other than 0.

    Under torchrun rank 0 reports for every rank: :func:`~sarr_viz.train.loop.train` returns
    only once all ranks have met at its final barrier, and their weights were checked to
    agree after every epoch, so one line says how all of them ended.
    """
    if result.rank != 0 or not result.history:
        return None
    last = result.history[-1]
    msg = f"done: {result.steps} steps"
    if result.world_size > 1:
        msg += f" on each of {result.world_size} processes (all finished, weights identical on every rank)"
    msg += f"; last {result.last}, best {result.best}"
    if last.get("val_ar_c") is not None:
        msg += f"; final validation AR_C {last['val_ar_c']:.2f}, AR_S {last['val_ar_s']:.2f}"
    return msg
