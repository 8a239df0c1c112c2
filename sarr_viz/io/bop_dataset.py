"""The BOP dataset layout: read and write scenes, cameras, images, masks and models_info.

One reader and writer for real BOP datasets (T-LESS, ITODD) and the synthetic ones
``sarr-viz render-dataset`` makes (SPEC §6)::

    ROOT/models/models_info.json            {obj_id: {diameter, min_x, ..., size_z, symmetries_*}}
    ROOT/models/obj_000001.ply
    ROOT/classes.json                       sarr-viz only: {obj_id: class name or kappa}
    ROOT/<split>/<scene:06d>/scene_gt.json       {im_id: [{cam_R_m2c (9, row-major), cam_t_m2c (mm), obj_id}]}
    ROOT/<split>/<scene:06d>/scene_gt_info.json  {im_id: [{bbox_obj, bbox_visib, px_count_*, visib_fract}]}
    ROOT/<split>/<scene:06d>/scene_camera.json   {im_id: {cam_K (9, row-major), depth_scale}}
    ROOT/<split>/<scene:06d>/depth/<im:06d>.png  uint16; depth_mm = value * depth_scale
    ROOT/<split>/<scene:06d>/mask/<im:06d>_<gt:06d>.png        full silhouette (0/255)
    ROOT/<split>/<scene:06d>/mask_visib/<im:06d>_<gt:06d>.png  visible part (0/255)
    ROOT/<split>/<scene:06d>/gray/<im:06d>.png (ITODD) or rgb/<im:06d>.png|jpg (T-LESS)

JSON files are written as the BOP toolkit writes them (one image per line, keys in numeric
order, values with sorted keys) and atomically.  Every reader error names the file.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from ..errors import InputError
from .atomic import atomic_path, atomic_write_text
from .jsonfile import read_json, to_jsonable

__all__ = [
    "IMAGE_EXTS",
    "SplitIndex",
    "read_scene_gt",
    "write_scene_gt",
    "read_scene_gt_info",
    "write_scene_gt_info",
    "read_scene_camera",
    "write_scene_camera",
    "read_models_info",
    "write_models_info",
    "find_models_info",
    "read_depth",
    "write_depth",
    "read_mask",
    "write_mask",
    "read_image",
    "write_image",
    "image_path",
    "mask_path",
    "scene_dirs",
    "resolve_split",
    "read_split",
    "gt_info_from_masks",
]

IMAGE_EXTS = (".png", ".tif", ".tiff", ".jpg", ".jpeg")
MODELS_DIRS = ("models", "models_eval", "models_cad", "models_reconst")


# --------------------------------------------------------------------------------------
# JSON in the BOP toolkit's layout


def _dump_bop_json(path: str | os.PathLike, content: Mapping[int, Any]) -> None:
    lines = []
    for key in sorted(content, key=int):
        lines.append(f'  "{int(key)}": {json.dumps(to_jsonable(content[key]), sort_keys=True)}')
    atomic_write_text(path, "{\n" + ",\n".join(lines) + ("\n}" if lines else "}"))


def _int_keys(data: Any, path: Path) -> dict[int, Any]:
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a JSON object keyed by image id, got {type(data).__name__}")
    out: dict[int, Any] = {}
    for k, v in data.items():
        try:
            out[int(k)] = v
        except (TypeError, ValueError):
            raise InputError(f"{path}: key {k!r} is not an integer id") from None
    return out


def _numbers(value: Any, n: int, what: str, where: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(f"{where}: {what} must be {n} numbers, got {value!r}"[:300]) from None
    if arr.shape != (n,):
        raise InputError(f"{where}: {what} must be {n} numbers, got {arr.size}")
    return arr


def _instance_lists(p: Path) -> dict[int, list[tuple[Any, str]]]:
    """A per-image JSON file of instance lists -> ``{im_id: [(instance, "FILE: image I, instance G")]}``."""
    data = _int_keys(read_json(p), p)
    out: dict[int, list[tuple[Any, str]]] = {}
    for im_id, insts in data.items():
        if not isinstance(insts, list):
            raise InputError(f"{p}: image {im_id}: expected a list of instances")
        out[im_id] = [(inst, f"{p}: image {im_id}, instance {gi}") for gi, inst in enumerate(insts)]
    return out


def _number(value: Any, what: str, where: str) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise InputError(f"{where}: {what} {value!r} is not a number") from None


def read_scene_gt(path: str | os.PathLike) -> dict[int, list[dict]]:
    """``scene_gt.json`` -> ``{im_id: [{"R": (3,3), "t": (3,) mm, "obj_id": int}, ...]}`` (file order)."""
    out: dict[int, list[dict]] = {}
    for im_id, insts in _instance_lists(Path(path)).items():
        rows = []
        for inst, where in insts:
            if not isinstance(inst, dict) or not {"cam_R_m2c", "cam_t_m2c", "obj_id"} <= set(inst):
                raise InputError(f"{where}: needs cam_R_m2c, cam_t_m2c and obj_id")
            try:
                obj_id = int(inst["obj_id"])
            except (TypeError, ValueError):
                raise InputError(f"{where}: obj_id {inst['obj_id']!r} is not an integer") from None
            R = _numbers(inst["cam_R_m2c"], 9, "cam_R_m2c", where).reshape(3, 3)
            t = _numbers(inst["cam_t_m2c"], 3, "cam_t_m2c", where)
            rows.append({"R": R, "t": t, "obj_id": obj_id})
        out[im_id] = rows
    return out


def write_scene_gt(path: str | os.PathLike, gt: Mapping[int, Sequence[Mapping[str, Any]]]) -> None:
    """Write ``scene_gt.json`` from ``{im_id: [{"R", "t", "obj_id"}]}`` (or BOP key names)."""
    content = {}
    for im_id, insts in gt.items():
        content[int(im_id)] = [
            {
                "cam_R_m2c": [float(v) for v in np.asarray(i.get("R", i.get("cam_R_m2c")), np.float64).reshape(9)],
                "cam_t_m2c": [float(v) for v in np.asarray(i.get("t", i.get("cam_t_m2c")), np.float64).reshape(3)],
                "obj_id": int(i["obj_id"]),
            }
            for i in insts
        ]
    _dump_bop_json(path, content)


def read_scene_gt_info(path: str | os.PathLike) -> dict[int, list[dict]]:
    """``scene_gt_info.json`` -> ``{im_id: [{"bbox_obj": [x, y, w, h], "bbox_visib", "visib_fract", px_count_*}]}``."""
    out: dict[int, list[dict]] = {}
    for im_id, insts in _instance_lists(Path(path)).items():
        rows = []
        for inst, where in insts:
            if not isinstance(inst, dict):
                raise InputError(f"{where}: expected an object")
            row = dict(inst)
            for key in ("bbox_obj", "bbox_visib"):
                if key in row:
                    row[key] = [int(round(v)) for v in _numbers(row[key], 4, key, where)]
            if "visib_fract" in row:
                row["visib_fract"] = _number(row["visib_fract"], "visib_fract", where)
            rows.append(row)
        out[im_id] = rows
    return out


def write_scene_gt_info(path: str | os.PathLike, info: Mapping[int, Sequence[Mapping[str, Any]]]) -> None:
    _dump_bop_json(path, {int(k): list(v) for k, v in info.items()})


def read_scene_camera(path: str | os.PathLike) -> dict[int, dict]:
    """``scene_camera.json`` -> ``{im_id: {"K": (3,3), "depth_scale": float, ...raw keys}}``.

    ``depth_scale`` defaults to 1.0 where absent (depth PNG values are then mm).
    """
    p = Path(path)
    data = _int_keys(read_json(p), p)
    out: dict[int, dict] = {}
    for im_id, cam in data.items():
        where = f"{p}: image {im_id}"
        if not isinstance(cam, dict) or "cam_K" not in cam:
            raise InputError(f"{where}: needs cam_K")
        row = dict(cam)
        row["K"] = _numbers(cam["cam_K"], 9, "cam_K", where).reshape(3, 3)
        row["depth_scale"] = _number(cam.get("depth_scale", 1.0), "depth_scale", where)
        if not row["depth_scale"] > 0:
            raise InputError(f"{where}: depth_scale must be positive, got {row['depth_scale']}")
        out[im_id] = row
    return out


def write_scene_camera(path: str | os.PathLike, cameras: Mapping[int, Mapping[str, Any]]) -> None:
    """Write ``scene_camera.json`` from ``{im_id: {"K": (3,3), "depth_scale": s}}`` (or BOP key names)."""
    content = {}
    for im_id, cam in cameras.items():
        row = {k: v for k, v in cam.items() if k not in ("K",)}
        K = cam.get("K", cam.get("cam_K"))
        row["cam_K"] = [float(v) for v in np.asarray(K, np.float64).reshape(9)]
        row["depth_scale"] = float(cam.get("depth_scale", 1.0))
        content[int(im_id)] = row
    _dump_bop_json(path, content)


# --------------------------------------------------------------------------------------
# models_info.json


def read_models_info(path: str | os.PathLike) -> dict[int, dict]:
    """``models_info.json`` -> ``{obj_id: entry}``.

    Entries keep BOP's keys (``diameter``, ``min_x/y/z``, ``size_x/y/z`` in mm); the optional
    ``symmetries_discrete`` become ``(n, 4, 4)`` arrays and ``symmetries_continuous`` a list
    of ``{"axis": (3,), "offset": (3,)}`` arrays.
    """
    p = Path(path)
    data = _int_keys(read_json(p), p)
    out: dict[int, dict] = {}
    for oid, entry in data.items():
        where = f"{p}: object {oid}"
        if not isinstance(entry, dict) or "diameter" not in entry:
            raise InputError(f"{where}: needs a diameter (mm)")
        row = dict(entry)
        row["diameter"] = _number(entry["diameter"], "diameter", where)
        if not (math.isfinite(row["diameter"]) and row["diameter"] > 0):
            raise InputError(f"{where}: diameter must be a positive number of mm, got {entry['diameter']!r}")
        if "symmetries_discrete" in entry:
            mats = [_numbers(m, 16, "symmetries_discrete entry", where).reshape(4, 4) for m in entry["symmetries_discrete"]]
            row["symmetries_discrete"] = np.stack(mats) if mats else np.zeros((0, 4, 4))
        if "symmetries_continuous" in entry:
            row["symmetries_continuous"] = [
                {
                    "axis": _numbers(s.get("axis"), 3, "symmetries_continuous axis", where),
                    "offset": _numbers(s.get("offset", [0, 0, 0]), 3, "symmetries_continuous offset", where),
                }
                for s in entry["symmetries_continuous"]
            ]
        out[oid] = row
    return out


def write_models_info(path: str | os.PathLike, info: Mapping[int, Mapping[str, Any]]) -> None:
    """Write ``models_info.json`` (BOP layout: one object per line, numeric key order)."""
    content = {}
    for oid, entry in info.items():
        row = dict(entry)
        if "symmetries_discrete" in row:
            row["symmetries_discrete"] = [[float(v) for v in np.asarray(m, np.float64).reshape(16)] for m in row["symmetries_discrete"]]
        if "symmetries_continuous" in row:
            row["symmetries_continuous"] = [
                {"axis": [float(v) for v in s["axis"]], "offset": [float(v) for v in s.get("offset", (0, 0, 0))]}
                for s in row["symmetries_continuous"]
            ]
        content[int(oid)] = row
    _dump_bop_json(path, content)


def find_models_info(root: str | os.PathLike) -> Path | None:
    """``models_info.json`` of a dataset root (``models/``, ``models_eval/``, ``models_cad/``...), or None."""
    r = Path(root)
    for name in MODELS_DIRS:
        p = r / name / "models_info.json"
        if p.is_file():
            return p
    return None


# --------------------------------------------------------------------------------------
# Images and masks (PNG through Pillow: 16-bit depth, 8-bit masks)


def image_path(scene_dir: str | os.PathLike, folder: str, im_id: int) -> Path:
    """``scene_dir/folder/<im_id:06d>.<ext>`` for the first extension present (default ``.png``)."""
    base = Path(scene_dir) / folder / f"{int(im_id):06d}"
    for ext in IMAGE_EXTS:
        p = base.with_suffix(ext)
        if p.is_file():
            return p
    return base.with_suffix(".png")


def mask_path(scene_dir: str | os.PathLike, folder: str, im_id: int, gt_idx: int) -> Path:
    """``scene_dir/folder/<im_id:06d>_<gt_idx:06d>.png`` (``folder`` is ``mask`` or ``mask_visib``)."""
    return Path(scene_dir) / folder / f"{int(im_id):06d}_{int(gt_idx):06d}.png"


def _open(path: Path) -> np.ndarray:
    from PIL import Image

    try:
        with Image.open(path) as im:
            return np.asarray(im)
    except FileNotFoundError:
        raise InputError(f"{path}: no such image") from None
    except Exception as exc:  # Pillow raises UnidentifiedImageError, OSError, ...
        raise InputError(f"{path}: cannot read image ({type(exc).__name__}: {exc})"[:300]) from None


def read_depth(path: str | os.PathLike, depth_scale: float = 1.0) -> np.ndarray:
    """A BOP depth image -> ``(H, W)`` float32 mm (``value * depth_scale``; 0 = no depth)."""
    p = Path(path)
    raw = _open(p)
    if raw.ndim != 2:
        raise InputError(f"{p}: a depth image must have one channel, got shape {raw.shape}")
    return raw.astype(np.float32) * np.float32(depth_scale)


def write_depth(path: str | os.PathLike, depth_mm: np.ndarray, depth_scale: float = 0.1, durable: bool = True) -> None:
    """Write ``(H, W)`` depth in mm as a uint16 PNG of ``round(depth / depth_scale)`` (atomic;
    ``durable=False``: not fsync'ed, for callers that sync many files at once)."""
    from PIL import Image

    d = np.asarray(depth_mm, dtype=np.float64)
    if d.ndim != 2:
        raise ValueError(f"expected an (H, W) depth image, got shape {d.shape}")
    if not (math.isfinite(depth_scale) and depth_scale > 0):
        raise InputError(f"{path}: depth_scale must be a positive number of mm per unit, got {depth_scale}")
    q = np.rint(np.where(np.isfinite(d), d, 0.0) / depth_scale)
    if q.max(initial=0) > 65535 or q.min(initial=0) < 0:
        raise InputError(
            f"{path}: depth {d.max():.1f} mm does not fit uint16 with depth_scale {depth_scale} (max {65535 * depth_scale:.1f} mm)"
        )
    with atomic_path(path, fsync=durable) as tmp:
        Image.fromarray(q.astype(np.uint16)).save(tmp, format="PNG", compress_level=1)


def read_mask(path: str | os.PathLike) -> np.ndarray:
    """A BOP mask PNG -> ``(H, W)`` bool."""
    p = Path(path)
    m = _open(p)
    if m.ndim == 3:
        m = m[..., 0]
    return m > 0


def write_mask(path: str | os.PathLike, mask: np.ndarray, durable: bool = True) -> None:
    """Write an ``(H, W)`` bool mask as an 8-bit PNG, 0 / 255 (atomic; ``durable`` as :func:`write_depth`)."""
    from PIL import Image

    m = np.asarray(mask)
    if m.ndim != 2:
        raise ValueError(f"expected an (H, W) mask, got shape {m.shape}")
    with atomic_path(path, fsync=durable) as tmp:
        Image.fromarray(np.where(m, 255, 0).astype(np.uint8)).save(tmp, format="PNG", compress_level=1)


def read_image(path: str | os.PathLike, gray: bool = True) -> np.ndarray:
    """An 8- or 16-bit image -> ``(H, W)`` float32 gray in [0, 1] (RGB converted with
    ITU-R 601 weights, as ``cv2.COLOR_RGB2GRAY``), or ``(H, W, 3)`` with ``gray=False``."""
    p = Path(path)
    a = _open(p)
    scale = 65535.0 if a.dtype == np.uint16 else 255.0
    a = a.astype(np.float32) / np.float32(scale)
    if a.ndim == 3:
        a = a[..., :3]
        if gray:
            a = a[..., 0] * 0.299 + a[..., 1] * 0.587 + a[..., 2] * 0.114
    elif not gray:
        a = np.repeat(a[..., None], 3, axis=-1)
    return a.astype(np.float32)


def write_image(path: str | os.PathLike, image: np.ndarray, durable: bool = True) -> None:
    """Write an ``(H, W)`` or ``(H, W, 3)`` uint8 image as PNG (atomic; ``durable`` as :func:`write_depth`)."""
    from PIL import Image

    a = np.asarray(image)
    if a.dtype != np.uint8:
        raise ValueError(f"expected a uint8 image, got {a.dtype}")
    with atomic_path(path, fsync=durable) as tmp:
        Image.fromarray(a).save(tmp, format="PNG", compress_level=1)


def _bbox(mask: np.ndarray) -> list[int]:
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return [-1, -1, 0, 0]  # BOP's value for an empty mask
    cols = np.flatnonzero(mask.any(axis=0))
    return [int(cols[0]), int(rows[0]), int(cols[-1] - cols[0] + 1), int(rows[-1] - rows[0] + 1)]


def gt_info_from_masks(mask: np.ndarray, mask_visib: np.ndarray, depth: np.ndarray | None = None) -> dict:
    """A ``scene_gt_info`` entry from an instance's full and visible masks (and the depth image).

    Returns ``bbox_obj``/``bbox_visib`` ``[x, y, w, h]``, ``px_count_all``, ``px_count_visib``,
    ``px_count_valid`` (visible pixels with depth), ``visib_fract`` = visib / all.
    """
    n_all = int(mask.sum())
    n_vis = int(mask_visib.sum())
    n_valid = int((mask_visib & (depth > 0)).sum()) if depth is not None else n_vis
    return {
        "bbox_obj": _bbox(mask),
        "bbox_visib": _bbox(mask_visib),
        "px_count_all": n_all,
        "px_count_valid": n_valid,
        "px_count_visib": n_vis,
        "visib_fract": float(n_vis / n_all) if n_all else 0.0,
    }


# --------------------------------------------------------------------------------------
# Splits


def scene_dirs(split_dir: str | os.PathLike) -> list[Path]:
    """Scene folders (those holding ``scene_gt.json``) of a split, sorted by scene id."""
    d = Path(split_dir)
    out = []
    if d.is_dir():
        for child in d.iterdir():
            if child.is_dir() and child.name.isdigit() and (child / "scene_gt.json").is_file():
                out.append(child)
    return sorted(out, key=lambda p: int(p.name))


def resolve_split(path: str | os.PathLike, split: str | None = None) -> tuple[Path, Path]:
    """``(root, split_dir)`` from a dataset root plus split name, or from a split folder.

    Raises:
        InputError: the folder is missing or not in BOP layout (naming what was expected
            and, for a root, the splits found).
    """
    p = Path(path)
    if not p.is_dir():
        raise InputError(f"{p}: no such dataset folder")
    if split is not None:
        sd = p / split
        if not scene_dirs(sd):
            found = [c.name for c in sorted(p.iterdir()) if c.is_dir() and scene_dirs(c)] if p.is_dir() else []
            hint = f" (splits found: {', '.join(found)})" if found else ""
            raise InputError(f"{sd}: not a BOP dataset split: no <scene>/scene_gt.json inside{hint}")
        return p, sd
    if scene_dirs(p):
        return p.parent, p
    found = [c.name for c in sorted(p.iterdir()) if c.is_dir() and scene_dirs(c)]
    if len(found) == 1:
        return p, p / found[0]
    if found:
        raise InputError(f"{p}: holds several BOP splits ({', '.join(found)}); name one (split=...)")
    raise InputError(
        f"{p}: not a BOP dataset: expected <split>/<scene>/scene_gt.json (e.g. {p}/train/000001/scene_gt.json)"
    )


@dataclass
class SplitIndex:
    """Every ground-truth instance of a BOP split, as flat arrays (one row per instance).

    Attributes:
        root: dataset root (holds ``models/``); split_dir: the split folder.
        scene_id, im_id, gt_idx, obj_id: ``(N,)`` int64 (``gt_idx``: position in the image's
            ``scene_gt`` list, which names the mask files).
        R: ``(N, 3, 3)`` float64 model-to-camera rotations; t: ``(N, 3)`` mm.
        visib_fract: ``(N,)`` float64 (nan where ``scene_gt_info.json`` is absent).
        bbox_obj, bbox_visib: ``(N, 4)`` int64 ``[x, y, w, h]`` (-1 where unknown).
        K: ``(N, 3, 3)`` intrinsics of each instance's image; depth_scale: ``(N,)``.
        has_info: whether every scene had ``scene_gt_info.json``.
    """

    root: Path
    split_dir: Path
    scene_id: np.ndarray
    im_id: np.ndarray
    gt_idx: np.ndarray
    obj_id: np.ndarray
    R: np.ndarray
    t: np.ndarray
    visib_fract: np.ndarray
    bbox_obj: np.ndarray
    bbox_visib: np.ndarray
    K: np.ndarray
    depth_scale: np.ndarray
    has_info: bool = True
    sources: dict[int, Path] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.obj_id.shape[0])

    def subset(self, idx: np.ndarray) -> "SplitIndex":
        """Rows ``idx`` (an index array or boolean mask), same order."""
        idx = np.asarray(idx)
        if idx.dtype == bool:
            idx = np.flatnonzero(idx)
        arrays = {
            k: getattr(self, k)[idx]
            for k in ("scene_id", "im_id", "gt_idx", "obj_id", "R", "t", "visib_fract", "bbox_obj", "bbox_visib", "K", "depth_scale")
        }
        return SplitIndex(self.root, self.split_dir, has_info=self.has_info, sources=self.sources, **arrays)

    def scene_dir(self, i: int) -> Path:
        return self.split_dir / f"{int(self.scene_id[i]):06d}"


