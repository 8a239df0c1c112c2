"""The check of a class or group (:func:`check`, :func:`check_all`), the table and the explorer's violation masks."""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, Iterable, Sequence

import numpy as np
from scipy.spatial.transform import Rotation

try:  # optional: BLAS on one thread while measuring (see _one_blas_thread)
    from threadpoolctl import threadpool_limits
except ImportError:  # pragma: no cover - then BLAS keeps its own thread count
    threadpool_limits = None

from .. import sarr
from ..errors import InputError
from ..geometry.detect import mesh_fit
from ..grids import RotationGrid, make_grid
from ..groups import RotationGroup, parse_group
from ..representations import get_representation
from ..symmetry import (
    ALL_CLASSES,
    SymLike,
    SymmetryClass,
    SymmetryError,
    format_kappa,
    resolve,
    resolve_group,
)
from .measurements import _p4_bad, measure
from .result import DEFAULT_SPACES, FRAME_SEED, NAMED_GROUPS, P3_TOL_DEG, PROPERTIES, REPRESENTATIONS, CheckResult
from .subjects import Subject, harmonic_subject, sarr_subject

# --------------------------------------------------------------------------------------
# The check


def _add_mesh_report(res: CheckResult, mesh: Any, mesh_tol_mm: float | None, frame_change: bool) -> None:
    """Judge P1/P2 from the geometry too (``P1_mesh``, ``P2_mesh``; SPEC §6's distance rule)."""
    assert isinstance(res.sym, SymmetryClass)
    R = res.grid.matrices
    C = sarr.canonicalize(R, res.sym, frame_change=frame_change)
    report = mesh_fit(mesh, res.sym, R, C, tol_mm=mesh_tol_mm)
    res.mesh_p1_mm = np.asarray(report.pop("p1_mm"), dtype=np.float64)
    res.mesh_report = report
    # Judged by the geometry: the canonic pose must look like R (P1), and the mesh's own
    # symmetries must not change SARR (P2).
    res.holds["P1_mesh"] = res.holds_outside_gimbal["P1_mesh"] = report["p1_bad_poses"] == 0
    res.holds["P2_mesh"] = res.holds_outside_gimbal["P2_mesh"] = report["p2_violations"] == 0
    res.expected["P1_mesh"] = res.expected["P2_mesh"] = None


def _default_gimbal_deg(space: str, step: float | None) -> float:
    """Half the grid step, at least 1 deg (SO(3) default step 10, else 5)."""
    return max(1.0, 0.5 * (step or (10.0 if space.lower().startswith("so") else 5.0)))


def _harmonic_target(sym: SymLike) -> SymmetryClass | RotationGroup:
    """A class where ``sym`` names one (``"II"``, a kappa, ``"CUBE"``), else its group (``"T"``, ``"D6@..."``)."""
    if isinstance(sym, (SymmetryClass, RotationGroup)):
        return sym
    try:
        return resolve(sym)
    except SymmetryError:
        return resolve_group(sym)


def _subject_for(sym: SymLike, representation: str, frame_change: bool, n_continuous: int) -> tuple[SymmetryClass | RotationGroup, Subject, bool]:
    """The row's class or group, the :class:`Subject` measured and whether SARR's frame change applies."""
    if representation not in REPRESENTATIONS:
        raise InputError(f"unknown representation {representation!r}; expected one of {', '.join(REPRESENTATIONS)}")
    if not _per_kappa(representation):
        if frame_change:
            raise InputError("frame_change applies to SARR only (the harmonic embedding needs no frame change)")
        target = _harmonic_target(sym)
        return target, harmonic_subject(target, n_continuous=n_continuous), False
    cls = resolve(sym)
    changed = frame_change and sarr.frame_change_for(cls) is not None
    return cls, sarr_subject(cls, frame_change=changed, n_continuous=n_continuous), changed


def _per_kappa(representation: str) -> bool:
    """Whether the representation is one kappa class's (SARR; its rows are per class, with frame change and mesh mode)
    rather than any group's (harmonic: rows with one group share a measurement)."""
    return get_representation(representation).needs_kappa


