"""``sarr-viz track``: the same symmetric copy of each object from frame to frame.

A pose estimator is right up to symmetry in every frame, but the copy it picks may change
from one frame to the next (the object appears to spin).  Within each scene, frames are
taken in ``im_id`` order and each object's instances are linked across frames by their
translation (minimum-cost assignment, :func:`link_tracks`); then every prediction is
replaced by the member ``R @ g`` of its class nearest the previous output of its track
(:func:`~sarr_viz.groups.nearest_member`, closed form on continuous axes).  The first pose
of a track is its canonic pose where the class has a valid SARR fold
(:func:`~sarr_viz.mapping.has_valid_fold`), else the member nearest the identity.

Nothing changes visually: ``d_G`` between each output and its input is 0, so every metric
built on ``d_G`` (AR_S) is unchanged, and the raw angle between consecutive outputs of a
track equals their ``d_G``.  A *flip* is a consecutive pair of a track whose raw change is
over :data:`FLIP_RAW_DEG` while its ``d_G`` is under :data:`FLIP_DG_DEG`; the report counts
them before and after, per object.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Literal, Sequence

import numpy as np

from .errors import InputError
from .groups import RotationGroup, group_distance, nearest_member, nearest_to_identity
from .io.atomic import check_writable
from .io.bop import PoseTable, read_results, write_results
from .mapping import ClassMap, ObjectClass, canonicalize_where_valid, check_rotations, has_valid_fold, table_classes
from .metrics import rotation_error_deg

__all__ = [
    "FLIP_RAW_DEG",
    "FLIP_DG_DEG",
    "MAX_LINK_MM",
    "Links",
    "TrackReport",
    "link_tracks",
    "camera_motion",
    "MAX_TRIPLES",
    "track_rotations",
    "track_table",
    "track_file",
    "count_flips",
    "TrackPath",
    "track_path",
]

FLIP_RAW_DEG = 90.0  # a consecutive raw change above this ...
FLIP_DG_DEG = 15.0  # ... while d_G is below this is a flip between symmetric copies
MAX_TRIPLES = 120  # candidate motions (triples of objects) tried per frame by camera_motion
MAX_LINK_MM = 150.0  # default: farthest distance (mm) from a track's carried translation that links


@dataclass
class Links:
    """Tracks of a table's rows (:func:`link_tracks`).

    Attributes:
        track: ``(N,)`` int64 track id of each row (0, 1, ... as tracks start: scene, im_id), -1 for
            a row left out (no rotation).
        prev: ``(N,)`` int64 the previous row of the same track, -1 where a track starts.
        depth: ``(N,)`` int64 the position of each row in its track (0 at the start).
    """

    track: np.ndarray
    prev: np.ndarray
    depth: np.ndarray

    @property
    def n_tracks(self) -> int:
        return int(self.track.max(initial=-1)) + 1


Motion = Literal["camera", "none"]


def _distances(t_now: np.ndarray, t_last: np.ndarray) -> np.ndarray:
    """``(k, m)`` translation distances (mm); inf where a translation is missing."""
    d = np.linalg.norm(t_now[:, None, :] - t_last[None, :, :], axis=-1)
    return np.where(np.isfinite(d), d, np.inf)


def _link_frame(t_now: np.ndarray, t_last: np.ndarray, max_distance: float, same: np.ndarray | None = None) -> np.ndarray:
    """For each of ``k`` instances of one frame, the index of the track it continues among ``m``
    (``-1``: none near enough), by minimum-cost assignment of translation distances.

    ``same``: ``(k, m)`` bool, the pairs that may link (one object's instances and tracks); the
    others are never linked, and the assignment is the one made object by object.
    """
    from scipy.optimize import linear_sum_assignment

    out = np.full(len(t_now), -1, dtype=np.int64)
    if len(t_last) == 0 or len(t_now) == 0:
        return out
    d = _distances(t_now, t_last)
    allowed = np.ones(d.shape, bool) if same is None else np.asarray(same, bool)
    # Tiers, each costing more than every pairing of the tier below together: a missing
    # translation is paired only where it must be, another object's track only where nothing
    # else is left (a huge constant such as 1e18 would swamp the millimetres in rounding).
    finite = np.isfinite(d) & allowed
    missing = (float(d[finite].max(initial=0.0)) + 1.0) * (min(d.shape) + 1)
    other = (missing + 1.0) * (min(d.shape) + 1)
    r, c = linear_sum_assignment(np.where(finite, d, np.where(allowed, missing, other)))
    ok = (d[r, c] <= max_distance) & allowed[r, c]
    out[r[ok]] = c[ok]
    return out


def _kabsch(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Batched least-squares rigid motion ``b ~ C a + c``: ``(..., P, 3)`` twice -> ``(..., 3, 3), (..., 3)``."""
    ma, mb = a.mean(-2, keepdims=True), b.mean(-2, keepdims=True)
    H = np.swapaxes(a - ma, -1, -2) @ (b - mb)
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(np.swapaxes(Vt, -1, -2) @ np.swapaxes(U, -1, -2)))
    D = np.broadcast_to(np.eye(3), H.shape).copy()
    D[..., 2, 2] = d
    C = np.swapaxes(Vt, -1, -2) @ D @ np.swapaxes(U, -1, -2)
    return C, (mb - ma @ np.swapaxes(C, -1, -2))[..., 0, :]


