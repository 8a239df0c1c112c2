"""BOP results CSV: the one reader and writer of the project (SPEC §6).

Format: header ``scene_id,im_id,obj_id,score,R,t,time``; ``R`` nine numbers, row-major,
space-separated; ``t`` three numbers in mm; ``time`` seconds per image (-1 if unknown).
Columns are read **by header name**; extra columns are kept as text.  Real files have
CRLF line endings, quoted fields containing a line break (the authors' ``time`` field),
``nan`` rotations and empty ``t`` fields: all are accepted.  An ``inf`` anywhere and a
written ``nan`` ``t`` (which the writer could only write back as an empty field) are malformed.

The reader works column-wise: the text is split into rows once (by ``str.split`` when the
file has no quotes, else by the :mod:`csv` module), then each column is converted with
numpy in one call.  Only a column that fails the fast conversion is converted value by
value, to name the first bad line (strict) or to count the bad values (``lenient``).

Strict (the default): any malformed value is an :class:`~sarr_viz.errors.InputError`
naming ``FILE:LINE`` and the value.  ``lenient=True`` reads what it can and reports the
rest in :attr:`PoseTable.read_report` and one :class:`BopReadWarning`:

* a file without a header row is read in BOP column order (7 fields per row);
* a malformed ``R`` is read as missing (nan: it scores 180 deg);
* a malformed ``t``, ``score`` or ``time`` is ignored (nan, nan, -1);
* a row with the wrong number of fields or a malformed id is dropped.

A strict read can still let through what its caller does not use: ``unused=("t", "score",
"time")`` counts a malformed value of those columns in the report (and the warning) instead
of refusing the file.  ``scalar_r="identity"`` reads a one-number ``R`` as the identity, as
the authors' evaluation code does (``sarr-viz eval --as-published``).

This module is the reader; the table types (:class:`PoseTable`, :class:`ReadReport`,
:class:`BopReadWarning`, the column names) live in :mod:`sarr_viz.io.bop_table`, the writer
(:func:`write_results`) in :mod:`sarr_viz.io.bop_write` and the BOP targets
(:func:`read_targets`, :func:`filter_targets`) in :mod:`sarr_viz.io.bop_targets`; all are
re-exported here (``from sarr_viz.io.bop import PoseTable, write_results`` as before).
"""

from __future__ import annotations

import csv
import io
import math
import os
import warnings
from dataclasses import dataclass
from itertools import compress, repeat
from pathlib import Path
from typing import Callable, Iterable, Literal, Sequence

import numpy as np

from ..errors import InputError
from .atomic import read_input_bytes
from .bop_table import (
    _INT64,
    ID_COLUMNS,
    REQUIRED_COLUMNS,
    STANDARD_COLUMNS,
    BopReadWarning,
    PoseTable,
    ReadReport,
)
from .bop_targets import filter_targets, read_targets
from .bop_write import write_results

__all__ = [
    "PoseTable",
    "ReadReport",
    "BopReadWarning",
    "read_results",
    "write_results",
    "read_targets",
    "filter_targets",
    "REQUIRED_COLUMNS",
    "STANDARD_COLUMNS",
]


# --------------------------------------------------------------------------------------
# Reading: text -> rows -> header -> columns


class _Bad(Exception):
    """A malformed value; the message says what is wrong (the caller adds FILE:LINE)."""


def _decode(data: bytes, p: Path) -> str:
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise InputError(f"{p}:{line}: not a text CSV file (undecodable bytes)") from None


def _plain_lines(text: str) -> list[str] | None:
    """The lines of a file without quotes (the common case), else None (use :mod:`csv`).

    Line breaks are LF, CRLF or CR, as for the csv module; without quotes a row is a line
    and its fields are split at commas, which is what csv would do.
    """
    if '"' in text or "\0" in text:
        return None
    if "\r" in text:
        text = text.replace("\r\n", "\n").replace("\r", "\n")
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    if lines and max(map(len, lines)) > csv.field_size_limit():
        return None  # csv names the error
    return lines


def _csv_rows(text: str, p: Path) -> tuple[list[list[str]], list[int]]:
    """Rows (lists of fields) by the csv module, and the 1-based line on which each starts."""
    reader = csv.reader(io.StringIO(text, newline=""))
    rows: list[list[str]] = []
    starts: list[int] = []
    prev = 0
    try:
        for row in reader:
            rows.append(row)
            starts.append(prev + 1)
            prev = reader.line_num
    except csv.Error as exc:
        if not rows:
            raise InputError(f"{p}:1: not a BOP results CSV ({exc})") from None
        raise InputError(f"{p}:{reader.line_num}: malformed CSV ({exc})") from None
    return rows, starts


