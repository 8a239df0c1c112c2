"""``sarr-viz plot overlay``: rendered instances in the style of the paper's Fig. 6.

For each selected ground-truth instance the object is rendered offscreen (through the
project's one renderer, :func:`sarr_viz.render.get_renderer`) at its ground-truth rotation
(green), at its canonic ground-truth rotation (orange; needs the object's symmetry class)
and at the matched prediction (blue), plus ground truth and prediction blended in one
image; the block's title gives the object, the image and the errors ``e`` and ``d_G``.
Only the rotation is shown: every object is centred in its tile at a distance where it
fills the tile in any pose.  Matching is :func:`sarr_viz.evaluate.evaluate`'s (SiSo/ViVo).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Sequence

import numpy as np

from ..colors import CANONIC_COLOR, GT_COLOR, PRED_COLOR
from ..errors import InputError
from ..evaluate import TASK_TITLES, evaluate
from ..geometry import glyph_mesh, load_asset, load_mesh
from ..render import fit_distance, get_renderer
from ..sarr import canonicalize
from .common import DEFAULT_DPI, check_dpi, check_output, new_figure, parse_size, plot_style, read_table, save_figure

__all__ = ["OverlayInstance", "select_instances", "overlay_figure", "plot_overlay", "MeshSource"]

Select = Literal["worst", "best", "first", "random"]


class MeshSource:
    """Where each object's mesh comes from: a BOP models folder, one asset, or class glyphs.

    Args:
        models: folder holding ``obj_XXXXXX.ply`` (BOP models, mm).
        primitive: one shipped asset name for every object.
        class_map: with neither of the above, each object is drawn as its class's glyph.
    """

    def __init__(self, models: str | os.PathLike | None = None, primitive: str | None = None, class_map: Any = None) -> None:
        if models is not None and primitive is not None:
            raise InputError("give either --models or --primitive, not both")
        if models is None and primitive is None and class_map is None:
            raise InputError("plot overlay needs meshes: --models DIR (BOP obj_XXXXXX.ply), --primitive NAME, or classes (--dataset/--classes/--kappa) to draw their glyphs")
        if models is not None and not Path(models).is_dir():
            raise InputError(f"{models}: models folder not found")
        self.models = Path(models) if models is not None else None
        self.primitive = primitive
        self.class_map = class_map
        self._cache: dict[int, Any] = {}
        if primitive is not None:
            self._one = load_asset(primitive)

    def __call__(self, obj_id: int) -> Any:
        if self.primitive is not None:
            return self._one
        if obj_id not in self._cache:
            if self.models is not None:
                path = self.models / f"obj_{int(obj_id):06d}.ply"
                if not path.is_file():
                    raise InputError(f"{path}: no model for obj_id {obj_id} in {self.models}")
                self._cache[obj_id] = load_mesh(path, center=False)
            else:
                self._cache[obj_id] = glyph_mesh(self.class_map(obj_id))
        return self._cache[obj_id]


@dataclass
class OverlayInstance:
    """One instance to draw.

    Attributes:
        gt_row, pred_row: rows of the ground-truth and prediction tables.
        obj_id, scene_id, im_id: the instance's key.
        R_gt, R_c, R_pred: ``(3, 3)`` ground truth, its canonic pose (None without a class),
            prediction.
        e_deg, d_deg: rotational error and ``d_G`` (None without a class), degrees.
        where: ``"FILE:LINE"`` of the ground-truth row.
    """

    gt_row: int
    pred_row: int
    obj_id: int
    scene_id: int
    im_id: int
    R_gt: np.ndarray
    R_c: np.ndarray | None
    R_pred: np.ndarray
    e_deg: float
    d_deg: float | None
    where: str


def select_instances(
    gt: str | os.PathLike,
    pred: str | os.PathLike,
    class_map: Any = None,
    task: Literal["siso", "vivo"] = "vivo",
    select: Select = "worst",
    count: int = 6,
    obj_ids: Sequence[int] | None = None,
    seed: int = 0,
) -> tuple[list[OverlayInstance], int]:
    """Match predictions to the ground truth and pick instances to draw.

    Returns:
        ``(instances, n_unmatched)``: the chosen instances (only those with a prediction)
        and how many ground-truth instances had none.

    Raises:
        InputError: empty files, an unknown selection, no instance left to draw.
    """

    if select not in ("worst", "best", "first", "random"):
        raise InputError(f"unknown selection {select!r}; choose worst, best, first or random")
    if not 1 <= count <= 64:
        raise InputError(f"instance count must lie in 1..64, got {count}")
    gt_t, pred_t = read_table(gt, "ground-truth"), read_table(pred, "prediction")
    res = evaluate(gt_t, pred_t, class_map, task=task)[task]
    ok = res.pred_index >= 0
    ok &= np.isfinite(pred_t.R[np.maximum(res.pred_index, 0)]).all(axis=(1, 2))
    ok &= np.isfinite(gt_t.R[res.gt_index]).all(axis=(1, 2))
    if obj_ids:
        ok &= np.isin(res.obj_id, np.asarray(obj_ids))
    cand = np.flatnonzero(ok)
    if cand.size == 0:
        raise InputError("no ground-truth instance with a matched, finite prediction" + (f" for objects {list(obj_ids)}" if obj_ids else ""))
    e = res.error_deg
    if select == "worst":
        cand = cand[np.argsort(-e[cand], kind="stable")]
    elif select == "best":
        cand = cand[np.argsort(e[cand], kind="stable")]
    elif select == "random":
        cand = np.sort(np.random.default_rng(seed).permutation(cand)[: count])
    chosen = cand[:count]
    out = []
    for k in chosen.tolist():
        gi, pi = int(res.gt_index[k]), int(res.pred_index[k])
        oid = int(res.obj_id[k])
        Rg = gt_t.R[gi]
        Rc = canonicalize(Rg, class_map(oid)) if class_map is not None else None
        d = float(res.visual_error_deg[k]) if res.visual_error_deg is not None else None
        out.append(OverlayInstance(gi, pi, oid, int(res.scene_id[k]), int(res.im_id[k]), Rg, Rc, pred_t.R[pi], float(e[k]), d, gt_t.where(gi)))
    return out, int((res.pred_index < 0).sum())


def _blend(a: np.ndarray, ma: np.ndarray, b: np.ndarray, mb: np.ndarray) -> np.ndarray:
    """Two renders on white, mixed half and half where both show the object."""
    out = np.full_like(a, 255)
    both = ma & mb
    out[ma & ~mb] = a[ma & ~mb]
    out[mb & ~ma] = b[mb & ~ma]
    out[both] = ((a[both].astype(np.uint16) + b[both].astype(np.uint16)) // 2).astype(np.uint8)
    return out


def _render_tiles(inst: OverlayInstance, mesh: Any, tile: int) -> list[tuple[str, np.ndarray]]:
    r = get_renderer(tile, tile)
    t = (0.0, 0.0, fit_distance(mesh, r.K, tile, fill=0.9))
    gt_rgba = (*GT_COLOR, 255)
    pr_rgba = (*PRED_COLOR, 255)
    img_gt = r.render_color([(mesh, inst.R_gt, t, gt_rgba)])
    img_pr = r.render_color([(mesh, inst.R_pred, t, pr_rgba)])
    m_gt = r.render_mask(mesh, inst.R_gt, t)
    m_pr = r.render_mask(mesh, inst.R_pred, t)
    tiles = [("ground truth", img_gt)]
    if inst.R_c is not None:
        tiles.append(("canonic GT |C", r.render_color([(mesh, inst.R_c, t, (*CANONIC_COLOR, 255))])))
    tiles += [("prediction", img_pr), ("GT + prediction", _blend(img_gt, m_gt, img_pr, m_pr))]
    return tiles


def overlay_figure(
    instances: Sequence[OverlayInstance],
    meshes: MeshSource,
    tile: int = 160,
    size: Any = None,
    dpi: float = DEFAULT_DPI,
    title: str = "",
) -> Any:
    """Draw the instances as blocks of rendered tiles, two blocks per row."""
    from tqdm import tqdm

    dpi = check_dpi(dpi)
    if not 32 <= tile <= 1024:
        raise InputError(f"tile size must lie in 32..1024 pixels, got {tile}")
    rendered = [_render_tiles(inst, meshes(inst.obj_id), tile) for inst in tqdm(instances, desc="rendering", unit="inst", disable=len(instances) < 8, leave=False)]
    n_tiles = max(len(t) for t in rendered)
    blocks_per_row = 2 if len(instances) > 1 else 1
    rows = math.ceil(len(instances) / blocks_per_row)
    tile_in = 1.45
    with plot_style():
        fig = new_figure(parse_size(size, dpi, (blocks_per_row * n_tiles * tile_in + 0.4, rows * (tile_in + 0.3) + 0.75)), dpi)
        subs = np.atleast_1d(fig.subfigures(rows, blocks_per_row, wspace=0.04, hspace=0.02)).reshape(rows, blocks_per_row)
        for k, sf in enumerate(subs.ravel()):
            if k >= len(instances):
                sf.set_visible(False)
                continue
            inst, tiles = instances[k], rendered[k]
            axes = np.atleast_1d(sf.subplots(1, n_tiles))
            for ax, (name, img) in zip(axes, tiles):
                ax.imshow(img, interpolation="nearest")
                ax.set_xticks([])
                ax.set_yticks([])
                for side in ax.spines.values():
                    side.set_visible(True)
                    side.set_color("0.75")
                ax.set_xlabel(name, fontsize=7.5)
            for ax in axes[len(tiles):]:
                ax.set_visible(False)
            err = f"e = {inst.e_deg:.1f}°" + (f", $d_G$ = {inst.d_deg:.1f}°" if inst.d_deg is not None else "")
            sf.suptitle(f"obj {inst.obj_id} · scene {inst.scene_id} · image {inst.im_id}:  {err}", fontsize=9)
        if title:
            fig.suptitle(title, fontsize=10)
    return fig


def plot_overlay(
    out: str | os.PathLike,
    gt: str | os.PathLike,
    pred: str | os.PathLike,
    class_map: Any = None,
    models: str | os.PathLike | None = None,
    primitive: str | None = None,
    task: Literal["siso", "vivo"] = "vivo",
    select: Select = "worst",
    count: int = 6,
    obj_ids: Sequence[int] | None = None,
    seed: int = 0,
    tile: int = 160,
    size: Any = None,
    dpi: float = DEFAULT_DPI,
) -> Path:
    """Select instances (:func:`select_instances`), render them (:func:`overlay_figure`), save."""
    check_output(out)
    meshes = MeshSource(models, primitive, class_map)
    instances, unmatched = select_instances(gt, pred, class_map, task, select, count, obj_ids, seed)

    title = f"{Path(pred).name} against {Path(gt).name}: {TASK_TITLES[task]}, the {select} {len(instances)}"
    if unmatched:
        title += f" ({unmatched} instances without a prediction not shown)"
    colours = "ground truth green, canonic ground truth orange, prediction blue" if class_map is not None else "ground truth green, prediction blue"
    if models is None and primitive is None:
        colours += " (each object drawn as its class's glyph)"
    title += f"\n{colours}; e = rotational error, $d_G$ = symmetry-aware visual distance"
    return save_figure(overlay_figure(instances, meshes, tile, size, dpi, title), out)
