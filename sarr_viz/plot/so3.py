"""``sarr-viz plot so3`` and ``plot sphere``: rotations on the Mollweide projection of the sphere.

The picture of Implicit-PDF (Murphy et al. 2021): a rotation is drawn at the direction one
model axis points to in the camera frame, and coloured by the in-plane angle about it on a
cyclic hue (:mod:`sarr_viz.plot.orbit` gives the exact definitions).

* :func:`so3_figure` with poses: each pose's whole orbit ``{R @ g : g in G}`` (the poses
  that look identical), one panel per symmetry.  A short spoke from each point shows the
  in-plane angle geometrically (it points to where the model's reference axis points), so
  copies that share a direction stay visible.  Continuous symmetries draw closed curves.
* :func:`so3_figure` with BOP CSVs: ground truth as rings (hue = in-plane angle) and the
  matched predictions as dots coloured by their error ``d_G``, one panel per class or object.
* :func:`sphere_figure`: one representation component over all directions at a fixed
  in-plane angle (:mod:`sarr_viz.plot.sphere`), with the symmetry boundaries.

Computations live in the data modules; this one only draws (matplotlib, Agg, deterministic
through :func:`sarr_viz.plot.common.save_figure`).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Literal, Sequence

import numpy as np

from ..colors import DEFAULT_CMAP, HUE_CMAP, angle_to_rgba, get_cmap
from ..errors import InputError
from ..orbits import direction_inplane, spoke_ends
from ..symmetry import SymLike
from ..track import FLIP_RAW_DEG, MAX_LINK_MM, TrackPath, track_path
from .common import DEFAULT_DPI, check_dpi, check_output, new_figure, parse_size, plot_style, read_table, save_figure
from .grid import BOUNDARY_RGB
from .orbit import (
    DEFAULT_POSES_DEG,
    AxisChoice,
    InstancePanel,
    PoseOrbit,
    Symmetry,
    instance_panels,
    lonlat,
    map_polyline,
    parse_pose,
    pose_orbit,
    shown_axis,
    symmetry,
)
from .representation import pick_component, value_range
from .sphere import SphereMap, default_inplane, sphere_map

__all__ = ["HUE_CMAP", "so3_figure", "plot_so3", "track_figure", "plot_track", "sphere_figure", "plot_sphere", "hue_colors", "orbit_panel_artists", "shared_direction"]

ERROR_CMAP = "viridis"
_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")
_MAX_PANELS = 36
_CURVE_MARKS = 12  # sample markers (with spokes) along each closed curve of a continuous orbit


# --------------------------------------------------------------------------------------
# Shared pieces: colours, the map axes, the hue wheel


def hue_colors(psi: np.ndarray, cmap: str = HUE_CMAP) -> np.ndarray:
    """``(..., 4)`` RGBA of in-plane angles ``psi`` (radians) on a cyclic colormap (0 and 2 pi alike):
    :func:`sarr_viz.colors.angle_to_rgba`, the explorer's hue too."""
    return angle_to_rgba(psi, cmap)


def _check_cyclic(cmap: str) -> None:
    c = get_cmap(cmap)
    if np.abs(np.asarray(c(0.0)) - np.asarray(c(1.0))).max() > 0.12:
        raise InputError(f"colormap {cmap!r} is not cyclic (its ends differ); the in-plane angle needs one such as hsv, twilight or twilight_shifted")


def _style_map(ax: Any) -> None:
    ax.grid(True, color="0.78", lw=0.45)
    ax.set_xticks(np.radians([-120.0, -60.0, 0.0, 60.0, 120.0]), ["-120°", "-60°", "0°", "60°", "120°"], fontsize=6.5, color="0.35")
    ax.set_yticks(np.radians([-60.0, -30.0, 0.0, 30.0, 60.0]), ["-60°", "-30°", "0°", "30°", "60°"], fontsize=6.5, color="0.35")
    ax.set_facecolor("#fbfbfb")