def _fast_columns(lines: list[str], first: int, ncols: int, id_col: int) -> list[Sequence[str]] | None:
    """The data columns when every data line has ``ncols`` fields and no line is blank.

    One join and one split for the whole file; None where a line differs (the row-wise
    path then names it, skips blank lines or, lenient, drops the row).
    """
    body = lines[first:]
    cols: list[Sequence[str]] = [[] for _ in range(ncols)]
    if not body:
        return cols
    commas = np.fromiter(map(str.count, body, repeat(",")), np.int64, len(body))
    if (commas != ncols - 1).any():
        return None
    flat = ",".join(body).split(",")
    cols = [flat[k::ncols] for k in range(ncols)]
    if not all(map(str.strip, cols[id_col])):
        return None  # a blank line (or an empty id): the row-wise path decides
    return cols


def _tokenize(
    text: str, p: Path, report: ReadReport, hint: str = ""
) -> tuple[list[str], list[Sequence[str]], list[int], str | None]:
    """Header, data columns (text), the line of each data row, and a pending strict error.

    The pending error is the first row with the wrong number of fields (strict): the rows
    before it are returned so that an earlier malformed value is reported first.
    """
    lines = _plain_lines(text)
    if lines is not None:
        if not lines:
            raise InputError(f"{p}: empty file, not a BOP results CSV (expected header {','.join(STANDARD_COLUMNS)})")
        header, first = _header(lines[0].split(","), p, report, hint)
        col = {name: i for i, name in enumerate(header)}
        fast = _fast_columns(lines, first, len(header), col["scene_id"])
        if fast is not None:
            return header, fast, list(range(first + 1, len(lines) + 1)), None
        rows, starts = [line.split(",") for line in lines], list(range(1, len(lines) + 1))
    else:
        rows, starts = _csv_rows(text, p)
        if not rows:
            raise InputError(f"{p}: empty file, not a BOP results CSV (expected header {','.join(STANDARD_COLUMNS)})")
        header, first = _header(rows[0], p, report, hint)
        col = {name: i for i, name in enumerate(header)}
        body = rows[first:]
        if body and set(map(len, body)) == {len(header)}:
            cols: list[Sequence[str]] = list(zip(*body))
            if all(map(str.strip, cols[col["scene_id"]])):  # no blank row: nothing to skip
                return header, cols, starts[first:], None
    data, line_list, pending = _data_rows(rows, starts, first, len(header), p, report)
    fields: list[Sequence[str]] = list(zip(*data)) if data else [() for _ in header]
    return header, fields, line_list, pending


def _looks_headerless(row: list[str]) -> bool:
    """A first row that is data in BOP column order (7 fields, integer ids)."""
    if len(row) != len(STANDARD_COLUMNS):
        return False
    try:
        for text in row[:3]:
            _int_value(text, "id")
    except _Bad:
        return False
    return True


def _header(row: list[str], p: Path, report: ReadReport, hint: str = "") -> tuple[list[str], int]:
    """The column names and the index of the first data row (0 for a headerless file)."""
    header = [h.strip() for h in row]
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if not missing:
        return header, 1
    headerless = _looks_headerless(row)
    if headerless and report.lenient:
        report.headerless = True
        return list(STANDARD_COLUMNS), 0
    more = f"; no header row? --lenient reads it in BOP column order{hint}" if headerless else ""
    raise InputError(
        f"{p}:1: not a BOP results CSV: missing column(s) {', '.join(missing)} "
        f"(header {','.join(header)[:80]!r}; expected {','.join(STANDARD_COLUMNS)}{more})"
    )


def _int_value(text: str, what: str) -> int:
    s = text.strip()
    if not s:
        raise _Bad(f"empty {what}")
    try:
        v = int(s)
    except ValueError:
        try:
            f = float(s)
        except ValueError:
            raise _Bad(f"{what} {s!r} is not a number") from None
        if not math.isfinite(f) or f != int(f):
            raise _Bad(f"{what} {s!r} is not an integer") from None
        v = int(f)
    if not _INT64.min <= v <= _INT64.max:
        raise _Bad(f"{what} {s!r} is out of range (ids must fit in a 64-bit integer)")
    return v


