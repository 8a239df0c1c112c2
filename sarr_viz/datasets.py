"""Rendered synthetic datasets in the BOP layout: depth (and gray) images of meshes at sampled poses.

``render_dataset`` renders each object (a shipped class glyph or a user's CAD file) at
``n`` poses sampled from a rotation space, with the camera on the optical axis at a fixed
distance, optional in-plane jitter, depth noise and random occluders, and writes the BOP
layout of :mod:`sarr_viz.io.bop_dataset` (one scene per object, scene id = obj id)::

    OUT/models/obj_000001.ply, models_info.json     (diameter, bounds, BOP symmetries)
    OUT/classes.json                                {obj_id: class}: what the loader reads
    OUT/<split>/render_config.json                  the settings (checked on resume)
    OUT/<split>/000001/scene_gt.json, scene_gt_info.json, scene_camera.json
    OUT/<split>/000001/depth/, mask/, mask_visib/ [, gray/]

The same loader (:class:`sarr_viz.train.data.BopDataset`) then reads it and real BOP data
alike.  Generation is deterministic (every image has its own seed) and resumable: it
continues after the last image whose files and JSON records were written; the JSON files
are rewritten atomically every ``checkpoint_every`` images.
"""

from __future__ import annotations

import json
import math
import os
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .errors import InputError
from .geometry import entry_for_mesh
from .io.atomic import atomic_path, atomic_write_text
from .io.jsonfile import read_json
from .io.bop_dataset import (
    gt_info_from_masks,
    image_path,
    mask_path,
    read_scene_camera,
    read_scene_gt,
    read_scene_gt_info,
    write_depth,
    write_image,
    write_mask,
    write_models_info,
    write_scene_camera,
    write_scene_gt,
    write_scene_gt_info,
)
from .symmetry import SymmetryClass, resolve

__all__ = ["RenderConfig", "RenderSummary", "render_dataset", "sample_rotations", "ObjectSpec", "parse_objects"]

CONFIG_NAME = "render_config.json"


@dataclass
class ObjectSpec:
    """One object of a rendered dataset: its symmetry class and, optionally, a mesh file.

    Attributes:
        cls: class name or kappa (``"II"``, ``"itodd:IX"``, ``"1,1,6"``).
        mesh: a mesh file (mm); None for the class's shipped glyph.
        space: rotation space for this object; None for the dataset's.
    """

    cls: str
    mesh: str | None = None
    space: str | None = None


@dataclass
class RenderConfig:
    """Settings of a rendered dataset (all of them are stored in ``render_config.json``).

    Attributes:
        objects: the objects (obj ids 1, 2, ... in this order).
        space: ``T``, ``T1``, ``T2``, ``so3`` (Euler grid), ``random`` (uniform on SO(3)) or
            ``auto`` (each class's own space: ``T1`` for class V, else ``T``/``so3``).
        n: images per object.
        size: image width = height, pixels.
        fov_deg: horizontal field of view.
        fill: fraction of the half-image the object's bounding sphere spans (sets the
            distance), unless ``distance_mm`` is given.
        distance_mm: fixed camera distance for all objects (mm), or None.
        inplane_deg: in-plane jitter: a uniform turn in [-x, x] degrees about the optical axis.
        depth_noise_mm: Gaussian noise (std, mm) on the object's depth.
        occluders: up to this many random boxes between camera and object per image.
        gray: also render shaded grayscale images (``gray/``).
        seed: master seed.
        split: split folder name.
        depth_scale: mm per uint16 step of the depth PNGs (BOP's ``depth_scale``).
    """

    objects: list[ObjectSpec]
    space: str = "auto"
    n: int = 1000
    size: int = 128
    fov_deg: float = 30.0
    fill: float = 0.8
    distance_mm: float | None = None
    inplane_deg: float = 0.0
    depth_noise_mm: float = 0.0
    occluders: int = 0
    gray: bool = False
    seed: int = 0
    split: str = "train"
    depth_scale: float = 0.1

    def to_json(self) -> dict:
        d = asdict(self)
        d["objects"] = [asdict(o) for o in self.objects]
        return d

    def validate(self) -> None:
        if not self.objects:
            raise InputError("no objects to render: give at least one class (e.g. --classes II,III,IV)")
        if self.n < 1:
            raise InputError(f"--n must be at least 1, got {self.n}")
        if not 8 <= self.size <= 4096:
            raise InputError(f"--size must lie in [8, 4096] pixels, got {self.size}")
        if not 0 < self.fill <= 1:
            raise InputError(f"fill must lie in (0, 1], got {self.fill}")
        if self.distance_mm is not None and not self.distance_mm > 0:
            raise InputError(f"distance must be positive (mm), got {self.distance_mm}")
        if self.depth_noise_mm < 0 or self.inplane_deg < 0 or self.occluders < 0:
            raise InputError("depth noise, in-plane jitter and occluder count must not be negative")
        if not self.split or "/" in self.split or self.split.startswith("."):
            raise InputError(f"invalid split name {self.split!r}")
        for o in self.objects:
            resolve(o.cls)
            if o.mesh is not None and not Path(o.mesh).is_file():
                raise InputError(f"{o.mesh}: mesh file not found")


