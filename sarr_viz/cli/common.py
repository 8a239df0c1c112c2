"""Argument helpers shared by several subcommands (class maps, kappa)."""

from __future__ import annotations

import argparse


def add_class_map_args(p: argparse.ArgumentParser, required: bool = True) -> None:
    """``--dataset`` / ``--classes`` / ``--kappa``: where each object's symmetry class comes from."""
    g = p.add_mutually_exclusive_group(required=required)
    g.add_argument("--dataset", choices=("tless", "itodd"), help="use the shipped classes of a BOP dataset")
    g.add_argument("--classes", metavar="FILE.json", help='JSON object mapping obj_id to a class or kappa, e.g. {"1": "tless:IV", "7": "1,1,6"}')
    g.add_argument("--kappa", metavar="K", help="one symmetry class for every row: a kappa such as 1,1,6 or a class name")


def class_map_from_args(args: argparse.Namespace, optional: bool = False):
    """The :class:`~sarr_viz.mapping.ClassMap` the flags name; None when ``optional`` and none given."""
    from ..mapping import ClassMap

    if optional and not (args.dataset or args.classes or args.kappa):
        return None
    return ClassMap.from_args(dataset=args.dataset, classes_file=args.classes, kappa=args.kappa)
