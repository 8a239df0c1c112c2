"""BOP test targets (``test_targets_*.json``): reading them and keeping a table's target
instances (re-exported by :mod:`sarr_viz.io.bop`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable

import numpy as np

from ..errors import InputError
from .bop_table import _INT64, PoseTable
from .jsonfile import read_json


def read_targets(path: str | os.PathLike) -> list[tuple[int, int, int, int]]:
    """BOP ``test_targets_*.json``: ``[(scene_id, im_id, obj_id, inst_count), ...]``."""
    p = Path(path)
    data = read_json(p)
    if not isinstance(data, list):
        raise InputError(f"{p}: expected a JSON list of {{scene_id, im_id, obj_id, inst_count}} objects")
    out = []
    for i, item in enumerate(data):
        try:
            vals = (int(item["scene_id"]), int(item["im_id"]), int(item["obj_id"]), int(item.get("inst_count", 1)))
        except (KeyError, TypeError, ValueError, AttributeError, OverflowError):
            raise InputError(f"{p}: target #{i} lacks scene_id/im_id/obj_id: {str(item)[:80]}") from None
        if not all(_INT64.min <= v <= _INT64.max for v in vals):
            raise InputError(f"{p}: target #{i} has an id beyond a 64-bit integer: {str(item)[:80]}")
        out.append(vals)
    return out


def filter_targets(
    table: PoseTable,
    targets: Iterable[tuple[int, int, int, int]],
    order: str = "file",
) -> PoseTable:
    """Keep the rows that BOP-19 targets count: per (scene_id, im_id, obj_id) target, the
    first ``inst_count`` rows in file order (``order="file"``, as for ground truth; this
    reproduces the authors' canonic T-LESS file) or the ``inst_count`` highest-scoring rows
    (``order="score"``, as BOP does for predictions).  File order is kept in the output.
    """
    limit = {(s, i, o): n for s, i, o, n in targets}
    keys = table.keys()
    if order not in ("file", "score"):
        raise ValueError(f"order must be 'file' or 'score', got {order!r}")
    idx = np.arange(len(table))
    if order == "score":
        # Stable sort by descending score (nan last), then take the first n per key.
        sc = np.where(np.isnan(table.score), -np.inf, table.score)
        idx = idx[np.argsort(-sc, kind="stable")]
    taken: dict[tuple[int, int, int], int] = {}
    keep = np.zeros(len(table), dtype=bool)
    for i in idx:
        k = (int(keys[i, 0]), int(keys[i, 1]), int(keys[i, 2]))
        n = limit.get(k)
        if n is None:
            continue
        c = taken.get(k, 0)
        if c < n:
            taken[k] = c + 1
            keep[i] = True
    return table.subset(keep)
