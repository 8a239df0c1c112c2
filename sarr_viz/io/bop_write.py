"""Writing a BOP results CSV (:func:`write_results`, re-exported by :mod:`sarr_viz.io.bop`):
the columns by header name, each float as the shortest text that reads back as the same
float, written atomically.
"""

from __future__ import annotations

import csv
import math
import os
from typing import Mapping, Sequence

import numpy as np

from .atomic import atomic_path
from .bop_table import ID_COLUMNS, STANDARD_COLUMNS, PoseTable


def _fmt(v: float) -> str:
    # Shortest text that reads back as the same float: nothing is lost in a round trip.
    if not math.isfinite(v):
        return repr(v)  # nan, inf, -inf
    if v == int(v) and abs(v) < 1e15:
        return str(int(v))
    return repr(v)


def _fmt_vec(vals: np.ndarray) -> str:
    return " ".join(_fmt(v) for v in vals.tolist())


def _column_texts(table: PoseTable, name: str, added: Mapping[str, Sequence[object]]) -> list[str]:
    """The N texts of one output column."""
    if name in added:
        return [_fmt(float(v)) if isinstance(v, (float, np.floating)) else str(v) for v in added[name]]
    if name in ID_COLUMNS:
        return [str(v) for v in getattr(table, name).tolist()]
    if name in ("score", "time"):
        return [_fmt(v) for v in getattr(table, name).tolist()]
    if name == "R":
        return [_fmt_vec(r) for r in table.R.reshape(len(table), 9)]
    if name == "t":
        empty = np.isnan(table.t).all(axis=1).tolist()
        return ["" if e else _fmt_vec(v) for e, v in zip(empty, table.t)]
    return [str(v) for v in table.extra[name]]


def write_results(
    path: str | os.PathLike,
    table: PoseTable,
    extra_columns: Mapping[str, Sequence[object]] | None = None,
) -> None:
    """Write ``table`` as a BOP results CSV, atomically (temp file, then rename).

    The header keeps the table's column order (standard columns always present), then any
    ``extra_columns`` (name -> N values).  Line endings are ``\\n``; an empty ``t`` stays empty.
    """
    n = len(table)
    cols = list(table.columns)
    for c in STANDARD_COLUMNS:
        if c not in cols:
            cols.append(c)
    added = dict(extra_columns or {})
    for name, values in added.items():
        if len(values) != n:
            raise ValueError(f"extra column {name!r} has {len(values)} values for {n} rows")
        if name not in cols:
            cols.append(name)
    texts = [_column_texts(table, c, added) for c in cols]
    with atomic_path(path) as tmp:
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh, lineterminator="\n")
            w.writerow(cols)
            w.writerows(zip(*texts))