def check(
    sym: SymLike,
    space: str = "T",
    step: float | None = None,
    n: int = 5000,
    seed: int = 0,
    mesh: Any = None,
    grid: RotationGrid | None = None,
    n_continuous: int = 12,
    h_deg: float = 1.0,
    gimbal_deg: float | None = None,
    max_worst: int = 10,
    mesh_tol_mm: float | None = None,
    frame_change: bool = False,
    representation: str = "sarr",
) -> CheckResult:
    """Measure P1-P4 and P6 of SARR (or the harmonic embedding) for a class or group on a rotation space.

    Args:
        sym: class name, kappa (``"1,1,inf"``, ``(1, 1, inf)``), :class:`SymmetryClass`, group
            spec (``"O"``, ``"D6@0.1,0.2,0.3"``; a bare ``"I"`` is T-LESS class I here) or
            :class:`~sarr_viz.groups.RotationGroup`.  SARR needs a kappa (SPEC §9).
        space: ``"T"``, ``"T1"``, ``"T2"``, ``"so3"`` (Euler grid) or ``"random"``.
        step: grid step in degrees (gamma step for T, default 5; SO(3) default 10).
        n, seed: size and seed of a ``"random"`` grid.
        mesh: a ``trimesh.Trimesh`` (or path): also measure from the geometry itself
            whether ``sym`` fits the mesh (see :func:`sarr_viz.geometry.detect.mesh_fit`),
            stored in ``result.mesh_report`` (SARR only).
        grid: use this grid instead of ``space``/``step`` (the result's space is its name).
        n_continuous: group elements sampled per coset of a continuous group for P2.
        h_deg: the small turn (degrees) of the P4 Lipschitz estimate.
        gimbal_deg: poses with ``|beta|`` this close to 90 deg count as gimbal (default:
            half the grid step, at least 1 deg; the locked poses' grid neighbours always do).
        max_worst: how many worst pairs/poses to list.
        mesh_tol_mm: tolerance for ``mesh`` mode (default: strict detection tolerance).
        frame_change: for kappa with a known frame change (CUB_XZ, CUB_YZ, SPEC §3) measure
            SARR in the frame that puts the 4-fold axis on z: ``SARR(R @ F.T)`` with the
            changed kappa, and ``canonicalize(R, frame_change=True)``.
        representation: ``"sarr"`` or ``"harmonic"`` (:func:`harmonic_subject`).

    Returns:
        :class:`CheckResult`.

    Raises:
        SymmetryError: for SARR and a group no kappa expresses (use ``representation="harmonic"``).
        InputError: ``mesh`` or ``frame_change`` with the harmonic embedding.
    """
    t0 = time.perf_counter()
    if mesh is not None and not _per_kappa(representation):
        raise InputError("mesh mode judges SARR's canonic poses; use representation 'sarr' with a mesh")
    target, subject, changed = _subject_for(sym, representation, frame_change, n_continuous)
    g_ = grid if grid is not None else make_grid(space, step=step, n=n, seed=seed)
    space_name = space if grid is None else g_.name
    res = measure(
        subject, g_, target, space_name, h_deg=h_deg,
        gimbal_deg=gimbal_deg if gimbal_deg is not None else _default_gimbal_deg(space, step), max_worst=max_worst,
    )
    res.frame_change = changed
    if mesh is not None:
        _add_mesh_report(res, mesh, mesh_tol_mm, changed)
    res.seconds = time.perf_counter() - t0
    return res


def random_frames(k: int = 3, seed: int = FRAME_SEED) -> list[str]:
    """``k`` fixed random frames as rotation vectors (radians, 2 decimals): ``["0.31,-1.2,0.5", ...]``."""
    rv = np.round(Rotation.random(k, random_state=seed).as_rotvec(), 2) + 0.0
    return [",".join(f"{v:g}" for v in r) for r in rv]


def named_groups(names: Sequence[str] = NAMED_GROUPS, frames: Sequence[str] | None = None) -> list[RotationGroup]:
    """Every group of ``names`` aligned and in each frame (default :func:`random_frames`): ``T``, ``T@0.31,-1.2,0.5``, ..."""
    fr = random_frames() if frames is None else list(frames)
    return [parse_group(name if f is None else f"{name}@{f}") for name in names for f in (None, *fr)]


