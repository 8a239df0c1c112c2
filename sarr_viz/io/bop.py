"""BOP results CSV: the one reader and writer of the project (SPEC §6).

Format: header ``scene_id,im_id,obj_id,score,R,t,time``; ``R`` nine numbers, row-major,
space-separated; ``t`` three numbers in mm; ``time`` seconds per image (-1 if unknown).
Columns are read **by header name**; extra columns are kept as text.  Real files have
CRLF line endings, quoted fields containing a line break (the authors' ``time`` field),
``nan`` rotations and empty ``t`` fields: all are accepted.
"""

from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Mapping, Sequence

import numpy as np

from ..errors import InputError
from .atomic import atomic_path
from .jsonfile import read_json

__all__ = [
    "PoseTable",
    "read_results",
    "write_results",
    "read_targets",
    "filter_targets",
    "REQUIRED_COLUMNS",
    "STANDARD_COLUMNS",
]

STANDARD_COLUMNS = ("scene_id", "im_id", "obj_id", "score", "R", "t", "time")
REQUIRED_COLUMNS = ("scene_id", "im_id", "obj_id", "R")


@dataclass
class PoseTable:
    """Poses of a BOP results file, one row per pose, in file order.

    Attributes:
        scene_id, im_id, obj_id: ``(N,)`` int64.
        score: ``(N,)`` float64, nan where empty.
        R: ``(N, 3, 3)`` float64 model-to-camera rotations; nan rows where the file says nan.
        t: ``(N, 3)`` float64 translations in mm; nan where empty.
        time: ``(N,)`` float64 seconds per image, -1 where unknown or empty.
        extra: extra columns (name -> list of N strings), in file order.
        columns: the header as read (standard and extra column names, file order).
        lines: ``(N,)`` int64, the 1-based line on which each row starts.
        path: where the table came from ("" if built in memory).
    """

    scene_id: np.ndarray
    im_id: np.ndarray
    obj_id: np.ndarray
    R: np.ndarray
    score: np.ndarray | None = None
    t: np.ndarray | None = None
    time: np.ndarray | None = None
    extra: dict[str, list[str]] = field(default_factory=dict)
    columns: list[str] = field(default_factory=lambda: list(STANDARD_COLUMNS))
    lines: np.ndarray | None = None
    path: str = ""

    def __post_init__(self) -> None:
        n = len(self.scene_id)
        self.scene_id = np.asarray(self.scene_id, dtype=np.int64)
        self.im_id = np.asarray(self.im_id, dtype=np.int64)
        self.obj_id = np.asarray(self.obj_id, dtype=np.int64)
        self.R = np.asarray(self.R, dtype=np.float64).reshape(n, 3, 3)
        self.score = np.full(n, np.nan) if self.score is None else np.asarray(self.score, dtype=np.float64)
        self.t = np.full((n, 3), np.nan) if self.t is None else np.asarray(self.t, dtype=np.float64).reshape(n, 3)
        self.time = np.full(n, -1.0) if self.time is None else np.asarray(self.time, dtype=np.float64)
        self.lines = np.arange(2, n + 2, dtype=np.int64) if self.lines is None else np.asarray(self.lines, dtype=np.int64)
        for name, values in self.extra.items():
            if len(values) != n:
                raise ValueError(f"extra column {name!r} has {len(values)} values for {n} rows")

    def __len__(self) -> int:
        return int(self.scene_id.shape[0])

    def keys(self) -> np.ndarray:
        """``(N, 3)`` int64 rows ``(scene_id, im_id, obj_id)``."""
        return np.stack([self.scene_id, self.im_id, self.obj_id], axis=1)

    def subset(self, idx: np.ndarray | Sequence[int] | slice) -> "PoseTable":
        """Rows selected by an index array, boolean mask or slice (a new table)."""
        if isinstance(idx, slice):
            sel = np.arange(len(self))[idx]
        else:
            sel = np.asarray(idx)
            if sel.dtype == bool:
                sel = np.flatnonzero(sel)
        return PoseTable(
            scene_id=self.scene_id[sel],
            im_id=self.im_id[sel],
            obj_id=self.obj_id[sel],
            R=self.R[sel],
            score=self.score[sel],
            t=self.t[sel],
            time=self.time[sel],
            extra={k: [v[i] for i in sel] for k, v in self.extra.items()},
            columns=list(self.columns),
            lines=self.lines[sel],
            path=self.path,
        )

    def replace(self, **changes: object) -> "PoseTable":
        """A copy with some fields replaced (e.g. ``R=canonic``)."""
        fields = dict(
            scene_id=self.scene_id,
            im_id=self.im_id,
            obj_id=self.obj_id,
            R=self.R,
            score=self.score,
            t=self.t,
            time=self.time,
            extra={k: list(v) for k, v in self.extra.items()},
            columns=list(self.columns),
            lines=self.lines,
            path=self.path,
        )
        fields.update(changes)
        return PoseTable(**fields)  # type: ignore[arg-type]

    def where(self, i: int) -> str:
        """``"FILE:LINE"`` of row ``i`` for error messages."""
        return f"{self.path or '<table>'}:{int(self.lines[i])}"


