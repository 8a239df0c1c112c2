"""The BOP results table: :class:`PoseTable` (the columns of a results CSV), the
:class:`ReadReport` of a lenient read and its :class:`BopReadWarning`, and the column names.

Read and written by :mod:`sarr_viz.io.bop` (``read_results``, ``write_results``), which re-exports
all of it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterable, Sequence

import numpy as np

STANDARD_COLUMNS = ("scene_id", "im_id", "obj_id", "score", "R", "t", "time")
REQUIRED_COLUMNS = ("scene_id", "im_id", "obj_id", "R")
ID_COLUMNS = ("scene_id", "im_id", "obj_id")
_INT64 = np.iinfo(np.int64)
REPORT_LINES = 5  # line numbers kept (and shown) per kind of problem


class BopReadWarning(UserWarning):
    """The one summary warning of a lenient read (what was ignored or dropped, where)."""


# What a lenient read does with each kind of problem (the summary's words).
_KIND_TEXT = {
    "fields": "rows with the wrong number of fields dropped",
    "id": "rows with a malformed scene_id/im_id/obj_id dropped",
    "R": "malformed R read as missing (scored 180 deg)",
    "t": "malformed t ignored",
    "score": "malformed score ignored",
    "time": "malformed time ignored",
    "R1": "one-number R read as the identity",
}


@dataclass
class ReadReport:
    """What :func:`read_results` let through (``lenient=True``), by kind of problem.

    Attributes:
        path: the file read.
        lenient: whether the read was lenient (a strict read raises instead of counting).
        headerless: the file had no header row and was read in BOP column order.
        counts: rows per kind: ``"fields"`` and ``"id"`` (rows dropped), ``"R"`` (read as
            missing), ``"t"``, ``"score"``, ``"time"`` (ignored).
        lines: the first :data:`REPORT_LINES` 1-based line numbers of each kind.
    """

    path: str = ""
    lenient: bool = False
    headerless: bool = False
    counts: dict[str, int] = field(default_factory=dict)
    lines: dict[str, list[int]] = field(default_factory=dict)

    def add(self, kind: str, lines: Iterable[int]) -> None:
        """Count the rows on ``lines`` (1-based, file order) as problems of ``kind``."""
        got = sorted(int(v) for v in lines)
        if not got:
            return
        self.counts[kind] = self.counts.get(kind, 0) + len(got)
        self.lines[kind] = sorted(self.lines.get(kind, []) + got)[:REPORT_LINES]

    @property
    def total(self) -> int:
        """Rows counted over all kinds (a row with two problems counts twice)."""
        return sum(self.counts.values())

    @property
    def dropped(self) -> int:
        """Rows left out of the table."""
        return self.counts.get("fields", 0) + self.counts.get("id", 0)

    @property
    def clean(self) -> bool:
        return not self.headerless and self.total == 0

    def summary(self) -> str:
        """One line: ``"FILE: read leniently: 2 malformed R read as missing (scored 180 deg; lines 4, 9); ..."``."""
        parts = ["no header row: read in BOP column order"] if self.headerless else []
        for kind, text in _KIND_TEXT.items():
            n = self.counts.get(kind, 0)
            if n:
                shown = ", ".join(str(v) for v in self.lines[kind])
                more = ", ..." if n > len(self.lines[kind]) else ""
                parts.append(f"{n} {text} (line{'s' if n > 1 else ''} {shown}{more})")
        how = "read leniently" if self.lenient else "read"
        return f"{self.path or '<table>'}: {how}: " + ("; ".join(parts) if parts else "nothing to report")


@dataclass(init=False)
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
        read_report: what a lenient read counted (None for a table built in memory).
    """

    scene_id: np.ndarray
    im_id: np.ndarray
    obj_id: np.ndarray
    R: np.ndarray
    score: np.ndarray
    t: np.ndarray
    time: np.ndarray
    extra: dict[str, list[str]]
    columns: list[str]
    lines: np.ndarray
    path: str
    read_report: ReadReport | None

    def __init__(
        self,
        scene_id: np.ndarray | Sequence[int],
        im_id: np.ndarray | Sequence[int],
        obj_id: np.ndarray | Sequence[int],
        R: np.ndarray,
        score: np.ndarray | Sequence[float] | None = None,
        t: np.ndarray | None = None,
        time: np.ndarray | Sequence[float] | None = None,
        extra: dict[str, list[str]] | None = None,
        columns: Sequence[str] | None = None,
        lines: np.ndarray | Sequence[int] | None = None,
        path: str = "",
        read_report: ReadReport | None = None,
    ) -> None:
        n = len(scene_id)
        self.scene_id = np.asarray(scene_id, dtype=np.int64)
        self.im_id = np.asarray(im_id, dtype=np.int64)
        self.obj_id = np.asarray(obj_id, dtype=np.int64)
        self.R = np.asarray(R, dtype=np.float64).reshape(n, 3, 3)
        self.score = np.full(n, np.nan) if score is None else np.asarray(score, dtype=np.float64)
        self.t = np.full((n, 3), np.nan) if t is None else np.asarray(t, dtype=np.float64).reshape(n, 3)
        self.time = np.full(n, -1.0) if time is None else np.asarray(time, dtype=np.float64)
        self.extra = {} if extra is None else extra
        self.columns = list(STANDARD_COLUMNS) if columns is None else list(columns)
        self.lines = np.arange(2, n + 2, dtype=np.int64) if lines is None else np.asarray(lines, dtype=np.int64)
        self.path = path
        self.read_report = read_report
        for name, values in self.extra.items():
            if len(values) != n:
                raise ValueError(f"extra column {name!r} has {len(values)} values for {n} rows")

    def __len__(self) -> int:
        return int(self.scene_id.shape[0])

    def keys(self) -> np.ndarray:
        """``(N, 3)`` int64 rows ``(scene_id, im_id, obj_id)``."""
        return np.stack([self.scene_id, self.im_id, self.obj_id], axis=1)

    def subset(self, idx: np.ndarray | Sequence[int] | slice) -> PoseTable:
        """Rows selected by an index array, boolean mask or slice (a new table)."""
        if isinstance(idx, slice):
            sel = np.arange(len(self))[idx]
        else:
            sel = np.asarray(idx)
            if sel.dtype == bool:
                sel = np.flatnonzero(sel)
        return self.replace(
            scene_id=self.scene_id[sel],
            im_id=self.im_id[sel],
            obj_id=self.obj_id[sel],
            R=self.R[sel],
            score=self.score[sel],
            t=self.t[sel],
            time=self.time[sel],
            extra={k: [v[i] for i in sel] for k, v in self.extra.items()},
            lines=self.lines[sel],
        )

    def replace(self, **changes: object) -> PoseTable:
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
            read_report=self.read_report,
        )
        fields.update(changes)
        return PoseTable(**fields)  # type: ignore[arg-type]

    def where(self, i: int) -> str:
        """``"FILE:LINE"`` of row ``i`` for error messages."""
        return f"{self.path or '<table>'}:{int(self.lines[i])}"
