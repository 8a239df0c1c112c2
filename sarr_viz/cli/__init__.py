"""``sarr-viz``: the command line.  Argument parsing only: each subcommand calls one
library function.  Every subcommand lives in its own module here and exposes
``register(subparsers)``, which adds its parser and sets ``func`` (``args -> exit code``).
"""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings
from typing import Any, NoReturn, Sequence

from .. import __version__
from ..errors import SarrVizError, SarrVizWarning

# Subcommand modules, in --help order.
COMMANDS = (
    "serve",
    "plot",
    "map",
    "track",
    "eval",
    "check",
    "detect",
    "primitives",
    "render_dataset",
    "train",
    "predict",
    "compare",
)


class Parser(argparse.ArgumentParser):
    """The parser of ``sarr-viz`` and of every subcommand (argparse makes subparsers of the same class).

    Options are never abbreviated (``--gt`` is not ``--gt-column``), and a usage error is one
    line on stderr, ``PROG: error: MESSAGE (see PROG --help)``, exit status 2, as every other
    bad input (argparse would print the whole usage first).
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs["allow_abbrev"] = False
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        print(f"{self.prog}: error: {message} (see {self.prog} --help)", file=sys.stderr)
        sys.exit(2)


def build_parser(commands: Sequence[str] = COMMANDS) -> argparse.ArgumentParser:
    """The ``sarr-viz`` parser with the subcommands ``commands`` (module names; default all)."""
    parser = Parser(
        prog="sarr-viz",
        description=(
            "Interactive 3D symmetry visualisation toolkit for SARR, the Symmetry-Aware Rotation "
            "Representation (Kriegler, Beleznai, Gelautz, IJCV 2026). Angles on the command line "
            "are in degrees; kappa is written like 1,1,inf; a bare class name such as II means T-LESS."
        ),
    )
    parser.add_argument("--version", action="version", version=f"sarr-viz {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in commands:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def _command_of(argv: Sequence[str]) -> str | None:
    """The subcommand module a command line names (``render-dataset`` -> ``render_dataset``), if any.

    Only that subcommand's module (and what it imports) is loaded to run it, so ``sarr-viz
    eval`` does not import the explorer, the trainer or the figures; ``sarr-viz --help``
    loads them all to list them.
    """
    for token in argv:
        if token.startswith("-"):
            return None  # a top-level option (--help, --version) comes first
        name = token.replace("-", "_")
        return name if name in COMMANDS else None
    return None


# Optional dependencies a subcommand may need, and how to get them (one line).
_OPTIONAL = {
    "torch": "this command needs PyTorch, which is not installed: run `bash scripts/setup.sh` (it installs the CPU "
    "build) or `.venv/bin/pip install torch`",
    "viser": "this command needs viser, which is not installed: run `bash scripts/setup.sh` or `.venv/bin/pip install -e '.[viz]'`",
    "pyrender": "this command needs pyrender, which is not installed: run `bash scripts/setup.sh` or `.venv/bin/pip install -e '.[viz]'`",
}


def _innermost(parser: argparse.ArgumentParser, args: argparse.Namespace) -> argparse.ArgumentParser:
    """The parser of the (sub)subcommand ``args`` names (``sarr-viz plot recall``)."""
    while True:
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        name = getattr(args, subs[0].dest, None) if subs else None
        if name not in (subs[0].choices if subs else {}):
            return parser
        parser = subs[0].choices[name]


def _one_line_warnings(command: str) -> None:
    """Show every :class:`~sarr_viz.errors.SarrVizWarning` at once as ``sarr-viz COMMAND: warning: ...``
    (inside ``warnings.catch_warnings``, which restores Python's own display afterwards)."""
    shown = warnings.showwarning

    def show(message: Warning | str, category: type[Warning], *rest: Any, **kw: Any) -> None:
        if issubclass(category, SarrVizWarning):
            print(f"sarr-viz {command}: warning: {message}", file=sys.stderr)
        else:
            shown(message, category, *rest, **kw)

    warnings.showwarning = show
    warnings.simplefilter("always", SarrVizWarning)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    command = _command_of(argv)
    parser = build_parser((command,) if command else COMMANDS)
    args, extra = parser.parse_known_args(argv)
    if extra:  # said by the (sub)command that was given them, with its --help
        _innermost(parser, args).error(f"unrecognized arguments: {' '.join(extra)}")
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        with warnings.catch_warnings():
            _one_line_warnings(args.command)
            return int(args.func(args) or 0)
    except SarrVizError as exc:
        print(f"sarr-viz {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except ModuleNotFoundError as exc:
        if exc.name not in _OPTIONAL:
            raise
        print(f"sarr-viz {args.command}: error: {_OPTIONAL[exc.name]}", file=sys.stderr)
        return 2
    except OSError as exc:
        # A file-system error the library did not turn into an InputError: still one line.
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"sarr-viz {args.command}: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