def _float_value(text: str, what: str, default: float) -> float:
    s = text.strip()
    if not s:
        return default
    try:
        v = float(s)
    except ValueError:
        raise _Bad(f"{what} {s!r} is not a number") from None
    if math.isinf(v):
        raise _Bad(f"{what} {s!r} is not finite")
    return v


def _vector_value(text: str, what: str, count: int, finite: bool, allow_nan: bool = True) -> list[float]:
    s = text.strip()
    if not s:
        return [math.nan] * count
    parts = s.split()
    if len(parts) != count:
        raise _Bad(f"{what} has {len(parts)} numbers, expected {count}: {s[:60]!r}")
    try:
        vals = [float(v) for v in parts]
    except ValueError:
        raise _Bad(f"{what} is not numeric: {s[:60]!r}") from None
    if (finite and any(math.isinf(v) for v in vals)) or (not allow_nan and any(math.isnan(v) for v in vals)):
        raise _Bad(f"{what} is not finite: {s[:60]!r}")
    return vals


# A column converter: texts -> (values, [(row, message), ...] for the malformed rows).
Bad = list[tuple[int, str]]


def _one_by_one(col: Sequence[str], rows: Iterable[int], convert: Callable[[str], object], out: np.ndarray) -> Bad:
    """Convert ``col[i]`` for ``i`` in ``rows`` into ``out[i]``; the failures, in row order."""
    bad: Bad = []
    for i in rows:
        try:
            out[i] = convert(col[i])
        except _Bad as exc:
            bad.append((i, str(exc)))
    return bad


def _int_column(col: Sequence[str], what: str) -> tuple[np.ndarray, Bad]:
    n = len(col)
    try:
        return np.array(col, dtype=np.int64).reshape(n), []  # parses as int() does
    except (ValueError, OverflowError):
        out = np.zeros(n, dtype=np.int64)
        return out, _one_by_one(col, range(n), lambda s: _int_value(s, what), out)


def _float_column(col: Sequence[str], what: str, default: float) -> tuple[np.ndarray, Bad]:
    n = len(col)
    try:
        out = np.array(col, dtype=np.float64).reshape(n)
        rows: Iterable[int] = np.flatnonzero(np.isinf(out)).tolist()
    except ValueError:
        out, rows = np.full(n, default), range(n)
    return out, _one_by_one(col, rows, lambda s: _float_value(s, what, default), out)


def _single_spaced(text: str) -> bool:
    """``text`` splits into words at single spaces exactly as ``str.split()`` splits it."""
    if not text.isascii() or "  " in text or text[:1] == " " or text[-1:] == " ":
        return False
    return not (np.frombuffer(text.encode("ascii"), np.uint8) < 32).any()


def _floats(text: str, size: int) -> np.ndarray:
    """The ``size`` numbers of ``text`` (single spaces between them), parsed as ``float()`` does.

    numpy's C parser (``np.fromstring``) where it agrees with ``float()`` on every token
    (decimal and ``inf``/``nan`` spellings; it also takes hex and ``nan(...)``, which
    ``float()`` refuses, so text with an ``x`` or ``(`` goes the exact way), else one
    ``float()`` per token.

    Raises:
        ValueError: a token ``float()`` refuses.
    """
    if not text:
        return np.zeros(0)
    if "x" not in text and "X" not in text and "(" not in text:
        with warnings.catch_warnings():
            warnings.simplefilter("error", DeprecationWarning)  # a token it could not read
            try:
                vals = np.fromstring(text, sep=" ")
            except (ValueError, DeprecationWarning):
                vals = None
        if vals is not None and vals.size == size:
            return vals
    return np.array(text.split(" "), dtype=np.float64)


def _vector_column(col: Sequence[str], what: str, count: int, finite: bool, allow_nan: bool = True) -> tuple[np.ndarray, Bad]:
    """``(N, count)`` floats; an empty field is nan; wrong counts and non-numbers are bad, and
    with ``finite`` an ``inf``, without ``allow_nan`` a written ``nan``.

    Fields with ``count`` numbers at single spaces are converted in one numpy call; only the
    others (and, where the conversion fails, all) are converted one by one.
    """
    n = len(col)
    out = np.full((n, count), np.nan)
    filled = np.fromiter(map(bool, col), bool, n)
    joined = " ".join(compress(col, filled))
    check = filled  # the fields converted one by one
    # Numbers separated by single spaces only (ASCII without control characters, so no other
    # whitespace; no padding): then a field holds its count of spaces + 1 numbers.
    if _single_spaced(joined):
        full = filled & (np.fromiter(map(str.count, col, repeat(" ")), np.int64, n) == count - 1)
        text = joined if full.sum() == filled.sum() else " ".join(compress(col, full))
        try:
            out[full] = _floats(text, count * int(full.sum())).reshape(-1, count)
        except ValueError:
            pass
        else:
            check = filled & ~full
            if finite:
                check |= np.isinf(out).any(axis=1)
            if not allow_nan:
                check |= full & np.isnan(out).any(axis=1)
    return out, _one_by_one(col, np.flatnonzero(check).tolist(), lambda s: _vector_value(s, what, count, finite, allow_nan), out)