def _hue_wheel(ax: Any, cmap: str) -> None:
    """A colour wheel for the in-plane angle: 0 at the top, counter-clockwise (as on the map)."""
    theta = np.linspace(0.0, 2.0 * math.pi, 361)
    r = np.array([0.55, 1.0])
    T, Rr = np.meshgrid(theta, r)
    ax.pcolormesh(T, Rr, (0.5 * (theta[1:] + theta[:-1]))[None, :] / (2 * math.pi), cmap=get_cmap(cmap), vmin=0.0, vmax=1.0, shading="flat")
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(1)
    ax.set_ylim(0.0, 1.0)
    ax.set_yticks([])
    ax.set_xticks(np.radians([0.0, 90.0, 180.0, 270.0]), ["0°", "90°", "180°", "270°"], fontsize=7)
    ax.grid(False)
    ax.spines["polar"].set_visible(False)
    ax.set_title("in-plane angle ψ", fontsize=8, pad=4)


def _segments(lon: np.ndarray, lat: np.ndarray, src: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Consecutive point pairs of a nan-broken path: ``(S, 2, 2)`` segments and each one's source sample."""
    pts = np.stack([lon, lat], axis=-1)
    ok = np.isfinite(lon[:-1]) & np.isfinite(lon[1:])
    segs = np.stack([pts[:-1], pts[1:]], axis=1)[ok]
    return segs, src[:-1][ok]


def _line_collection(segs: Sequence[np.ndarray], colors: Sequence[np.ndarray], lw: float, zorder: float, gid: str) -> Any:
    from matplotlib.collections import LineCollection

    s = np.concatenate(segs) if segs else np.zeros((0, 2, 2))
    c = np.concatenate(colors) if colors else np.zeros((0, 4))
    lc = LineCollection(list(s), colors=c, linewidths=lw, zorder=zorder, capstyle="round")
    lc.set_gid(gid)
    return lc


# --------------------------------------------------------------------------------------
# The orbit panel


def _spokes(orbit: PoseOrbit, idx: np.ndarray, hue: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Map segments of the spokes of the samples ``idx``, coloured by their hue."""
    segs, cols = [], []
    for k in idx.tolist():
        d, e = orbit.directions[k], orbit.spokes[k]
        s, _ = _segments(*map_polyline(np.stack([d, 0.5 * (d + e), e])))
        segs.append(s)
        cols.append(np.repeat(hue[k][None], len(s), axis=0))
    return segs, cols


def shared_direction(d: np.ndarray, tol: float = 1e-6) -> np.ndarray:
    """``(m,)`` whether another of the ``(m, 3)`` directions is the same (within ``tol``)."""
    close = np.linalg.norm(d[:, None, :] - d[None, :, :], axis=-1) < tol
    return close.sum(axis=1) > 1


def _curves(orbit: PoseOrbit, hue: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Each closed curve of a continuous orbit (and the ring of spoke tips where the curve is one point)."""
    segs, cols = [], []
    per = len(orbit.directions) // orbit.loops
    for loop in range(orbit.loops):
        block = np.arange(loop * per, (loop + 1) * per)
        path = orbit.directions[block]
        if np.linalg.norm(path - path[0], axis=-1).max() < 1e-6:
            path = orbit.spokes[block]  # all copies share one direction: draw the ring of in-plane angles
        s, src = _segments(*map_polyline(path, closed=True))
        segs.append(s)
        cols.append(hue[block[src]])
    return segs, cols


def orbit_panel_artists(ax: Any, orbit: PoseOrbit, marker: str, hue_cmap: str, gid: str) -> None:
    """Draw one pose's orbit into a Mollweide ``ax``: markers (gid ``GID``), spokes (``GID-spokes``), curves (``GID-curves``)."""
    hue = hue_colors(orbit.inplane, hue_cmap)
    lon, lat = lonlat(orbit.directions)
    if orbit.dense:
        sc = ax.scatter(lon, lat, s=4, c=hue, marker=".", linewidths=0, zorder=3)
        sc.set_gid(gid)
        return
    if orbit.loops:
        segs, cols = _curves(orbit, hue)
        ax.add_collection(_line_collection(segs, cols, 2.2, 3, f"{gid}-curves"), autolim=False)
        per = len(orbit.directions) // orbit.loops
        idx = np.concatenate([np.arange(lo * per, (lo + 1) * per, max(1, per // _CURVE_MARKS)) for lo in range(orbit.loops)])
        face = np.ones((len(idx), 4))
    else:
        idx = np.arange(len(orbit.directions))
        face = np.where(shared_direction(orbit.directions)[:, None], 1.0, hue)
    segs, cols = _spokes(orbit, idx, hue)
    ax.add_collection(_line_collection(segs, cols, 1.6, 4, f"{gid}-spokes"), autolim=False)
    sc = ax.scatter(lon[idx], lat[idx], s=34 if not orbit.loops else 16, c=face, marker=marker, edgecolors="black", linewidths=0.6, zorder=5)
    sc.set_gid(gid)


def _orbit_title(sym: Symmetry, axis_label: str, axis: str) -> str:
    g = sym.group
    if g.is_so3:
        what = "every pose looks the same (random samples)"
    elif g.is_finite:
        what = f"each pose's orbit: {int(g.order)} identical-looking poses"
    else:
        what = "each pose's orbit: closed curves (a continuous symmetry)"
    shown = f"{axis_label} (main axis)" if axis == "main" else axis_label
    return f"{sym.title}\n{what}; shown axis {shown}"


def _pose_legend(fig: Any, poses: Sequence[tuple[str, np.ndarray]], ref: str) -> None:
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], ls="", marker=_MARKERS[i % len(_MARKERS)], mfc="0.75", mec="black", ms=6) for i in range(len(poses))]
    labels = [label for label, _ in poses]
    handles.append(Line2D([], [], color="0.3", lw=1.6))
    labels.append(f"spoke: towards the model's {ref} axis (hue = ψ)")
    handles.append(Line2D([], [], ls="", marker="o", mfc="white", mec="black", ms=6))
    labels.append("white: several copies share the direction, one spoke each")
    fig.legend(handles, labels, loc="outside lower center", ncols=min(4, len(handles)), frameon=False)


def _panel_grid(fig: Any, n: int, ncols: int, side: float, projection: str = "mollweide") -> tuple[list[Any], Any]:
    """``n`` map axes in a grid with a narrow legend column on the right; returns the axes and the column's gridspec."""
    nrows = math.ceil(n / ncols)
    gs = fig.add_gridspec(nrows, ncols + 1, width_ratios=[1.0] * ncols + [side])
    axes = [fig.add_subplot(gs[k // ncols, k % ncols], projection=projection) for k in range(n)]
    return axes, gs[:, ncols].subgridspec(2, 1, height_ratios=[1.0, 1.4])


def _orbit_figure(syms: Sequence[Symmetry], poses: Sequence[tuple[str, np.ndarray]], axis: AxisChoice | str, hue_cmap: str, n_continuous: int, size: Any, dpi: float) -> Any:
    n = len(syms)
    ncols = 1 if n == 1 else 2
    nrows = math.ceil(n / ncols)
    fig = new_figure(parse_size(size, dpi, (5.4 * ncols + 1.5, 3.2 * nrows + 1.3)), dpi)
    axes, side = _panel_grid(fig, n, ncols, 0.26)
    refs = []
    for k, (ax, sym) in enumerate(zip(axes, syms)):
        _style_map(ax)
        _, b, label = shown_axis(sym.group, axis)
        refs.append("xyz"[int(np.argmax(np.abs(b)))] if np.abs(b).max() > 1 - 1e-9 else "reference")
        for i, (plabel, R) in enumerate(poses):
            orbit = pose_orbit(R, sym.group, axis, n_continuous, plabel)
            orbit_panel_artists(ax, orbit, _MARKERS[i % len(_MARKERS)], hue_cmap, f"orbit-{k}-{i}")
        ax.set_title(_orbit_title(sym, label, str(axis)), fontsize=8.5)
    _hue_wheel(fig.add_subplot(side[0], projection="polar"), hue_cmap)
    fig.suptitle(
        "Orbits {R g : g ∈ G} on the sphere (Mollweide projection): the poses that look identical\nposition = direction R·a of the "
        "shown model axis a in the camera frame (latitude +90° = along the viewing direction), hue = in-plane angle ψ about it", fontsize=9,
    )
    _pose_legend(fig, poses, refs[0] if len(set(refs)) == 1 else "reference")
    return fig


# --------------------------------------------------------------------------------------
# Ground truth and predictions


def _instances_panel(ax: Any, panel: InstancePanel, hue_cmap: str, err_cmap: Any, norm: Any) -> None:
    lon, lat = lonlat(panel.gt_directions)
    rings = ax.scatter(lon, lat, s=16, facecolors="none", edgecolors=hue_colors(panel.gt_inplane, hue_cmap), linewidths=0.7, zorder=3)
    rings.set_gid("gt")
    ok = np.isfinite(panel.error_deg)
    if ok.any():
        plon, plat = lonlat(panel.pred_directions[ok])
        order = np.argsort(panel.error_deg[ok], kind="stable")  # the largest errors on top
        dots = ax.scatter(plon[order], plat[order], s=4, c=err_cmap(norm(panel.error_deg[ok][order])), linewidths=0, zorder=4)
        dots.set_gid("pred")
    med = f", median $d_G$ {np.median(panel.error_deg[ok]):.1f}°" if ok.any() else ""
    miss = f", {panel.n_missing} without a prediction" if panel.n_missing and ok.any() else ""
    ax.set_title(f"{panel.title}\n{len(panel.rows)} instances{med}{miss}", fontsize=8)


def _instances_figure(panels: Sequence[InstancePanel], axis: str, hue_cmap: str, max_error: float, size: Any, dpi: float, title: str) -> Any:
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    n = len(panels)
    ncols = min(3, n)
    nrows = math.ceil(n / ncols)
    fig = new_figure(parse_size(size, dpi, (4.2 * ncols + 1.6, 2.5 * nrows + 1.2)), dpi)
    axes, side = _panel_grid(fig, n, ncols, 0.3)
    err_cmap, norm = get_cmap(ERROR_CMAP), Normalize(0.0, max_error)
    for ax, panel in zip(axes, panels):
        _style_map(ax)
        _instances_panel(ax, panel, hue_cmap, err_cmap, norm)
    _hue_wheel(fig.add_subplot(side[0], projection="polar"), hue_cmap)
    cax = fig.add_subplot(side[1])
    cb = fig.colorbar(ScalarMappable(norm=norm, cmap=err_cmap), cax=cax, extend="max")
    cb.set_label("prediction error $d_G$ (deg)", fontsize=8)
    shown = "each class's main axis" if axis == "main" else f"the model's {axis} axis"
    fig.suptitle(
        f"{title}\nrings: ground truth (hue = in-plane angle ψ), dots: predictions (colour = $d_G$); position = direction of {shown} "
        "in the camera frame", fontsize=9,
    )
    return fig


# --------------------------------------------------------------------------------------
# A track over the frames of a scene (sarr-viz track)


def _track_panel(ax: Any, path: TrackPath, R: np.ndarray, which: str, axis: AxisChoice | str, hue_cmap: str) -> None:
    """One object's tracks on the map: a path per track (in frame order, broken at the seam),
    points coloured by the in-plane angle with spokes, flips ringed in red (gids ``track-WHICH-*``)."""
    from matplotlib.colors import to_rgba

    a, b, label = shown_axis(path.group, axis)
    d, psi = direction_inplane(R, a, b)
    hue = hue_colors(psi, hue_cmap)
    segs, cols = [], []
    for k in range(path.n_tracks):
        mine = np.flatnonzero(path.track == k)
        s, _ = _segments(*map_polyline(d[mine]))
        segs.append(s)
        cols.append(np.repeat(np.array([to_rgba(f"C{k % 10}", 0.8)]), len(s), axis=0))
    ax.add_collection(_line_collection(segs, cols, 1.3, 3, f"track-{which}-path"), autolim=False)
    tips = spoke_ends(R, b, a)
    spokes = [_segments(*map_polyline(np.stack([d[i], 0.5 * (d[i] + tips[i]), tips[i]])))[0] for i in range(len(d))]
    ax.add_collection(_line_collection(spokes, [np.repeat(hue[i][None], len(sp), 0) for i, sp in enumerate(spokes)], 1.4, 4, f"track-{which}-spokes"), autolim=False)
    lon, lat = lonlat(d)
    sc = ax.scatter(lon, lat, s=18, c=hue, edgecolors="black", linewidths=0.4, zorder=5)
    sc.set_gid(f"track-{which}-points")
    if which == "raw" and path.flips.any():
        fl = ax.scatter(lon[path.flips], lat[path.flips], s=60, facecolors="none", edgecolors="red", linewidths=1.0, zorder=6)
        fl.set_gid("track-flips")
    n_flip = int((path.flips if which == "raw" else path.tracked_flips).sum())
    ax.set_title(f"{which}: {n_flip} flip{'' if n_flip == 1 else 's'} (red rings); shown axis {label}", fontsize=8.5)


def _change_panel(ax: Any, path: TrackPath) -> None:
    """The angle to the previous pose of the track over the frames: raw (grey) and tracked (colour)."""
    for k in range(path.n_tracks):
        mine = np.flatnonzero((path.track == k) & (path.prev >= 0))
        raw = ax.plot(path.im_id[mine], path.raw_change_deg[mine], ls="", marker="x", ms=4, color="0.45", zorder=3)[0]
        raw.set_gid(f"change-raw-{k}")
        tr = ax.plot(path.im_id[mine], path.tracked_change_deg[mine], marker="o", ms=3, lw=1.0, color=f"C{k % 10}", zorder=4)[0]
        tr.set_gid(f"change-tracked-{k}")
    ax.axhline(FLIP_RAW_DEG, color="red", lw=0.8, ls="--", zorder=2)
    ax.set_ylim(0.0, 180.0)
    ax.set_yticks([0, 45, 90, 135, 180])
    ax.set_xlabel("im_id", fontsize=8)
    ax.set_ylabel("change from the track's previous pose (deg)", fontsize=7.5)
    ax.tick_params(labelsize=7)
    ax.grid(True, color="0.85", lw=0.5)
    ax.set_title("×: raw change, lines: tracked (= d_G of the raw pair); dashed: the flip threshold", fontsize=8)


def _track_figure(path: TrackPath, source: str, axis: AxisChoice | str, hue_cmap: str, size: Any, dpi: float) -> Any:
    fig = new_figure(parse_size(size, dpi, (12.5, 7.6)), dpi)
    gs = fig.add_gridspec(2, 3, width_ratios=[1.0, 1.0, 0.26], height_ratios=[1.0, 0.62])
    for col, (which, R) in enumerate((("raw", path.raw), ("tracked", path.tracked))):
        ax = fig.add_subplot(gs[0, col], projection="mollweide")
        _style_map(ax)
        _track_panel(ax, path, R, which, axis, hue_cmap)
    _hue_wheel(fig.add_subplot(gs[0, 2], projection="polar"), hue_cmap)
    _change_panel(fig.add_subplot(gs[1, :2]), path)
    fig.suptitle(
        f"{source}: scene {path.scene_id}, obj {path.obj_id} ({path.class_name}), {len(path.im_id)} predictions in "
        f"{path.n_tracks} track{'' if path.n_tracks == 1 else 's'}\nraw (left) and tracked by sarr-viz track (right): the same "
        "poses up to symmetry; position = direction of the shown model axis, hue and spoke = in-plane angle ψ", fontsize=9,
    )
    return fig


def track_figure(
    pred: str | os.PathLike,
    class_map: Any,
    scene_id: int,
    obj_id: int,
    axis: AxisChoice | str = "main",
    hue_cmap: str = HUE_CMAP,
    size: str | tuple[float, float] | None = None,
    dpi: float = DEFAULT_DPI,
    max_distance: float | None = None,
) -> Any:
    """One object's predictions over the frames of one scene, raw and tracked (:func:`sarr_viz.track.track_path`).

    Args:
        pred: BOP results CSV of predictions.
        class_map: obj_id -> class (:class:`~sarr_viz.mapping.ClassMap`).
        scene_id, obj_id: what to show.
        axis: the shown model axis (``"x"``, ``"y"``, ``"z"``, ``"main"``); a non-main axis
            shows a flip about the main axis as a jump of the point.
        hue_cmap, size, dpi: as :func:`so3_figure`.
        max_distance: the linking threshold in mm (default :data:`sarr_viz.track.MAX_LINK_MM`).

    Returns:
        ``matplotlib.figure.Figure``.
    """
    dpi = check_dpi(dpi)
    _check_cyclic(hue_cmap)
    table = read_table(pred)
    path = track_path(table, class_map, scene_id, obj_id, MAX_LINK_MM if max_distance is None else max_distance)
    shown_axis(path.group, axis)
    with plot_style():
        return _track_figure(path, Path(pred).name, axis, hue_cmap, size, dpi)


def plot_track(out: str | os.PathLike, **kwargs: Any) -> Path:
    """Build :func:`track_figure` (same keyword arguments) and save it; the path is checked first."""
    check_output(out)
    return save_figure(track_figure(**kwargs), out)


# --------------------------------------------------------------------------------------
# Entry points


def _poses(poses: Sequence[str | Sequence[float] | np.ndarray] | None) -> list[tuple[str, np.ndarray]]:
    out = []
    for i, p in enumerate(poses if poses else DEFAULT_POSES_DEG):
        if isinstance(p, np.ndarray) and p.shape == (3, 3):
            out.append((f"pose {i + 1}", p))
            continue
        R = parse_pose(p)
        vals = [float(v) for v in (p.replace(" ", "").split(",") if isinstance(p, str) else p)]
        out.append((f"pose {i + 1}: Euler ({', '.join(f'{v:g}' for v in vals)})°", R))
    return out


def so3_figure(
    symmetries: Sequence[SymLike] | None = None,
    poses: Sequence[str | Sequence[float] | np.ndarray] | None = None,
    axis: AxisChoice | str = "main",
    gt: str | os.PathLike | None = None,
    pred: str | os.PathLike | None = None,
    class_map: Any = None,
    by: Literal["class", "object"] = "class",
    obj_ids: Sequence[int] | None = None,
    max_error: float = 45.0,
    hue_cmap: str = HUE_CMAP,
    n_continuous: int = 360,
    size: str | tuple[float, float] | None = None,
    dpi: float = DEFAULT_DPI,
) -> Any:
    """Build the orbit figure (poses) or the ground truth / prediction figure (``gt`` given).

    Args:
        symmetries: one panel each: classes, kappas or group specs (``"II"``, ``"CUBE"``,
            ``"1,1,6"``, ``"O"``, ``"D6"``, ``"group:I"``; a bare ``I`` is T-LESS class I, write
            ``group:I`` for the icosahedral group) or :class:`~sarr_viz.groups.RotationGroup` objects.
            Default (and no ``class_map``): T-LESS II.
        poses: Euler angles in degrees (``"30,0,45"`` or three numbers) or ``(3, 3)`` matrices;
            default :data:`~sarr_viz.plot.orbit.DEFAULT_POSES_DEG`.
        axis: the shown model axis: ``"x"``, ``"y"``, ``"z"`` or ``"main"`` (each group's main axis).
        gt, pred: BOP results CSVs: draw these instead of orbits (``pred`` optional).
        class_map: obj_id -> class (a :class:`~sarr_viz.mapping.ClassMap`) for ``gt``/``pred``;
            else one symmetry (``symmetries`` or ``groups``) for every object.
        by: with CSVs, one panel per ``"class"`` or ``"object"``.
        obj_ids: with CSVs, only these objects.
        max_error: with CSVs, the top of the error colour scale (degrees).
        hue_cmap: a cyclic colormap for the in-plane angle.
        n_continuous: samples per closed curve of a continuous symmetry.
        size, dpi: figure size (``"12x5"`` inches or ``"1800x750px"``) and resolution.

    Returns:
        ``matplotlib.figure.Figure``.

    Raises:
        InputError / SymmetryError: a bad symmetry, pose, axis, file or colormap (one line).
    """
    dpi = check_dpi(dpi)
    _check_cyclic(hue_cmap)
    syms = [symmetry(s) for s in symmetries or []]
    if gt is None:
        if pred is not None or class_map is not None or obj_ids:
            raise InputError("--pred, --dataset/--classes and --obj need ground truth: give --gt GT.csv")
        if len(syms) > _MAX_PANELS:
            raise InputError(f"at most {_MAX_PANELS} symmetries in one figure, got {len(syms)}")
        pose_list = _poses(poses)
        shown_axis(syms[0].group if syms else symmetry("II").group, axis)  # a bad axis fails before drawing
        with plot_style():
            return _orbit_figure(syms or [symmetry("II")], pose_list, axis, hue_cmap, n_continuous, size, dpi)
    if poses:
        raise InputError("give either --pose (orbits) or --gt (ground truth and predictions), not both")
    if len(syms) > 1 or (syms and class_map is not None):
        raise InputError("with --gt give the objects' symmetry once: a class map (--dataset/--classes) or one --class/--kappa/--group")
    if not (math.isfinite(max_error) and 0 < max_error <= 180):
        raise InputError(f"--max-error must lie in (0, 180] degrees, got {max_error}")
    panels = instance_panels(gt, pred, class_map, syms[0] if syms else None, by, axis, obj_ids)
    if len(panels) > _MAX_PANELS:
        raise InputError(f"{len(panels)} panels is too many for one figure (at most {_MAX_PANELS}); choose objects with --obj or use --panels class")
    title = Path(gt).name if pred is None else f"{Path(pred).name} against {Path(gt).name} (SiSo pairing, as sarr-viz eval)"
    with plot_style():
        return _instances_figure(panels, str(axis), hue_cmap, max_error, size, dpi, title)


def plot_so3(out: str | os.PathLike, **kwargs: Any) -> Path:
    """Build :func:`so3_figure` (same keyword arguments) and save it (png, pdf, svg); the path is checked first."""
    check_output(out)
    return save_figure(so3_figure(**kwargs), out)


# --------------------------------------------------------------------------------------
# The component map


def _map_panel(ax: Any, m: SphereMap, idx: int, cmap: str, vrange: tuple[float, float]) -> None:
    from matplotlib.collections import LineCollection

    _style_map(ax)
    mesh = ax.pcolormesh(m.lon_edges, m.lat_edges, m.values[..., idx], cmap=get_cmap(cmap), vmin=vrange[0], vmax=vrange[1], shading="flat", rasterized=True, zorder=1)
    mesh.set_gid("component")
    if len(m.boundaries):  # orange on a thin dark line, visible on any colormap
        ax.add_collection(LineCollection(list(m.boundaries), colors=["0.1"], linewidths=2.2, zorder=3), autolim=False)
        lc = LineCollection(list(m.boundaries), colors=[BOUNDARY_RGB], linewidths=1.2, zorder=3.1)
        lc.set_gid("boundaries")
        ax.add_collection(lc, autolim=False)
    if len(m.gimbal):
        ax.scatter(m.gimbal[:, 0], m.gimbal[:, 1], s=40, marker="X", c="white", edgecolors="black", linewidths=0.8, zorder=4)


def _symmetric_note(maps: Sequence[SphereMap], group: Any, axis: AxisChoice | str, idx: int, rep_title: str) -> str:
    """What two panels that are symmetric copies show: their largest difference."""
    a, _, _ = shown_axis(group, axis)
    n = group.fold_about(a.tolist())
    period = 360.0 / n if math.isfinite(n) and n > 1 else None
    pairs = []
    for i in range(len(maps)):
        for j in range(i + 1, len(maps)):
            diff = (maps[j].inplane_deg - maps[i].inplane_deg) % 360.0
            if period is not None and min(diff % period, period - diff % period) < 1e-9:
                pairs.append((maps[i].inplane_deg, maps[j].inplane_deg, float(np.abs(maps[i].values[..., idx] - maps[j].values[..., idx]).max())))
    if not pairs:
        return ""
    text = "; ".join(f"ψ = {p:g}° and {q:g}° are symmetric copies, largest difference {dv:.1g}" for p, q, dv in pairs[:2])
    return text + (f": {rep_title} is unique" if all(dv < 1e-6 for _, _, dv in pairs) else "")


def _map_legend(fig: Any, maps: Sequence[SphereMap]) -> None:
    from matplotlib.lines import Line2D

    handles, labels = [], []
    if any(len(m.boundaries) for m in maps):
        handles.append(Line2D([], [], color=BOUNDARY_RGB, lw=1.6))
        labels.append("symmetry boundary: the canonic Euler angles jump")
    elif maps[0].representation.canonic_angles is None:
        handles.append(Line2D([], [], color="none"))
        labels.append(f"{maps[0].representation.title} has no symmetry boundary")
    if any(len(m.gimbal) for m in maps):
        handles.append(Line2D([], [], ls="", marker="X", mfc="white", mec="black", ms=7))
        labels.append("gimbal lock (β = ±90°): Euler-based representations jump")
    if handles:
        fig.legend(handles, labels, loc="outside lower center", ncols=len(handles), frameon=False)


def sphere_figure(
    sym: SymLike | None = None,
    group: str | None = None,
    repr_name: str = "sarr",
    component: str | None = None,
    inplane: Sequence[float] | str | None = None,
    axis: AxisChoice | str = "main",
    step: float = 1.5,
    cmap: str = DEFAULT_CMAP,
    size: str | tuple[float, float] | None = None,
    dpi: float = DEFAULT_DPI,
) -> Any:
    """One representation component over all viewing directions, one panel per in-plane angle.

    Args:
        sym: a class, kappa or group spec (default T-LESS II); or ``group``: a group spec.
        repr_name: a registered representation (:func:`sarr_viz.plot.sphere.representation_names`).
        component: the component (default the representation's, e.g. the sine of the symmetry axis for SARR).
        inplane: in-plane angles in degrees (``"0,90"`` or numbers); default 0 and ``360/n``
            for an n-fold shown axis, whose maps a unique representation draws alike.
        axis: the shown model axis.
        step: cell size in degrees.
        cmap: colormap of the component (:data:`sarr_viz.colors.COLORMAPS`).
        size, dpi: figure size and resolution.

    Raises:
        InputError / SymmetryError: bad values, or a symmetry the representation cannot express.
    """
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    dpi = check_dpi(dpi)
    get_cmap(cmap)
    if sym is not None and group is not None:
        raise InputError("give one of a class (--class), a kappa (--kappa) or a group (--group)")
    s = symmetry(group, prefer="group") if group is not None else symmetry(sym if sym is not None else "II")
    angles = _angles(inplane) if inplane is not None else list(default_inplane(s.group, axis))
    maps = [sphere_map(s.group, repr_name, psi, axis, step) for psi in angles]
    rep = maps[0].representation
    comp = pick_component(rep, np.stack([m.values for m in maps]), component)
    idx = rep.index(comp)
    vrange = value_range(rep, np.stack([m.values[..., idx] for m in maps]))
    n = len(maps)
    ncols = min(2, n)
    with plot_style():
        fig = new_figure(parse_size(size, dpi, (5.0 * ncols + 1.2, 2.9 * math.ceil(n / ncols) + 1.3)), dpi)
        axes = [fig.add_subplot(math.ceil(n / ncols), ncols, k + 1, projection="mollweide") for k in range(n)]
        for ax, m in zip(axes, maps):
            _map_panel(ax, m, idx, cmap, vrange)
            ax.set_title(f"in-plane angle ψ = {m.inplane_deg:g}°", fontsize=8.5)
        cb = fig.colorbar(ScalarMappable(norm=Normalize(*vrange), cmap=get_cmap(cmap)), ax=axes, shrink=0.85, aspect=22, pad=0.02)
        cb.set_label(rep.label(comp))
        note = _symmetric_note(maps, s.group, axis, idx, rep.title)
        fig.suptitle(
            f"{rep.title} component {rep.label(comp)} of {s.title} over the directions of the model's {maps[0].axis_label} axis "
            "(camera frame), at fixed in-plane angles" + (f"\n{note}" if note else ""), fontsize=9,
        )
        _map_legend(fig, maps)
    return fig


def _angles(inplane: Sequence[float] | str) -> list[float]:
    try:
        vals = [float(v) for v in inplane.replace(" ", "").split(",") if v] if isinstance(inplane, str) else [float(v) for v in inplane]
    except ValueError:
        vals = []
    if not vals or len(vals) > 6 or not all(math.isfinite(v) for v in vals):
        raise InputError(f"invalid in-plane angles {inplane!r}: write one to six angles in degrees, e.g. 0,90")
    return vals


def plot_sphere(out: str | os.PathLike, **kwargs: Any) -> Path:
    """Build :func:`sphere_figure` (same keyword arguments) and save it (png, pdf, svg); the path is checked first."""
    check_output(out)
    return save_figure(sphere_figure(**kwargs), out)