def _shared(res: CheckResult, target: SymmetryClass | RotationGroup) -> CheckResult:
    """``res`` for another row with the same group and embedding on the same grid (measured once)."""
    return dataclasses.replace(
        res, sym=target, holds=dict(res.holds), holds_outside_gimbal=dict(res.holds_outside_gimbal),
        expected=dict(res.expected), shared_with=res.label, seconds=0.0,
    )


def _check_all_jobs(
    classes: Iterable[SymLike] | None, spaces: Sequence[str], representations: Sequence[str], groups: Iterable[SymLike] | None
) -> list[tuple[str, Any, str]]:
    """``(representation, class or group, space)``: every class on every space per representation, then the groups on SO(3)."""
    for rep in representations:
        if rep not in REPRESENTATIONS:
            raise InputError(f"unknown representation {rep!r}; expected one of {', '.join(REPRESENTATIONS)}")
    items = list(classes) if classes is not None else list(ALL_CLASSES.values())
    jobs = [(rep, c, s) for rep in representations for c in items for s in spaces]
    group_reps = [rep for rep in representations if not _per_kappa(rep)]
    if group_reps:
        so3 = [s for s in spaces if s.lower().startswith("so")]
        gs = named_groups() if groups is None else [resolve_group(g, prefer="group") for g in groups]
        jobs += [(rep, g, s) for rep in group_reps for g in gs for s in so3]
    return jobs


def check_all(
    classes: Iterable[SymLike] | None = None,
    spaces: Sequence[str] = DEFAULT_SPACES,
    step: float | None = 10,
    progress: bool = False,
    representations: Sequence[str] = REPRESENTATIONS,
    groups: Iterable[SymLike] | None = None,
    **kwargs: Any,
) -> list[CheckResult]:
    """:func:`check` for every shipped class (or ``classes``) on every space, per representation,
    and the harmonic embedding of the named groups on the SO(3) grid.

    Rows: SARR for every class and space; the harmonic embedding for every class and space;
    then the harmonic embedding for each of ``groups`` (default :func:`named_groups`: C2-C12,
    D2-D12, T, O, I, Cinf, Dinf, SO3, each aligned and in three fixed random frames) on each
    SO(3) space among ``spaces``.  ``step`` applies to the SO(3) grid (T keeps its own 5 deg
    gamma step).  Each space's grid (and its neighbour graph) is built once and shared; a
    harmonic row whose group and frame another row already measured on the same grid repeats
    that measurement (``shared_with``).  ``frame_change`` applies to the SARR rows.
    """
    jobs = _check_all_jobs(classes, spaces, representations, groups)
    it: Iterable = jobs
    if progress:
        from tqdm import tqdm

        it = tqdm(jobs, desc="check", unit="row")
    grids: dict[str, RotationGrid] = {}
    done: dict[tuple[str, str], CheckResult] = {}
    opts = {k: v for k, v in kwargs.items() if k not in ("n", "seed", "frame_change")}
    out = []
    for rep, target, s in it:
        st = step if s.lower().startswith("so") else None
        if s not in grids:
            grids[s] = make_grid(s, step=st, n=kwargs.get("n", 5000), seed=kwargs.get("seed", 0))
        per_kappa = _per_kappa(rep)
        if not per_kappa:
            target = _harmonic_target(target)
            key = ((target.group() if isinstance(target, SymmetryClass) else target).spec(), s)
            if key in done:
                out.append(_shared(done[key], target))
                continue
        fc = kwargs.get("frame_change", False) if per_kappa else False
        res = check(target, s, step=st, grid=grids[s], representation=rep, frame_change=fc, **opts)
        res.space = s
        if not per_kappa:
            done[key] = res
        out.append(res)
    return out


_MARK = {"holds": "yes", "fails (expected)": "no*", "FAILS": "NO!"}


def _fmt(v: float, nan: str = "-") -> str:
    return nan if math.isnan(v) else f"{v:.3g}"


