"""Argument helpers shared by several subcommands (class maps, kappa, warnings)."""

from __future__ import annotations

import argparse
import contextlib
import sys
import warnings
from typing import Iterator

from ..geometry.mesh import UNITS_MM
from ..mapping import ClassMap


def add_class_map_args(p: argparse.ArgumentParser, required: bool = True) -> argparse._MutuallyExclusiveGroup:
    """``--dataset`` / ``--classes`` / ``--kappa``: where each object's symmetry class comes from
    (the group is returned, so a subcommand can add one more alternative)."""
    g = p.add_mutually_exclusive_group(required=required)
    g.add_argument("--dataset", choices=("tless", "itodd"), help="use the shipped classes of a BOP dataset")
    g.add_argument("--classes", metavar="FILE.json", help='JSON object mapping obj_id to a class or kappa, e.g. {"1": "tless:IV", "7": "1,1,6"}')
    g.add_argument("--kappa", metavar="K", help="one symmetry class for every row: a kappa such as 1,1,6 or a class name")
    return g


def class_map_from_args(args: argparse.Namespace, optional: bool = False):
    """The :class:`~sarr_viz.mapping.ClassMap` the flags name; None when ``optional`` and none given."""
    if optional and not (args.dataset or args.classes or args.kappa):
        return None
    return ClassMap.from_args(dataset=args.dataset, classes_file=args.classes, kappa=args.kappa)


def add_lenient_arg(p: argparse.ArgumentParser | argparse._ArgumentGroup, effect: str) -> None:
    """``--lenient``: read messy BOP files (``sarr_viz.io.bop.read_results(lenient=True)``)."""
    p.add_argument(
        "--lenient",
        action="store_true",
        help="read messy BOP CSVs: a file without a header row is read in BOP column order, a malformed R is "
        f"read as missing, a malformed t/score/time is ignored, a row with a bad id or field count is dropped; {effect}; "
        "one warning counts each kind and names the first lines",
    )


def add_units_arg(p: argparse.ArgumentParser | argparse._ArgumentGroup, what: str) -> None:
    """``--units mm|cm|m``: the unit of a mesh's coordinates (read by ``geometry.mesh.mesh_units``)."""
    p.add_argument("--units", choices=tuple(UNITS_MM),
                   help="unit of the mesh's coordinates (default mm, as BOP; when none is given and the diameter is "
                        "under 5 mm or over 10 m in mm, the unit is guessed with a warning). " + what)


@contextlib.contextmanager
def print_warnings(command: str, category: type[Warning] | None = None) -> Iterator[None]:
    """Print every Python warning raised inside as one line ``sarr-viz COMMAND: warning: ...``.

    Printed once the block succeeds; after an error only the error's one line is shown.
    With ``category``, only warnings of that class are lines (the library's); the others keep
    their filters and are shown as Python shows them.
    """
    with warnings.catch_warnings(record=True) as caught:
        if category is None:
            warnings.simplefilter("always")
            warnings.simplefilter("ignore", DeprecationWarning)  # libraries' business, not the user's
            warnings.simplefilter("ignore", PendingDeprecationWarning)
        else:
            warnings.simplefilter("always", category)
        yield
    for w in caught:
        if category is None or w.category is category:
            print(f"sarr-viz {command}: warning: {w.message}", file=sys.stderr)
        else:
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)


def positive_int(text: str) -> int:
    """An argparse type: an integer >= 1 (a usage error otherwise)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} must be at least 1")
    return value