def camera_motion(t_from: np.ndarray, t_to: np.ndarray, inlier_mm: float = 20.0) -> tuple[np.ndarray, np.ndarray]:
    """The rigid motion ``x -> C x + c`` taking points of one frame to the next (static scene,
    moving camera), fitted robustly to corresponding translations.

    Every triple of pairs (up to :data:`MAX_TRIPLES`, in a fixed order) gives a candidate (batched Kabsch by
    SVD); the one with the most pairs within ``inlier_mm`` wins and is refitted on them, so
    wrong estimates among the pairs do not spoil the motion.

    Args:
        t_from, t_to: ``(P, 3)`` the same objects' translations (mm) in two frames.
        inlier_mm: the residual (mm) within which a pair agrees with a candidate.

    Returns:
        ``(C (3, 3), c (3,))``; the identity where fewer than 3 finite pairs agree or the
        points are (nearly) collinear.
    """
    from itertools import combinations, islice

    ok = np.isfinite(t_from).all(axis=1) & np.isfinite(t_to).all(axis=1)
    a, b = t_from[ok], t_to[ok]
    if len(a) < 3 or np.linalg.matrix_rank(a - a.mean(0), tol=1.0) < 2:
        return np.eye(3), np.zeros(3)
    tri = np.array(list(islice(combinations(range(len(a)), 3), MAX_TRIPLES)))
    C, c = _kabsch(a[tri], b[tri])
    res = np.linalg.norm(np.einsum("kij,pj->kpi", C, a) + c[:, None, :] - b[None], axis=-1)
    inl = res <= inlier_mm
    best = inl[int(np.argmax(inl.sum(1)))]
    if best.sum() < 3 or np.linalg.matrix_rank(a[best] - a[best].mean(0), tol=1.0) < 2:
        return np.eye(3), np.zeros(3)
    return _kabsch(a[best], b[best])