def read_split(path: str | os.PathLike, split: str | None = None) -> SplitIndex:
    """Index a BOP split: every instance of every scene (``scene_gt``, ``_info``, ``_camera``).

    Args:
        path: a dataset root (with ``split``) or a split folder.
        split: e.g. ``"train"``, ``"test_primesense"``; None where ``path`` is the split.

    Raises:
        InputError: not BOP layout; a scene without ``scene_camera.json``; images listed in
            ``scene_gt.json`` but missing from the camera or info file (naming the file).
    """
    root, sd = resolve_split(path, split)
    cols: dict[str, list] = {k: [] for k in ("scene_id", "im_id", "gt_idx", "obj_id", "R", "t", "visib_fract", "bbox_obj", "bbox_visib", "K", "depth_scale")}
    has_info = True
    sources: dict[int, Path] = {}
    for scene in scene_dirs(sd):
        sid = int(scene.name)
        sources[sid] = scene
        gt = read_scene_gt(scene / "scene_gt.json")
        cam_path = scene / "scene_camera.json"
        if not cam_path.is_file():
            raise InputError(f"{cam_path}: missing (every BOP scene needs its cameras)")
        cams = read_scene_camera(cam_path)
        info_path = scene / "scene_gt_info.json"
        info = read_scene_gt_info(info_path) if info_path.is_file() else None
        has_info = has_info and info is not None
        for im_id in sorted(gt):
            if im_id not in cams:
                raise InputError(f"{cam_path}: image {im_id} of scene_gt.json has no camera")
            cam = cams[im_id]
            infos = info.get(im_id) if info is not None else None
            if info is not None and (infos is None or len(infos) != len(gt[im_id])):
                raise InputError(f"{info_path}: image {im_id} must list {len(gt[im_id])} instances like scene_gt.json")
            for gi, inst in enumerate(gt[im_id]):
                cols["scene_id"].append(sid)
                cols["im_id"].append(im_id)
                cols["gt_idx"].append(gi)
                cols["obj_id"].append(inst["obj_id"])
                cols["R"].append(inst["R"])
                cols["t"].append(inst["t"])
                meta = infos[gi] if infos is not None else {}
                cols["visib_fract"].append(meta.get("visib_fract", math.nan))
                cols["bbox_obj"].append(meta.get("bbox_obj", [-1, -1, -1, -1]))
                cols["bbox_visib"].append(meta.get("bbox_visib", [-1, -1, -1, -1]))
                cols["K"].append(cam["K"])
                cols["depth_scale"].append(cam["depth_scale"])
    n = len(cols["obj_id"])

    def arr(key: str, dtype: Any, shape: tuple[int, ...]) -> np.ndarray:
        return np.asarray(cols[key], dtype=dtype).reshape((n, *shape))

    return SplitIndex(
        root=root,
        split_dir=sd,
        scene_id=arr("scene_id", np.int64, ()),
        im_id=arr("im_id", np.int64, ()),
        gt_idx=arr("gt_idx", np.int64, ()),
        obj_id=arr("obj_id", np.int64, ()),
        R=arr("R", np.float64, (3, 3)),
        t=arr("t", np.float64, (3,)),
        visib_fract=arr("visib_fract", np.float64, ()),
        bbox_obj=arr("bbox_obj", np.int64, (4,)),
        bbox_visib=arr("bbox_visib", np.int64, (4,)),
        K=arr("K", np.float64, (3, 3)),
        depth_scale=arr("depth_scale", np.float64, ()),
        has_info=has_info,
        sources=sources,
    )