@dataclass
class _Columns:
    """The converted columns of the data rows, with every malformed value found."""

    ids: dict[str, np.ndarray]
    R: np.ndarray
    t: np.ndarray
    score: np.ndarray
    time: np.ndarray
    bad: dict[str, Bad]


def _scalar_r(col: Sequence[str], R: np.ndarray, bad: Bad) -> tuple[Bad, Bad]:
    """The bad ``R`` fields that hold one number, set to the identity; ``(still bad, those)``.

    A lone ``nan`` stays a missing pose (the authors' reader drops a row whose ``R`` starts with ``nan``).
    """
    still: Bad = []
    ones: Bad = []
    for i, msg in bad:  # only the malformed fields
        try:
            v = float(col[i])
        except ValueError:
            still.append((i, msg))
            continue
        if not math.isnan(v):
            R[i] = np.eye(3).reshape(9)
            ones.append((i, msg))
    return still, ones


def _convert(fields: list[Sequence[str]], col: dict[str, int], scalar_r: str = "error") -> _Columns:
    n = len(fields[0]) if fields else 0
    bad: dict[str, Bad] = {}
    ids: dict[str, np.ndarray] = {}
    for name in ID_COLUMNS:
        ids[name], bad[name] = _int_column(fields[col[name]], name)
    # nan is R's "no rotation" (it scores 180 deg); a written nan t would be lost (an empty field
    # is written for nan): both are refused, as every inf
    R, bad["R"] = _vector_column(fields[col["R"]], "R", 9, finite=True)
    bad["R1"] = []
    if scalar_r == "identity":
        bad["R"], bad["R1"] = _scalar_r(fields[col["R"]], R, bad["R"])
    t, bad["t"] = _vector_column(fields[col["t"]], "t", 3, finite=True, allow_nan=False) if "t" in col else (np.full((n, 3), np.nan), [])
    score, bad["score"] = _float_column(fields[col["score"]], "score", math.nan) if "score" in col else (np.full(n, np.nan), [])
    time, bad["time"] = _float_column(fields[col["time"]], "time", -1.0) if "time" in col else (np.full(n, -1.0), [])
    return _Columns(ids, R.reshape(n, 3, 3), t, score, time, bad)


def _data_rows(
    rows: list[list[str]], starts: list[int], first: int, ncols: int, p: Path, report: ReadReport
) -> tuple[list[list[str]], list[int], str | None]:
    """Non-blank rows with ``ncols`` fields and their lines.

    Returns:
        ``(rows, lines, error)``: strict, ``rows`` stop before the first row with the wrong
        number of fields and ``error`` says what is wrong with it; lenient, such rows are
        dropped and counted.
    """
    keep = [i for i in range(first, len(rows)) if any(map(str.strip, rows[i]))]
    wrong = [i for i in keep if len(rows[i]) != ncols]
    error = None
    if wrong and report.lenient:
        report.add("fields", (starts[i] for i in wrong))
        dropped = set(wrong)
        keep = [i for i in keep if i not in dropped]
    elif wrong:
        i = wrong[0]
        error = f"{p}:{starts[i]}: row has {len(rows[i])} fields, the header has {ncols}"
        keep = [k for k in keep if k < i]
    return [rows[i] for i in keep], [starts[i] for i in keep], error


def _first_error(cols: _Columns, lines: list[int], p: Path, pending: str | None) -> str | None:
    """The first malformed value in file order (row, then column order), else ``pending``."""
    order = [*ID_COLUMNS, "R", "t", "score", "time"]
    found = [(bad[0][0], order.index(name), bad[0][1]) for name, bad in cols.bad.items() if bad and name in order]
    if not found:
        return pending
    row, _, msg = min(found)
    return f"{p}:{lines[row]}: {msg}"