def _frame_motion(
    table: PoseTable, prev_rows: np.ndarray, rows: np.ndarray, guess: tuple[np.ndarray, np.ndarray], max_distance: float
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`camera_motion` between two frames.

    Started from the objects seen exactly once in both frames (at least 3), else from
    ``guess`` (the previous motion: the camera moves smoothly); then refined by
    pairing each object's instances of the two frames (minimum-cost assignment of the
    carried translations, pairs within ``max_distance``) and fitting again, twice.
    """
    def once(r: np.ndarray) -> dict[int, int]:
        ids, first, count = np.unique(table.obj_id[r], return_index=True, return_counts=True)
        return {int(i): int(r[f]) for i, f, n in zip(ids, first, count) if n == 1}

    a, b = once(prev_rows), once(rows)
    both = sorted(a.keys() & b.keys())
    C, c = guess
    if len(both) >= 3:
        C, c = camera_motion(table.t[[a[o] for o in both]], table.t[[b[o] for o in both]])
    same = table.obj_id[rows][:, None] == table.obj_id[prev_rows][None, :]
    for _ in range(2):
        link = _link_frame(table.t[rows], table.t[prev_rows] @ C.T + c, max_distance, same)
        by_obj = np.argsort(table.obj_id[rows[link >= 0]], kind="stable")  # pairs in object order
        src, dst = prev_rows[link[link >= 0]][by_obj], rows[link >= 0][by_obj]
        if len(src) < 3:
            break
        C, c = camera_motion(table.t[src], table.t[dst], inlier_mm=max_distance / 2)
    return C, c


@dataclass
class _Open:
    """The open tracks of one scene: last row, object and (motion-compensated) translation."""

    row: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    obj: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    t: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))


def link_tracks(
    table: PoseTable, max_distance: float = MAX_LINK_MM, valid: np.ndarray | None = None, motion: Motion = "camera"
) -> Links:
    """Link each object's instances across the frames of each scene by translation.

    Within a scene, frames are visited in ``im_id`` order.  With ``motion="camera"`` the
    open tracks' translations are first carried into the new frame by the camera motion
    between the two frames (:func:`camera_motion` on the objects seen once in both; BOP
    scenes are static, the camera moves); ``"none"`` keeps them (objects tracked by a fixed
    camera).  Then each object's instances in the frame are assigned to its open tracks by
    ``scipy.optimize.linear_sum_assignment`` on the distances; a pair farther than
    ``max_distance`` mm is not linked, and an instance left unassigned starts a new track.
    A track missing from a frame stays open for later frames.

    Args:
        table: the poses (``t`` in mm; a missing ``t`` is never near anything, unless
            ``max_distance`` is inf).
        max_distance: the largest distance (mm) between an instance and a track's carried
            translation that links them.
        valid: ``(N,)`` rows to track (default: rows with a finite rotation); others get -1.
        motion: ``"camera"`` or ``"none"`` (above).

    Returns:
        :class:`Links`.
    """
    n = len(table)
    if valid is None:
        valid = np.isfinite(table.R).all(axis=(1, 2))
    links = Links(np.full(n, -1, dtype=np.int64), np.full(n, -1, dtype=np.int64), np.zeros(n, dtype=np.int64))
    rows = np.flatnonzero(valid)
    rows = rows[np.lexsort((rows, table.im_id[rows], table.scene_id[rows]))]
    frame = np.stack([table.scene_id[rows], table.im_id[rows]], axis=1)
    cut = np.flatnonzero(np.r_[True, (frame[1:] != frame[:-1]).any(axis=1)] if len(rows) else np.zeros(0, bool))
    bounds = cut.tolist() + [len(rows)]
    opened = _Open()
    counter = [0]
    still = (np.eye(3), np.zeros(3))
    step = still
    for k, (a, b) in enumerate(zip(bounds[:-1], bounds[1:])):
        now = rows[a:b]
        if k == 0 or table.scene_id[now[0]] != table.scene_id[rows[bounds[k - 1]]]:
            opened, step = _Open(), still
        elif motion == "camera" and len(opened.row):
            step = _frame_motion(table, rows[bounds[k - 1] : a], now, step, max_distance)
            opened.t = opened.t @ step[0].T + step[1]
        _link_objects(table, now, opened, links, max_distance, counter)
    return links


def _link_objects(table: PoseTable, now: np.ndarray, opened: _Open, links: Links, max_distance: float, counter: list[int]) -> None:
    """Assign the instances of one frame (``now``) to the open tracks of their object, in place."""
    link = _link_frame(table.t[now], opened.t, max_distance, table.obj_id[now][:, None] == opened.obj[None, :])
    cont, slots = now[link >= 0], link[link >= 0]
    p = opened.row[slots]
    links.track[cont], links.prev[cont], links.depth[cont] = links.track[p], p, links.depth[p] + 1
    opened.row[slots], opened.t[slots] = cont, table.t[cont]
    new = now[link < 0]
    new = new[np.argsort(table.obj_id[new], kind="stable")]  # new tracks numbered object by object
    links.track[new] = counter[0] + np.arange(len(new))
    counter[0] += len(new)
    opened.row = np.r_[opened.row, new]
    opened.obj = np.r_[opened.obj, table.obj_id[new].astype(np.int64)]
    opened.t = np.vstack([opened.t, table.t[new]])


def _start_poses(R: np.ndarray, cls: ObjectClass) -> np.ndarray:
    """First poses of tracks: canonic where the class has a valid fold, else nearest the identity."""
    if has_valid_fold(cls):
        return nearest_member(R, canonicalize_where_valid(R, [cls] * len(R)), cls.group())
    return nearest_to_identity(R, cls.group())


def track_rotations(R: np.ndarray, links: Links, classes: Sequence[ObjectClass]) -> np.ndarray:
    """Each row's member of its class nearest the previous output of its track.

    Vectorised over the rows of one class at one depth (all tracks advance together).

    Args:
        R: ``(N, 3, 3)`` rotations.
        links: the tracks (:func:`link_tracks`); rows with track -1 are copied unchanged.
        classes: ``(N,)`` each row's class.

    Returns:
        ``(N, 3, 3)``: ``d_G`` 0 to ``R`` on every row.
    """
    R = np.asarray(R, dtype=np.float64)
    if R.shape != (len(links.track), 3, 3):
        raise ValueError(f"expected ({len(links.track)}, 3, 3) rotations, got shape {R.shape}")
    out = R.copy()
    unique, code = _class_codes(classes)
    tracked = links.track >= 0
    for k, cls in enumerate(unique):
        mine = np.flatnonzero(tracked & (code == k))
        if not mine.size:
            continue
        first = mine[links.depth[mine] == 0]
        out[first] = _start_poses(R[first], cls)
        group = cls.group()
        for d in range(1, int(links.depth[mine].max()) + 1):
            at = mine[links.depth[mine] == d]
            out[at] = nearest_member(R[at], out[links.prev[at]], group)
    return out


def count_flips(R: np.ndarray, links: Links, classes: Sequence[ObjectClass]) -> np.ndarray:
    """``(N,)`` bool: row ``i`` flips from the previous row of its track (raw change over
    :data:`FLIP_RAW_DEG` while ``d_G`` is under :data:`FLIP_DG_DEG`)."""
    out = np.zeros(len(links.prev), dtype=bool)
    linked = np.flatnonzero(links.prev >= 0)
    if not linked.size:
        return out
    raw = rotation_error_deg(R[linked], R[links.prev[linked]])
    dg = np.full(linked.size, np.inf)
    unique, code = _class_codes(classes)
    for k, cls in enumerate(unique):
        sel = code[linked] == k
        P = linked[sel]
        if P.size:
            dg[sel] = np.degrees(group_distance(R[P], R[links.prev[P]], cls.group()))
    out[linked] = (raw > FLIP_RAW_DEG) & (dg < FLIP_DG_DEG)
    return out


def _class_codes(classes: Sequence[ObjectClass]) -> tuple[list[ObjectClass], np.ndarray]:
    """The distinct classes (first-seen order) and ``(N,)`` each row's index among them."""
    index = {c: k for k, c in enumerate(dict.fromkeys(classes))}
    return list(index), np.fromiter((index[c] for c in classes), np.int64, len(classes))