def _numbers(text: str, count: int, what: str, where: str, allow_empty: bool) -> list[float] | None:
    text = text.strip()
    if not text:
        if allow_empty:
            return None
        raise InputError(f"{where}: empty {what} field (expected {count} numbers)")
    parts = text.split()
    if len(parts) != count:
        raise InputError(f"{where}: {what} has {len(parts)} numbers, expected {count}: {text[:60]!r}")
    try:
        return [float(p) for p in parts]
    except ValueError:
        raise InputError(f"{where}: {what} is not numeric: {text[:60]!r}") from None


def _scalar(text: str, what: str, where: str, default: float, integer: bool = False) -> float:
    text = text.strip()
    if not text:
        if integer:
            raise InputError(f"{where}: empty {what}")
        return default
    try:
        v = float(text)
    except ValueError:
        raise InputError(f"{where}: {what} {text!r} is not a number") from None
    if integer:
        if not math.isfinite(v) or v != int(v):
            raise InputError(f"{where}: {what} {text!r} is not an integer")
    return v


def read_results(path: str | os.PathLike) -> PoseTable:
    """Read a BOP results CSV (see the module docstring for what is accepted).

    Raises:
        InputError: ``"FILE:LINE: what is wrong"`` for a missing file, a header without the
            required columns, a row with the wrong number of fields or a malformed number.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such file")
    try:
        fh = open(p, newline="", encoding="utf-8-sig")
    except OSError as exc:
        raise InputError(f"{p}: cannot read ({exc.strerror})") from None
    with fh:
        reader = csv.reader(fh)
        try:
            header = next(reader)
        except StopIteration:
            raise InputError(f"{p}: empty file, not a BOP results CSV (expected header {','.join(STANDARD_COLUMNS)})") from None
        except (csv.Error, UnicodeDecodeError) as exc:
            raise InputError(f"{p}:1: not a BOP results CSV ({exc})") from None
        header = [h.strip() for h in header]
        missing = [c for c in REQUIRED_COLUMNS if c not in header]
        if missing:
            raise InputError(
                f"{p}:1: not a BOP results CSV: missing column(s) {', '.join(missing)} "
                f"(header {','.join(header)[:80]!r}; expected {','.join(STANDARD_COLUMNS)})"
            )
        col = {name: i for i, name in enumerate(header)}
        extra_names = [h for h in header if h not in STANDARD_COLUMNS]
        ids: list[tuple[int, int, int]] = []
        rots: list[list[float]] = []
        trans: list[list[float]] = []
        scores: list[float] = []
        times: list[float] = []
        lines: list[int] = []
        extra: dict[str, list[str]] = {n: [] for n in extra_names}
        nan9 = [math.nan] * 9
        nan3 = [math.nan] * 3
        prev_line = reader.line_num
        try:
            for row in reader:
                start = prev_line + 1
                prev_line = reader.line_num
                if not row or all(not c.strip() for c in row):
                    continue
                where = f"{p}:{start}"
                if len(row) != len(header):
                    raise InputError(f"{where}: row has {len(row)} fields, the header has {len(header)}")
                sid = _scalar(row[col["scene_id"]], "scene_id", where, 0, integer=True)
                iid = _scalar(row[col["im_id"]], "im_id", where, 0, integer=True)
                oid = _scalar(row[col["obj_id"]], "obj_id", where, 0, integer=True)
                ids.append((int(sid), int(iid), int(oid)))
                r = _numbers(row[col["R"]], 9, "R", where, allow_empty=True)
                rots.append(nan9 if r is None else r)
                if "t" in col:
                    tt = _numbers(row[col["t"]], 3, "t", where, allow_empty=True)
                    trans.append(nan3 if tt is None else tt)
                else:
                    trans.append(nan3)
                scores.append(_scalar(row[col["score"]], "score", where, math.nan) if "score" in col else math.nan)
                times.append(_scalar(row[col["time"]], "time", where, -1.0) if "time" in col else -1.0)
                lines.append(start)
                for n in extra_names:
                    extra[n].append(row[col[n]])
        except csv.Error as exc:
            raise InputError(f"{p}:{reader.line_num}: malformed CSV ({exc})") from None
        except UnicodeDecodeError:
            raise InputError(f"{p}: not a text CSV file (undecodable bytes)") from None
    n = len(ids)
    id_arr = np.asarray(ids, dtype=np.int64).reshape(n, 3)
    return PoseTable(
        scene_id=id_arr[:, 0],
        im_id=id_arr[:, 1],
        obj_id=id_arr[:, 2],
        R=np.asarray(rots, dtype=np.float64).reshape(n, 3, 3),
        score=np.asarray(scores, dtype=np.float64),
        t=np.asarray(trans, dtype=np.float64).reshape(n, 3),
        time=np.asarray(times, dtype=np.float64),
        extra=extra,
        columns=header,
        lines=np.asarray(lines, dtype=np.int64),
        path=str(p),
    )


def _fmt(v: float) -> str:
    # Shortest text that reads back as the same float: nothing is lost in a round trip.
    if math.isnan(v):
        return "nan"
    if v == int(v) and abs(v) < 1e15:
        return str(int(v))
    return repr(v)


def _fmt_vec(vals: np.ndarray) -> str:
    return " ".join(_fmt(v) for v in vals.tolist())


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
    with atomic_path(path) as tmp:
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh, lineterminator="\n")
            w.writerow(cols)
            R = table.R.reshape(n, 9)
            for i in range(n):
                t_i = table.t[i]
                vals = {
                    "scene_id": str(int(table.scene_id[i])),
                    "im_id": str(int(table.im_id[i])),
                    "obj_id": str(int(table.obj_id[i])),
                    "score": _fmt(float(table.score[i])),
                    "R": _fmt_vec(R[i]),
                    "t": "" if np.all(np.isnan(t_i)) else _fmt_vec(t_i),
                    "time": _fmt(float(table.time[i])),
                }
                row = []
                for c in cols:
                    if c in added:
                        v = added[c][i]
                        row.append(_fmt(float(v)) if isinstance(v, (float, np.floating)) else str(v))
                    elif c in vals:
                        row.append(vals[c])
                    else:
                        row.append(table.extra[c][i])
                w.writerow(row)


def read_targets(path: str | os.PathLike) -> list[tuple[int, int, int, int]]:
    """BOP ``test_targets_*.json``: ``[(scene_id, im_id, obj_id, inst_count), ...]``."""
    p = Path(path)
    data = read_json(p)
    if not isinstance(data, list):
        raise InputError(f"{p}: expected a JSON list of {{scene_id, im_id, obj_id, inst_count}} objects")
    out = []
    for i, item in enumerate(data):
        try:
            out.append((int(item["scene_id"]), int(item["im_id"]), int(item["obj_id"]), int(item.get("inst_count", 1))))
        except (KeyError, TypeError, ValueError):
            raise InputError(f"{p}: target #{i} lacks scene_id/im_id/obj_id: {str(item)[:80]}") from None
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