def _apply_lenient(cols: _Columns, lines: np.ndarray, report: ReadReport) -> np.ndarray:
    """Count every malformed value in ``report``; returns the mask of rows to keep."""
    keep = np.ones(len(lines), dtype=bool)
    for name, bad in cols.bad.items():
        rows = [i for i, _ in bad]
        if not rows or name == "R1":
            continue
        if name in ID_COLUMNS:
            keep[rows] = False
        elif name == "R":
            cols.R[rows] = np.nan
        elif name == "t":
            cols.t[rows] = np.nan
        elif name == "score":
            cols.score[rows] = np.nan
        else:
            cols.time[rows] = -1.0
    id_rows = ~keep
    report.add("id", lines[id_rows].tolist())
    for name in ("R", "t", "score", "time", "R1"):
        rows = sorted({i for i, _ in cols.bad[name]} - set(np.flatnonzero(id_rows).tolist()))
        report.add(name, lines[rows].tolist())
    return keep


def read_results(
    path: str | os.PathLike,
    *,
    lenient: bool = False,
    unused: Sequence[str] = (),
    scalar_r: Literal["error", "identity"] = "error",
    hint: str = "",
) -> PoseTable:
    """Read a BOP results CSV (see the module docstring for what is accepted).

    Args:
        path: the CSV file (a FIFO or ``/dev/stdin`` works too).
        lenient: read what can be read (module docstring); the counts are in the table's
            :attr:`~PoseTable.read_report`, and one :class:`BopReadWarning` summarises them.
        unused: columns among ``t``, ``score``, ``time`` the caller does not use: a malformed
            value there is ignored and counted (as ``lenient`` does) even in a strict read.
        scalar_r: ``"identity"`` reads an ``R`` field of one number as the identity (counted).
        hint: appended to a strict error about the header or an ``R`` value (what the caller
            offers instead, e.g. ``"; eval --as-published ..."``).

    Returns:
        The :class:`PoseTable`, rows in file order, ``read_report`` set.

    Raises:
        InputError: ``"FILE:LINE: what is wrong"`` for a missing or unreadable file, a
            header without the required columns, and (strict) a row with the wrong number
            of fields or a malformed number (``inf`` in ``t``, ``score`` or ``time``, an id
            beyond 64 bits).
    """
    p = Path(path)
    report = ReadReport(path=str(p), lenient=lenient)
    header, fields, line_list, pending = _tokenize(_decode(read_input_bytes(p), p), p, report, hint)
    col = {name: i for i, name in enumerate(header)}
    cols = _convert(fields, col, scalar_r)
    lines = np.asarray(line_list, dtype=np.int64)
    keep = np.ones(len(lines), dtype=bool)
    if lenient:
        keep = _apply_lenient(cols, lines, report)
    else:
        _ignore_unused(cols, lines, report, unused)
        error = _first_error(cols, line_list, p, pending)
        if error:
            raise InputError(error + (hint if cols.bad["R"] and error.endswith(cols.bad["R"][0][1]) else ""))
    extra_names = [h for h in header if h not in STANDARD_COLUMNS]
    extra = {name: list(compress(fields[col[name]], keep)) for name in extra_names}
    table = PoseTable(
        scene_id=cols.ids["scene_id"][keep],
        im_id=cols.ids["im_id"][keep],
        obj_id=cols.ids["obj_id"][keep],
        R=cols.R[keep],
        score=cols.score[keep],
        t=cols.t[keep],
        time=cols.time[keep],
        extra=extra,
        columns=header,
        lines=lines[keep],
        path=str(p),
        read_report=report,
    )
    if not report.clean:
        warnings.warn(report.summary(), BopReadWarning, stacklevel=2)
    return table


def _ignore_unused(cols: _Columns, lines: np.ndarray, report: ReadReport, unused: Sequence[str]) -> None:
    """Strict read: the malformed values of ``unused`` columns set to their defaults and counted."""
    defaults = {"t": math.nan, "score": math.nan, "time": -1.0}
    for name in unused:
        if name not in defaults:
            raise ValueError(f"unused columns are among t, score, time; got {name!r}")
        rows = [i for i, _ in cols.bad[name]]
        if rows:
            getattr(cols, name)[rows] = defaults[name]
            report.add(name, lines[rows].tolist())
        cols.bad[name] = []
    if cols.bad["R1"]:
        report.add("R1", lines[[i for i, _ in cols.bad["R1"]]].tolist())