@dataclass
class ObjectTracks:
    """One object's line of the report."""

    obj_id: int
    class_name: str
    rows: int
    tracks: int
    links: int
    flips_before: int
    flips_after: int

    @property
    def flips_removed(self) -> int:
        return self.flips_before - self.flips_after

    def line(self) -> str:
        return (
            f"obj {self.obj_id} ({self.class_name}): {self.rows} rows, {self.tracks} tracks, {self.links} links; "
            f"{self.flips_removed} flip{'' if self.flips_removed == 1 else 's'} removed ({self.flips_before} before, {self.flips_after} after)"
        )


@dataclass
class TrackReport:
    """What :func:`track_table` did.

    Attributes:
        rows: rows written.
        nan_rows: rows without a rotation (passed through, not tracked).
        invalid_rows: non-rotations written as nan (``lenient``).
        no_t_rows: tracked rows without a translation (each starts its own track unless
            ``max_distance`` is inf).
        first_invalid: ``"FILE:LINE: why"`` of the first non-rotation ("" if none).
        per_object: one :class:`ObjectTracks` per obj_id, in id order.
        max_distance: the linking threshold used (mm).
    """

    rows: int = 0
    nan_rows: int = 0
    invalid_rows: int = 0
    no_t_rows: int = 0
    first_invalid: str = ""
    per_object: list[ObjectTracks] = field(default_factory=list)
    max_distance: float = MAX_LINK_MM

    @property
    def flips_before(self) -> int:
        return sum(o.flips_before for o in self.per_object)

    @property
    def flips_after(self) -> int:
        return sum(o.flips_after for o in self.per_object)

    def summary(self) -> str:
        tracks = sum(o.tracks for o in self.per_object)
        parts = [
            f"{self.rows} rows in {tracks} tracks (linked within {self.max_distance:g} mm)",
            f"{self.flips_before - self.flips_after} flips removed ({self.flips_before} before, {self.flips_after} after)",
        ]
        if self.invalid_rows:
            parts.append(f"{self.invalid_rows} not rotations, written as nan (--lenient)")
        if self.nan_rows:
            parts.append(f"{self.nan_rows} nan rotations passed through")
        if self.no_t_rows and np.isfinite(self.max_distance):
            parts.append(f"{self.no_t_rows} rows without a translation start their own tracks (--max-distance inf links by frame order)")
        return "; ".join(parts)