@dataclass
class RenderSummary:
    """What :func:`render_dataset` did: images rendered now, already present, total, and where."""

    out: Path
    split_dir: Path
    rendered: int
    skipped: int
    total: int
    seconds: float
    obj_ids: dict[int, str] = field(default_factory=dict)

    @property
    def images_per_second(self) -> float:
        return self.rendered / self.seconds if self.seconds > 0 else math.nan


def _space_for(cls: SymmetryClass, space: str) -> str:
    if space != "auto":
        return space
    return cls.space if cls.space in ("T", "T1", "T2") else "random"


def sample_rotations(space: str, n: int, seed: int) -> np.ndarray:
    """``(n, 3, 3)`` rotations from a space: grid poses without replacement while they last
    (then cycling through further shuffles), or uniform random ones for ``random``."""
    from .grids import make_grid, random_so3

    if space.lower() == "random":
        return random_so3(n, seed).matrices
    grid = make_grid(space)
    rng = np.random.default_rng(seed)
    reps = -(-n // len(grid))
    idx = np.concatenate([rng.permutation(len(grid)) for _ in range(reps)])[:n]
    return grid.matrices[idx]


def _rz(phi: float) -> np.ndarray:
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _load_object(spec: ObjectSpec) -> Any:
    from .geometry import glyph_for_class, load_asset, load_mesh

    if spec.mesh is not None:
        return load_mesh(spec.mesh)
    return load_asset(glyph_for_class(spec.cls))


def _occluder_meshes(radius: float) -> list[Any]:
    import trimesh

    sizes = [(0.5, 0.3, 0.3), (0.35, 0.7, 0.25), (0.8, 0.2, 0.3), (0.4, 0.4, 0.4)]
    return [trimesh.creation.box(extents=np.array(s) * radius) for s in sizes]


def _existing(scene: Path, n: int, gray: bool) -> tuple[dict, dict, dict]:
    """Records of images already complete in a scene (JSON entry and files present)."""
    files = [scene / "scene_gt.json", scene / "scene_gt_info.json", scene / "scene_camera.json"]
    if not all(f.is_file() for f in files):
        return {}, {}, {}
    gt_raw = read_scene_gt(files[0])
    info = read_scene_gt_info(files[1])
    cams = read_scene_camera(files[2])
    gt, inf, cam = {}, {}, {}
    for im in range(n):
        if im not in gt_raw or im not in info or im not in cams:
            break
        paths = [image_path(scene, "depth", im), mask_path(scene, "mask", im, 0), mask_path(scene, "mask_visib", im, 0)]
        if gray:
            paths.append(image_path(scene, "gray", im))
        if not all(p.is_file() for p in paths):
            break
        gt[im], inf[im], cam[im] = gt_raw[im], info[im], {"K": cams[im]["K"], "depth_scale": cams[im]["depth_scale"]}
    return gt, inf, cam


def render_dataset(
    out: str | os.PathLike,
    config: RenderConfig,
    overwrite: bool = False,
    progress: bool = True,
    checkpoint_every: int = 200,
) -> RenderSummary:
    """Render a synthetic BOP dataset (resumable).

    Args:
        out: dataset root folder (created).
        config: what to render (see :class:`RenderConfig`).
        overwrite: allow different settings than a previous run in ``out`` (its images are
            re-rendered where they differ); without it such a folder is an error.
        progress: show a tqdm progress bar.
        checkpoint_every: rewrite the JSON files after this many images.

    Returns:
        :class:`RenderSummary` (images rendered now, skipped as already done, seconds).

    Raises:
        InputError: bad settings, a missing mesh file, or ``out`` holding a dataset rendered
            with other settings.
        RenderError: offscreen rendering unavailable (says what to install).
    """
    import time

    from scipy.spatial.transform import Rotation
    from tqdm import tqdm

    from .render import default_intrinsics, fit_distance, get_renderer

    config.validate()
    root = Path(out)
    if root.exists() and not root.is_dir():
        raise InputError(f"{root}: exists and is not a folder")
    root.mkdir(parents=True, exist_ok=True)
    split_dir = root / config.split
    cfg_path = split_dir / CONFIG_NAME
    cfg = config.to_json()
    resume_ok = True
    if cfg_path.is_file():
        try:
            old = read_json(cfg_path)
        except InputError:  # unreadable: treated as other settings
            old = None
        if old != cfg and not overwrite:
            diff = sorted(k for k in set(cfg) | set(old or {}) if (old or {}).get(k) != cfg.get(k))
            raise InputError(
                f"{split_dir}: holds images rendered with other settings ({', '.join(diff)} differ); "
                "use another --out or --split, the same settings to resume, or --overwrite"
            )
        resume_ok = old == cfg  # after --overwrite with new settings nothing there can be trusted
    classes = [resolve(o.cls) for o in config.objects]
    class_map = {str(oid): cls.name for oid, cls in enumerate(classes, start=1)}
    classes_path = root / "classes.json"
    if classes_path.is_file() and not overwrite:
        try:
            old_map = read_json(classes_path)
        except InputError:
            old_map = None
        if old_map != class_map:
            raise InputError(
                f"{classes_path}: the dataset's other splits hold other objects ({old_map}); "
                "render every split with the same classes, or use --overwrite"
            )
    meshes = [_load_object(o) for o in config.objects]
    size = config.size
    K = default_intrinsics(size, size, config.fov_deg)
    renderer = get_renderer(size, size)

    # Settings, models and the class map first: the dataset is inspectable while rendering.
    split_dir.mkdir(exist_ok=True)
    atomic_write_text(cfg_path, json.dumps(cfg, indent=2, sort_keys=True) + "\n")
    (root / "models").mkdir(exist_ok=True)
    info = {}
    for oid, (mesh, cls) in enumerate(zip(meshes, classes), start=1):
        with atomic_path(root / "models" / f"obj_{oid:06d}.ply") as tmp:
            mesh.export(tmp, file_type="ply")
        info[oid] = entry_for_mesh(mesh, cls.kappa)
    write_models_info(root / "models" / "models_info.json", info)
    atomic_write_text(classes_path, json.dumps(class_map, indent=2) + "\n")

    total = config.n * len(meshes)
    rendered = skipped = 0
    t0 = time.perf_counter()
    # PNGs are written (atomically, with fsync) by two threads while the next image renders;
    # the JSON records are written only after every image they list is on disk.
    pool = ThreadPoolExecutor(max_workers=2, thread_name_prefix="sarr-viz-png")
    pending: list[Future] = []
    bar = tqdm(total=total, desc=f"render {root.name}", unit="img", disable=not progress, dynamic_ncols=True)
    try:
        for oid, (mesh, cls, spec) in enumerate(zip(meshes, classes, config.objects), start=1):
            scene = split_dir / f"{oid:06d}"
            for sub in ("depth", "mask", "mask_visib") + (("gray",) if config.gray else ()):
                (scene / sub).mkdir(parents=True, exist_ok=True)
            gt, gt_info, cams = _existing(scene, config.n, config.gray) if resume_ok else ({}, {}, {})
            done = len(gt)
            skipped += done
            bar.update(done)
            space = _space_for(cls, spec.space or config.space)
            rotations = sample_rotations(space, config.n, seed=config.seed * 1000 + oid)
            radius = float(np.sqrt((np.asarray(mesh.vertices) ** 2).sum(1)).max())
            dist = config.distance_mm or fit_distance(mesh, K, size, fill=config.fill)
            occ_meshes = _occluder_meshes(radius) if config.occluders else []
            since = 0
            for im in range(done, config.n):
                rng = np.random.default_rng([config.seed, oid, im])
                R = rotations[im]
                if config.inplane_deg > 0:
                    R = _rz(math.radians(rng.uniform(-config.inplane_deg, config.inplane_deg))) @ R
                t = np.array([0.0, 0.0, dist])
                items = [(mesh, R, t)]
                for _ in range(int(rng.integers(0, config.occluders + 1)) if config.occluders else 0):
                    occ = occ_meshes[int(rng.integers(len(occ_meshes)))]
                    ang = rng.uniform(0, 2 * math.pi)
                    off = rng.uniform(0.4, 1.1) * radius
                    z = dist - radius * rng.uniform(1.3, 2.0)
                    Ro = Rotation.random(random_state=int(rng.integers(2**31))).as_matrix()
                    items.append((occ, Ro, np.array([off * math.cos(ang), off * math.sin(ang), z])))
                if len(items) == 1:
                    depth = renderer.render_depth(mesh, R, t, K)
                    mask = depth > 0
                    mask_visib = mask
                else:
                    depth, labels, each = renderer.render_labels(items, K)
                    mask = each[0] > 0
                    mask_visib = labels == 0
                if config.depth_noise_mm > 0:
                    noise = rng.normal(0.0, config.depth_noise_mm, depth.shape).astype(np.float32)
                    depth = np.where(depth > 0, np.maximum(depth + noise, 1e-3), 0.0).astype(np.float32)
                pending.append(pool.submit(write_depth, image_path(scene, "depth", im), depth, config.depth_scale))
                pending.append(pool.submit(write_mask, mask_path(scene, "mask", im, 0), mask))
                pending.append(pool.submit(write_mask, mask_path(scene, "mask_visib", im, 0), mask_visib))
                if config.gray:
                    white = (1.0, 1.0, 1.0, 1.0)
                    rgb = renderer.render_color([(m, Ri, ti, white) for m, Ri, ti in items], K, light=2.0, ambient=0.1, background=(0, 0, 0))
                    gray = np.rint(rgb[..., 0] * 0.299 + rgb[..., 1] * 0.587 + rgb[..., 2] * 0.114)
                    pending.append(pool.submit(write_image, image_path(scene, "gray", im), np.clip(gray, 0, 255).astype(np.uint8)))
                gt[im] = [{"R": R, "t": t, "obj_id": oid}]
                gt_info[im] = [gt_info_from_masks(mask, mask_visib, depth)]
                cams[im] = {"K": K, "depth_scale": config.depth_scale}
                rendered += 1
                since += 1
                bar.update(1)
                if since >= checkpoint_every:
                    _flush(pending)
                    _write_scene(scene, gt, gt_info, cams)
                    since = 0
            _flush(pending)
            _write_scene(scene, gt, gt_info, cams)
    finally:
        bar.close()
        pool.shutdown(wait=True)
    return RenderSummary(
        out=root, split_dir=split_dir, rendered=rendered, skipped=skipped, total=total,
        seconds=time.perf_counter() - t0, obj_ids={int(k): v for k, v in class_map.items()},
    )


def _flush(pending: list[Future]) -> None:
    """Wait for the queued image writes; re-raise the first failure."""
    try:
        for f in pending:
            f.result()
    finally:
        pending.clear()


def _write_scene(scene: Path, gt: dict, gt_info: dict, cams: dict) -> None:
    # Camera and info first: an image counts as done only once scene_gt lists it, too.
    write_scene_camera(scene / "scene_camera.json", cams)
    write_scene_gt_info(scene / "scene_gt_info.json", gt_info)
    write_scene_gt(scene / "scene_gt.json", gt)


def parse_objects(classes: Sequence[str] | str, meshes: Sequence[str] | None = None) -> list[ObjectSpec]:
    """Objects from a class list and optional mesh files (one per class).

    Args:
        classes: ``"II,III,IV"``, ``"tless:II,itodd:IX"``, kappa such as ``"1,1,6"`` (three
            numbers in a row are one kappa), or a list of those.
        meshes: mesh files, one per class, or None for the shipped glyphs.
    """
    if isinstance(classes, str):
        names: list[str] = []
        buf: list[str] = []
        for tok in (t.strip() for t in classes.split(",")):
            if not tok:
                continue
            numeric = tok.lower() in ("inf", "infinity") or tok.isdigit()
            if buf or numeric or tok.lower().startswith(("custom:", "kappa:")):
                buf.append(tok)
                if len(buf) == 3:
                    names.append(",".join(buf))
                    buf = []
                continue
            names.append(tok)
        if buf:
            raise InputError(f"invalid class list {classes!r}: a kappa needs three entries such as 1,1,inf")
    else:
        names = list(classes)
    for n in names:
        resolve(n)
    meshes = list(meshes or [])
    if meshes and len(meshes) != len(names):
        raise InputError(f"give one mesh per class: {len(names)} classes, {len(meshes)} meshes")
    return [ObjectSpec(n, meshes[i] if meshes else None) for i, n in enumerate(names)]