def _table_row(r: CheckResult, with_mesh: bool) -> list[str]:
    kappa = r.kappa
    row = [
        r.representation,
        r.label + (" (frame change)" if r.frame_change else ""),
        format_kappa(kappa) if kappa is not None else "-",
        r.group.type_name,
        r.space,
        str(len(r.grid)),
        f"{r.p1.max_deg:.3g}",
        str(r.p2.violations),
        f"{r.p3.max_deg:.3g}",
        _fmt(r.p4.lipschitz_max, "const"),
        f"{r.p4.lipschitz_limit:.3g}",
        _fmt(r.p4.lipschitz_gimbal_max),
        _fmt(r.p6.margin, "n/a"),
    ]
    row += [_MARK[r.status(p)] for p in PROPERTIES]
    if with_mesh:
        row.append(("yes" if r.mesh_report["fits"] else "NO!") if r.mesh_report else "-")
    return row


def _table_notes(results: Sequence[CheckResult]) -> list[str]:
    by_reason: dict[str, list[str]] = {}
    for r in results:
        name = r.label if r.representation == REPRESENTATIONS[0] else f"{r.representation} {r.label}"  # SARR's rows unprefixed
        for p in PROPERTIES:
            if not r.holds[p] and r.expected.get(p):
                by_reason.setdefault(str(r.expected[p]), []).append(f"{name} {r.space} {p}")
    notes = [f"* {reason}: {', '.join(where)}" for reason, where in by_reason.items()]
    ties = [f"{r.representation} {r.label} {r.space}" for r in results if not r.holds["P3"] and not r.expected.get("P3")
            and r.p3.same_class == int((r.p3.deg > P3_TOL_DEG).sum())]
    if ties:
        notes.append(
            "! P3 (unexpected) where C(C(R)) is, at every failing pose, another member of C(R)'s own class (d_G = 0): the "
            f"canonic pose is not unique there (two members equally near the identity), not a wrong decoding: {', '.join(ties)}"
        )
    for r in results:
        if r.mesh_report is not None:
            m = r.mesh_report
            notes.append(
                f"mesh: kappa of the mesh {','.join(str(k) for k in m['kappa_mesh'])}; canonic poses up to {m['p1_max_mm']:.3g} mm "
                f"off (tolerance {m['tolerance_mm']:.3g} mm); {m['p2_violations']} SARR changes under the mesh's symmetries"
                + (f": {m['why']}" if m["why"] else ": the kappa fits the mesh")
            )
    return notes


def format_table(results: Sequence[CheckResult]) -> str:
    """The human-readable "where it holds" table: one row per representation, class or group, and space."""
    head = ["repr", "class / group", "kappa", "G", "space", "poses", "P1 max deg", "P2 viol.", "P3 max deg", "P4 L max", "L lim", "gimbal L", "P6 margin"]
    head += list(PROPERTIES)
    with_mesh = any(r.mesh_report is not None for r in results)
    if with_mesh:
        head += ["mesh fits"]
    rows = [_table_row(r, with_mesh) for r in results]
    widths = [max(len(h), *(len(row[i]) for row in rows)) if rows else len(h) for i, h in enumerate(head)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(head, widths)).rstrip(), "  ".join("-" * w for w in widths)]
    lines += ["  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in rows]
    notes = _table_notes(results)
    lines.append("")
    lines.append("yes = holds on every pose; no* = fails where expected (reason below); NO! = fails unexpectedly")
    lines += notes
    return "\n".join(lines)


def violation_masks(result: CheckResult) -> tuple[np.ndarray, np.ndarray]:
    """Which poses of a :func:`check` violate P2 and P4: ``(p2, p4)``, both ``(N,)`` bool.

    Args:
        result: a :class:`CheckResult` (per-pose arrays follow ``result.grid.euler``).

    Returns:
        ``p2``: the poses whose SARR differs from that of a visually identical pose
        (``result.p2.bad``).  ``p4``: the poses where the jump test finds a discontinuity
        or the local Lipschitz estimate is infinite or above ``result.p4.lipschitz_limit``;
        poses at gimbal lock (``result.gimbal``, where every Euler-based representation
        is discontinuous) are left out of ``p4`` and counted apart by the caller.
    """
    p2 = np.asarray(result.p2.bad, dtype=bool)
    jump = np.asarray(result.p4.jump, dtype=bool)
    lip = np.asarray(result.p4.lipschitz, dtype=np.float64)
    p4 = _p4_bad(jump, lip, result.p4.lipschitz_limit) & ~np.asarray(result.gimbal, dtype=bool)
    return p2, p4