def _per_object(table: PoseTable, links: Links, flips: tuple[np.ndarray, np.ndarray], classes: dict[int, ObjectClass]) -> list[ObjectTracks]:
    before, after = flips
    out = []
    for oid, cls in sorted(classes.items()):
        sel = table.obj_id == oid
        tr = links.track[sel]
        out.append(ObjectTracks(
            obj_id=oid, class_name=cls.name, rows=int(sel.sum()), tracks=int(np.unique(tr[tr >= 0]).size),
            links=int((links.prev[sel] >= 0).sum()), flips_before=int(before[sel].sum()), flips_after=int(after[sel].sum()),
        ))
    return out


def _check_distance(max_distance: float) -> None:
    if not max_distance > 0:
        raise InputError(f"--max-distance must be positive (mm), got {max_distance:g}")


def track_table(
    table: PoseTable, class_map: ClassMap, max_distance: float = MAX_LINK_MM, lenient: bool = False, motion: Motion = "camera"
) -> tuple[PoseTable, Links, TrackReport]:
    """Track every object of ``table`` (module docstring): the same rows, ``R`` replaced.

    Args:
        table: the predictions (BOP results).
        class_map: obj_id -> class (kappa class or group).
        max_distance: the largest translation change (mm) that links two frames (> 0; inf
            links every instance whatever its translation).
        lenient: write non-rotations as nan instead of failing.
        motion: how open tracks are carried into the next frame (:func:`link_tracks`).

    Returns:
        ``(tracked table, links, report)``; matrices within ``mapping.SO3_TOL`` of SO(3) are
        re-orthonormalised first (as ``map`` does), nan rotations pass through untracked.

    Raises:
        InputError: unknown obj_id or (strict) a non-rotation, naming file and line; a
            ``max_distance`` that is not positive.
    """
    _check_distance(max_distance)
    classes = table_classes(table, class_map)
    check = check_rotations(table, "missing" if lenient else "raise", hint="use --lenient to write it as nan")
    links = link_tracks(table, max_distance, valid=check.finite, motion=motion)  # R is not read where valid is given
    row_classes = [classes[int(o)] for o in table.obj_id.tolist()]
    out = track_rotations(check.R, links, row_classes)
    flips = (count_flips(check.R, links, row_classes), count_flips(out, links, row_classes))
    report = TrackReport(
        rows=len(table),
        nan_rows=int((~check.finite).sum()) - (check.n_invalid if lenient else 0),
        invalid_rows=check.n_invalid if lenient else 0,
        no_t_rows=int((check.finite & ~np.isfinite(table.t).all(axis=1)).sum()),
        first_invalid=f"{check.first_where}: {check.first_why}" if check.first_where else "",
        per_object=_per_object(table, links, flips, classes),
        max_distance=max_distance,
    )
    return table.replace(R=out), links, report


def track_file(
    src: str | os.PathLike,
    out: str | os.PathLike,
    class_map: ClassMap,
    max_distance: float = MAX_LINK_MM,
    lenient: bool = False,
    with_track_ids: bool = False,
    motion: Motion = "camera",
) -> TrackReport:
    """Read ``src``, track (:func:`track_table`), write ``out`` atomically (same columns; with
    ``with_track_ids`` an extra ``track`` column, -1 for untracked rows).

    ``out`` is checked first; ``lenient`` reads ``src`` leniently (one
    :class:`~sarr_viz.io.bop.BopReadWarning`) and writes non-rotations as nan.
    """
    _check_distance(max_distance)
    check_writable(out)
    table = read_results(src, lenient=lenient)
    if len(table) == 0:
        raise InputError(f"{src}: no rows to track")
    tracked, links, report = track_table(table, class_map, max_distance=max_distance, lenient=lenient, motion=motion)
    extra = {"track": links.track.tolist()} if with_track_ids else None
    write_results(out, tracked, extra_columns=extra)
    return report


# --------------------------------------------------------------------------------------
# One object's tracks in one scene, for the figures and the explorer


@dataclass
class TrackPath:
    """One object's predictions over the frames of one scene, raw and tracked.

    Attributes:
        scene_id, obj_id: what is shown.
        class_name: the object's class.
        group: its rotation group.
        im_id: ``(K,)`` the frame of each row, ascending (rows of one frame by track).
        track: ``(K,)`` track ids (renumbered 0, 1, ... in order of appearance).
        prev: ``(K,)`` the previous row of the same track among these ``K`` (-1 at a start).
        raw, tracked: ``(K, 3, 3)`` the rotations in the file and after tracking.
        raw_change_deg, tracked_change_deg: ``(K,)`` the angle to the previous pose of the
            track (nan at a start); tracked equals ``d_G`` of the raw pair.
        flips, tracked_flips: ``(K,)`` the raw (tracked) pair is a flip (:func:`count_flips`).
        rows: ``(K,)`` the rows of the table.
    """

    scene_id: int
    obj_id: int
    class_name: str
    group: RotationGroup
    im_id: np.ndarray
    track: np.ndarray
    prev: np.ndarray
    raw: np.ndarray
    tracked: np.ndarray
    raw_change_deg: np.ndarray
    tracked_change_deg: np.ndarray
    flips: np.ndarray
    tracked_flips: np.ndarray
    rows: np.ndarray

    @property
    def n_tracks(self) -> int:
        return int(self.track.max(initial=-1)) + 1


def track_path(
    table: PoseTable,
    class_map: ClassMap,
    scene_id: int,
    obj_id: int,
    max_distance: float = MAX_LINK_MM,
    motion: Motion = "camera",
    precomputed: tuple[PoseTable, Links] | None = None,
) -> TrackPath:
    """:func:`track_table` on the whole table (the camera motion needs every object), then the
    rows of one object in one scene (untracked rows, without a rotation, left out).

    ``precomputed``: the ``(table, links)`` :func:`track_table` gave for this table and classes,
    reused (the explorer tracks a file once, then shows object after object at once).

    Raises:
        InputError: the scene or the object is not in the table (naming what is).
    """
    scenes = np.unique(table.scene_id)
    if scene_id not in scenes:
        raise InputError(f"{table.path or '<table>'}: no scene {scene_id}; scenes: {_id_list(scenes)}")
    here = table.scene_id == scene_id
    if obj_id not in table.obj_id[here]:
        raise InputError(f"{table.path or '<table>'}: no obj_id {obj_id} in scene {scene_id}; objects there: {_id_list(np.unique(table.obj_id[here]))}")
    out, links = precomputed if precomputed is not None else track_table(table, class_map, max_distance=max_distance, motion=motion)[:2]
    rows = np.flatnonzero(here & (table.obj_id == obj_id) & (links.track >= 0))
    rows = rows[np.lexsort((links.track[rows], table.im_id[rows]))]
    pos = np.full(len(table), -1, dtype=np.int64)
    pos[rows] = np.arange(len(rows))
    prev = np.where(links.prev[rows] >= 0, pos[np.maximum(links.prev[rows], 0)], -1)
    _, track = np.unique(links.track[rows], return_inverse=True)
    first_seen = np.unique(track.ravel(), return_index=True)[1]
    renumber = np.empty_like(first_seen)
    renumber[np.argsort(first_seen)] = np.arange(len(first_seen))
    cls = class_map(obj_id)
    raw, tracked = table.R[rows], out.R[rows]
    has = prev >= 0
    change = [np.full(len(rows), np.nan), np.full(len(rows), np.nan)]
    for k, R in enumerate((raw, tracked)):
        change[k][has] = rotation_error_deg(R[has], R[prev[has]])
    sub = Links(track.ravel(), prev, np.zeros(len(rows), np.int64))
    return TrackPath(
        int(scene_id), int(obj_id), cls.name, cls.group(), table.im_id[rows], renumber[track.ravel()], prev, raw, tracked,
        change[0], change[1], count_flips(raw, sub, [cls] * len(rows)), count_flips(tracked, sub, [cls] * len(rows)), rows,
    )


def _id_list(ids: np.ndarray, most: int = 20) -> str:
    shown = ", ".join(str(int(v)) for v in ids[:most])
    return shown + (", ..." if len(ids) > most else "")
