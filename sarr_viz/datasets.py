"""Rendered synthetic datasets in the BOP layout: depth (and gray) images of meshes at sampled poses.

``render_dataset`` renders each object (a shipped class glyph, the shipped solid of a rotation
group -- ``T`` the tetrahedron, ``O`` the cube, ``I`` the icosahedron, ``D6`` the hexagonal
prism, ``Cinf`` the cone, ``Dinf`` the cylinder, turned into the group's frame where one is
given -- or a user's CAD file with a given or detected group) at ``n`` poses sampled from a
rotation space (uniform on SO(3) for groups), with the camera on the optical axis at a fixed
distance, optional in-plane jitter, depth noise and random occluders, and writes the BOP
layout of :mod:`sarr_viz.io.bop_dataset` (one scene per object, scene id = obj id)::

    OUT/models/obj_000001.ply, models_info.json     (diameter, bounds, BOP symmetries)
    OUT/classes.json                                {obj_id: class or group}: what the loader reads
    OUT/<split>/render_config.json                  the settings (checked on resume)
    OUT/<split>/000001/scene_gt.json, scene_gt_info.json, scene_camera.json
    OUT/<split>/000001/depth/, mask/, mask_visib/ [, gray/]

The same loader (:class:`sarr_viz.train.data.BopDataset`) then reads it and real BOP data
alike.

Generation is deterministic (every image has its own seed, ``(seed, obj_id, im_id)``) and
resumable: it continues after the last image whose files and JSON records were written.
Images are written atomically (temporary file, rename) and made durable in batches: before
the JSON records that list them are rewritten (every ``checkpoint_every`` images and at the
end of each scene, in a background thread) the images are fsync'ed, so the records never
name an image that is not on disk.  Temporary files a killed run left behind are removed
when it is run again.

Parallel rendering: ``workers`` processes (started with ``spawn``: the offscreen renderer
does not survive ``fork``), each with its own renderer, render chunks of consecutive images
and write their files; the main process collects their records in order, so the output is
byte-identical to one worker's and a killed run resumes the same way.  The default takes
the free cores (:mod:`sarr_viz.resources`), one worker per 1000 images at most (a worker's
start-up, a Python process with its imports and EGL context, costs 1-2 s of CPU).
"""

from __future__ import annotations

import math
import multiprocessing
import os
import signal
from concurrent.futures import Future, ProcessPoolExecutor, ThreadPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator, Sequence

import numpy as np

from .errors import InputError
from .geometry import asset_for_group, asset_group, check_mesh_path, entry_for_mesh, glyph_for_class, load_asset, load_mesh
from .geometry.detect import detect_symmetry
from .geometry.mesh import mesh_units, to_mm
from .grids import make_grid, random_so3
from .groups import RotationGroup, named_group, same_group
from .io.atomic import atomic_path, fsync_path
from .io.bop_dataset import (
    gt_info_from_masks,
    mask_path,
    read_scene_camera,
    read_scene_gt,
    read_scene_gt_info,
    scene_dirs,
    write_depth,
    write_image,
    write_mask,
    write_models_info,
    write_scene_camera,
    write_scene_gt,
    write_scene_gt_info,
)
from .io.jsonfile import read_json, write_json
from .mapping import ObjectClass, resolve_object_class
from .render import RenderError, default_intrinsics, fit_distance, get_renderer
from .resources import cpu_budget
from .symmetry import SymmetryClass, SymmetryError, join_frames, split_class_list

__all__ = [
    "RenderConfig",
    "RenderSummary",
    "render_dataset",
    "render_splits",
    "default_workers",
    "sample_rotations",
    "ObjectSpec",
    "parse_objects",
    "parse_group_list",
    "group_glyph",
]

CONFIG_NAME = "render_config.json"
MAX_IMAGES_PER_OBJECT = 1_000_000
# A worker is worth its start-up (a Python process, its imports and an EGL context: 1-2 s of
# CPU on a 2-core machine, where 2 workers beat 1 from about 2000 images on).
IMAGES_PER_WORKER = 1000


MAX_SEED = (2**32 - 1) // 1000 - 1  # the poses of object k use seed * 1000 + k (numpy's legacy seeds are 32-bit)

@dataclass
class ObjectSpec:
    """One object of a rendered dataset: its symmetry class and, optionally, a mesh file.

    Attributes:
        cls: class name, kappa or group (``"II"``, ``"itodd:IX"``, ``"1,1,6"``, ``"group:T"``,
            ``"group:O@0.1,0.2,0.3"``), as :func:`~sarr_viz.mapping.resolve_object_class` reads it.
        mesh: a mesh file (mm unless ``units``); None for the class's shipped glyph (a group: its solid).
        space: rotation space for this object; None for the dataset's.
        units: the unit of the mesh's coordinates (``"mm"``, ``"cm"``, ``"m"``); None: mm, or
            guessed where implausible (:func:`~sarr_viz.geometry.mesh.mesh_units`).
    """

    cls: str
    mesh: str | None = None
    space: str | None = None
    units: str | None = None


@dataclass
class RenderConfig:
    """Settings of a rendered dataset (all of them are stored in ``render_config.json``).

    Attributes:
        objects: the objects (obj ids 1, 2, ... in this order).
        space: ``T``, ``T1``, ``T2``, ``so3`` (Euler grid), ``random`` (uniform on SO(3)) or
            ``auto`` (each class's own space: ``T1`` for class V, else ``T``/``so3``).
        n: images per object.
        size: image width = height, pixels.
        fov_deg: horizontal field of view, degrees, in (0, 180).
        fill: fraction of the half-image the object's bounding sphere spans (sets the
            distance), unless ``distance_mm`` is given.
        distance_mm: fixed camera distance for all objects (mm), or None.
        inplane_deg: in-plane jitter: a uniform turn in [-x, x] degrees about the optical axis.
        depth_noise_mm: Gaussian noise (std, mm) on the object's depth.
        occluders: up to this many random boxes between camera and object per image.
        gray: also render shaded grayscale images (``gray/``).
        seed: master seed.
        split: split folder name.
        depth_scale: mm per uint16 step of the depth PNGs (BOP's ``depth_scale``); the
            farthest depth must fit 65535 steps and a step must be finer than 1/20 of the
            smallest object's diameter.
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
        # an object without a unit is stored as before issue 25 (older folders resume)
        d["objects"] = [{k: v for k, v in asdict(o).items() if k != "units" or v is not None} for o in self.objects]
        return d

    def validate(self) -> None:
        """Every setting, before anything is written (one line naming the first bad one).

        Raises:
            InputError: a value out of range, an unknown class or space, a missing mesh.
        """
        if not self.objects:
            raise InputError("no objects to render: give at least one class (e.g. --classes II,III,IV)")
        if not 1 <= self.n <= MAX_IMAGES_PER_OBJECT:
            raise InputError(f"--n must lie in [1, {MAX_IMAGES_PER_OBJECT}] images per object, got {self.n}")
        if not 8 <= self.size <= 4096:
            raise InputError(f"--size must lie in [8, 4096] pixels, got {self.size}")
        _check_number("--fov", self.fov_deg, lambda v: 0 < v < 180, "must lie in (0, 180) degrees")
        _check_number("--fill", self.fill, lambda v: 0 < v <= 1, "must lie in (0, 1]")
        if self.distance_mm is not None:
            _check_number("--distance", self.distance_mm, lambda v: v > 0, "must be a positive distance in mm")
        _check_number("--depth-scale", self.depth_scale, lambda v: v > 0, "must be a positive number of mm per depth unit")
        _check_number("--inplane", self.inplane_deg, lambda v: 0 <= v <= 180, "must lie in [0, 180] degrees")
        _check_number("--noise", self.depth_noise_mm, lambda v: v >= 0, "must be >= 0 mm")
        if not 0 <= self.seed <= MAX_SEED:
            raise InputError(f"--seed must lie in [0, {MAX_SEED}], got {self.seed}")
        if not 0 <= self.occluders <= 100:
            raise InputError(f"--occluders must lie in [0, 100], got {self.occluders}")
        if not self.split or "/" in self.split or "\\" in self.split or self.split.startswith("."):
            raise InputError(f"invalid split name {self.split!r}")
        for o in self.objects:
            cls = _object_class(o.cls)
            if o.mesh is not None:
                check_mesh_path(o.mesh)
            if o.mesh is None:
                _glyph_name(cls)  # a group without a shipped solid needs --mesh: said before rendering
            space = _space_for(cls, o.space or self.space)
            if space.lower() != "random":
                make_grid(space)  # unknown or bad spaces raise here, before any file is written


def _check_number(flag: str, value: Any, ok: Any, why: str) -> None:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{flag} {value!r}: not a number") from None
    if not (math.isfinite(v) and ok(v)):
        raise InputError(f"{flag} {value!r}: {why}")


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
    workers: int = 1

    @property
    def images_per_second(self) -> float:
        return self.rendered / self.seconds if self.seconds > 0 else math.nan


def _object_class(spec: str) -> ObjectClass:
    try:
        return resolve_object_class(spec)
    except SymmetryError as exc:
        raise InputError(str(exc)) from None


def _space_for(cls: ObjectClass, space: str) -> str:
    if space != "auto":
        return space
    return cls.space if cls.space in ("T", "T1", "T2") else "random"


def sample_rotations(space: str, n: int, seed: int) -> np.ndarray:
    """``(n, 3, 3)`` rotations from a space: grid poses without replacement while they last
    (then cycling through further shuffles), or uniform random ones for ``random``."""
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


def _glyph_name(cls: ObjectClass) -> tuple[str, np.ndarray | None]:
    """The shipped asset showing ``cls`` and the rotation to apply to it (None: as shipped).

    A shipped class keeps its glyph (:func:`~sarr_viz.geometry.glyph_for_class`); a group
    (``group:...``) gets the asset with exactly that group, else the asset of its type in the
    standard frame turned into the group's frame.

    Raises:
        InputError: a group with no shipped solid of its type (give a mesh).
    """
    group = cls.group()
    if isinstance(cls, SymmetryClass) and not cls.name.startswith("group:"):
        return glyph_for_class(cls), None
    exact = asset_for_group(group)
    if exact is not None:
        return exact, None
    base = asset_for_group(named_group(group.type_name)) if not group.is_so3 else None
    if base is None:
        raise InputError(f"{cls.name}: no shipped solid has the group {group.type_name}; give a mesh file (--mesh)")
    turn = group.frame @ asset_group(base).frame.T
    if not same_group(asset_group(base).conjugate(turn), group):  # pragma: no cover - a frame mismatch is a bug
        raise InputError(f"{cls.name}: the shipped {base} cannot be turned into this group's frame")
    return base, turn


def group_glyph(cls: ObjectClass | str) -> Any:
    """The mesh (``trimesh.Trimesh``, mm) rendered for a class or group spec: its glyph, or the
    shipped solid of its group, turned into the group's frame."""
    name, turn = _glyph_name(_object_class(cls) if isinstance(cls, str) else cls)
    mesh = load_asset(name)
    if turn is not None:
        T = np.eye(4)
        T[:3, :3] = turn
        mesh = mesh.copy()
        mesh.apply_transform(T)
    return mesh


def _load_object(spec: ObjectSpec) -> Any:
    if spec.mesh is not None:
        return to_mm(load_mesh(spec.mesh), spec.units, spec.mesh)[0]  # none given: metres where implausibly small in mm
    return group_glyph(spec.cls)


def _occluder_meshes(radius: float) -> list[Any]:
    import trimesh

    sizes = [(0.5, 0.3, 0.3), (0.35, 0.7, 0.25), (0.8, 0.2, 0.3), (0.4, 0.4, 0.4)]
    return [trimesh.creation.box(extents=np.array(s) * radius) for s in sizes]


# --------------------------------------------------------------------------------------
# The objects: what every rendering process derives from the config alone


@dataclass
class _Scene:
    """One object's scene: its mesh, class, poses and camera distance (deterministic)."""

    oid: int
    cls: ObjectClass
    mesh: Any
    rotations: np.ndarray
    radius: float
    distance: float
    occluders: list[Any]

    def folder(self, split_dir: Path) -> Path:
        return split_dir / f"{self.oid:06d}"


def _scenes(config: RenderConfig, K: np.ndarray) -> list[_Scene]:
    """The objects of ``config`` with their poses and distances (the same in every process)."""
    out = []
    for oid, spec in enumerate(config.objects, start=1):
        cls = _object_class(spec.cls)
        mesh = _load_object(spec)
        space = _space_for(cls, spec.space or config.space)
        rotations = sample_rotations(space, config.n, seed=config.seed * 1000 + oid)
        radius = float(np.sqrt((np.asarray(mesh.vertices) ** 2).sum(1)).max())
        dist = config.distance_mm or fit_distance(mesh, K, config.size, fill=config.fill)
        occ = _occluder_meshes(radius) if config.occluders else []
        out.append(_Scene(oid, cls, mesh, rotations, radius, float(dist), occ))
    return out


def _check_distance(config: RenderConfig, scenes: Sequence[_Scene]) -> None:
    """A fixed ``--distance`` puts the camera outside every object's bounding sphere (inside it,
    every image would be blank or clipped)."""
    if config.distance_mm is None:
        return
    big = max(scenes, key=lambda s: s.radius)
    if config.distance_mm <= 1.05 * big.radius:
        raise InputError(
            f"--distance {config.distance_mm:g}: the camera is inside or touching object {big.oid} (it reaches "
            f"{big.radius:.1f} mm from its centre); use more than {1.05 * big.radius:.0f} mm, or leave --distance "
            "out to fit the object with --fill"
        )


def _check_depth_scale(config: RenderConfig, scenes: Sequence[_Scene]) -> None:
    """The depth PNGs can hold every depth, finely enough (before anything is rendered)."""
    far = max(s.distance + s.radius for s in scenes) + 5 * config.depth_noise_mm
    if far / config.depth_scale > 65535:
        need = far / 65535
        raise InputError(f"--depth-scale {config.depth_scale:g}: depths up to {far:.0f} mm do not fit 16-bit PNGs "
                         f"(at most {65535 * config.depth_scale:.1f} mm); use --depth-scale {need:.3g} or more")
    small = min(scenes, key=lambda s: s.radius)
    if config.depth_scale > small.radius / 10:  # a step of more than 1/20 of the diameter
        raise InputError(f"--depth-scale {config.depth_scale:g}: steps of {config.depth_scale:g} mm are too coarse for "
                         f"object {small.oid} (about {2 * small.radius:.1f} mm across); use {small.radius / 10:.3g} or less")


# --------------------------------------------------------------------------------------
# The output folder


@dataclass
class _Target:
    """Where a split goes and whether what is there already can be resumed."""

    root: Path
    split_dir: Path
    resume_ok: bool
    class_map: dict[str, str]


def _split_has_images(split_dir: Path) -> bool:
    """Whether any scene of the split lists a finished image (JSON records are written last)."""
    for scene in scene_dirs(split_dir):
        try:
            if read_scene_gt(scene / "scene_gt.json"):
                return True
        except InputError:  # a broken record counts as holding something
            return True
    return False


def _dataset_has_images(root: Path) -> bool:
    return root.is_dir() and any(c.is_dir() and _split_has_images(c) for c in root.iterdir())


def _prepare_target(out: str | os.PathLike, config: RenderConfig, overwrite: bool) -> _Target:
    """Check the output folder against the settings (nothing is written here).

    A folder rendered with other settings is refused (unless ``overwrite``), except where it
    holds no finished image (a run that failed before its first checkpoint).
    """
    root = Path(out)
    if root.exists() and not root.is_dir():
        raise InputError(f"{root}: exists and is not a folder")
    split_dir = root / config.split
    cfg_path = split_dir / CONFIG_NAME
    cfg = config.to_json()
    resume_ok = True
    if cfg_path.is_file():
        try:
            old = read_json(cfg_path)
        except InputError:  # unreadable: treated as other settings
            old = None
        if old != cfg and not overwrite and _split_has_images(split_dir):
            diff = sorted(k for k in set(cfg) | set(old or {}) if (old or {}).get(k) != cfg.get(k))
            raise InputError(
                f"{split_dir}: holds images rendered with other settings ({', '.join(diff)} differ); "
                "use another --out or --split, the same settings to resume, or --overwrite"
            )
        resume_ok = old == cfg  # with other settings nothing there can be trusted
    class_map = {str(oid): _object_class(o.cls).name for oid, o in enumerate(config.objects, start=1)}
    classes_path = root / "classes.json"
    if classes_path.is_file() and not overwrite:
        try:
            old_map = read_json(classes_path)
        except InputError:
            old_map = None
        if old_map != class_map and _dataset_has_images(root):
            raise InputError(
                f"{classes_path}: the dataset's other splits hold other objects ({old_map}); "
                "render every split with the same classes, or use --overwrite"
            )
    return _Target(root, split_dir, resume_ok, class_map)


def _write_dataset_files(t: _Target, config: RenderConfig, scenes: Sequence[_Scene]) -> None:
    """Settings, models and the class map first: the dataset is inspectable while rendering."""
    t.split_dir.mkdir(parents=True, exist_ok=True)
    write_json(t.split_dir / CONFIG_NAME, config.to_json(), sort_keys=True)
    (t.root / "models").mkdir(exist_ok=True)
    info = {}
    for s in scenes:
        with atomic_path(t.root / "models" / f"obj_{s.oid:06d}.ply") as tmp:
            s.mesh.export(tmp, file_type="ply")
        info[s.oid] = entry_for_mesh(s.mesh, s.cls.group())  # BOP symmetries of the object's group
    write_models_info(t.root / "models" / "models_info.json", info)
    write_json(t.root / "classes.json", t.class_map)


def _remove_stale_temporaries(t: _Target) -> int:
    """Delete the temporary files (``.NAME.*.tmp*``) a killed run left in the split and models."""
    removed = 0
    folders = [t.root / "models", t.split_dir]
    for scene in t.split_dir.iterdir() if t.split_dir.is_dir() else ():
        if scene.is_dir():
            folders += [scene] + [sub for sub in scene.iterdir() if sub.is_dir()]
    for folder in folders:
        for p in folder.glob(".*.tmp*") if folder.is_dir() else ():
            if p.is_file():
                p.unlink(missing_ok=True)
                removed += 1
    return removed


# --------------------------------------------------------------------------------------
# Rendering images (in this process or in each worker)


def _png(scene: Path, folder: str, im: int) -> Path:
    return scene / folder / f"{int(im):06d}.png"


class _ImageRenderer:
    """Renders chunks of images of a dataset and writes their files (one per process)."""

    def __init__(self, config: RenderConfig, split_dir: Path, scenes: Sequence[_Scene] | None = None) -> None:
        self.config = config
        self.split_dir = split_dir
        self.K = default_intrinsics(config.size, config.size, config.fov_deg)
        self.scenes = {s.oid: s for s in (scenes if scenes is not None else _scenes(config, self.K))}
        self.renderer = get_renderer(config.size, config.size)
        # PNGs are encoded and written by two threads while the next image renders.
        self.pool = ThreadPoolExecutor(max_workers=2, thread_name_prefix="sarr-viz-png")

    def _items(self, s: _Scene, im: int, rng: np.random.Generator) -> list[tuple[Any, np.ndarray, np.ndarray]]:
        """``(mesh, R, t)`` of the object and its occluders in image ``im``."""
        c = self.config
        R = s.rotations[im]
        if c.inplane_deg > 0:
            R = _rz(math.radians(rng.uniform(-c.inplane_deg, c.inplane_deg))) @ R
        items = [(s.mesh, R, np.array([0.0, 0.0, s.distance]))]
        from scipy.spatial.transform import Rotation

        for _ in range(int(rng.integers(0, c.occluders + 1)) if c.occluders else 0):
            occ = s.occluders[int(rng.integers(len(s.occluders)))]
            ang = rng.uniform(0, 2 * math.pi)
            off = rng.uniform(0.4, 1.1) * s.radius
            z = s.distance - s.radius * rng.uniform(1.3, 2.0)
            Ro = Rotation.random(random_state=int(rng.integers(2**31))).as_matrix()
            items.append((occ, Ro, np.array([off * math.cos(ang), off * math.sin(ang), z])))
        return items

    def _render_one(self, s: _Scene, im: int, scene_dir: Path, futures: list[Future]) -> tuple[dict, dict, dict, list[Path]]:
        """Render image ``im`` of scene ``s``, queue its files; its JSON records and paths."""
        c, r = self.config, self.renderer
        rng = np.random.default_rng([c.seed, s.oid, im])
        items = self._items(s, im, rng)
        if len(items) == 1:
            depth = r.render_depth(*items[0], self.K)
            mask = mask_visib = depth > 0
        else:
            depth, labels, each = r.render_labels(items, self.K)
            mask, mask_visib = each[0] > 0, labels == 0
        if c.depth_noise_mm > 0:
            noise = rng.normal(0.0, c.depth_noise_mm, depth.shape).astype(np.float32)
            depth = np.where(depth > 0, np.maximum(depth + noise, 1e-3), 0.0).astype(np.float32)
        paths = [_png(scene_dir, "depth", im), mask_path(scene_dir, "mask", im, 0), mask_path(scene_dir, "mask_visib", im, 0)]
        futures.append(self.pool.submit(write_depth, paths[0], depth, c.depth_scale, durable=False))
        futures.append(self.pool.submit(write_mask, paths[1], mask, durable=False))
        futures.append(self.pool.submit(write_mask, paths[2], mask_visib, durable=False))
        if c.gray:
            rgb = r.render_color([(m, Ri, ti, (1.0, 1.0, 1.0, 1.0)) for m, Ri, ti in items], self.K, light=2.0, ambient=0.1,
                                 background=(0, 0, 0))
            gray = np.rint(rgb[..., 0] * 0.299 + rgb[..., 1] * 0.587 + rgb[..., 2] * 0.114)
            paths.append(_png(scene_dir, "gray", im))
            futures.append(self.pool.submit(write_image, paths[3], np.clip(gray, 0, 255).astype(np.uint8), durable=False))
        R, t = items[0][1], items[0][2]
        gt = {"R": R, "t": t, "obj_id": s.oid}
        return gt, gt_info_from_masks(mask, mask_visib, depth), {"K": self.K, "depth_scale": c.depth_scale}, paths

    def render_chunk(self, oid: int, start: int, stop: int) -> list[tuple[int, dict, dict, dict, list[Path]]]:
        """Images ``start..stop-1`` of object ``oid``, written: ``(im, gt, gt_info, camera, paths)`` each."""
        s = self.scenes[oid]
        scene_dir = s.folder(self.split_dir)
        futures: list[Future] = []
        out = []
        try:
            for im in range(start, stop):
                gt, info, cam, paths = self._render_one(s, im, scene_dir, futures)
                out.append((im, gt, info, cam, paths))
        finally:
            _wait(futures)
        return out


def _wait(futures: list[Future]) -> None:
    """Wait for queued writes; re-raise the first failure."""
    try:
        for f in futures:
            f.result()
    finally:
        futures.clear()


_WORKER: _ImageRenderer | None = None


def _init_worker(config: RenderConfig, split_dir: Path, gl_threads: int) -> None:
    """A worker process: one renderer; Ctrl-C is the main process's to handle."""
    global _WORKER
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # Mesa's software rasteriser starts a thread per core in every process: share them.
    os.environ.setdefault("LP_NUM_THREADS", str(gl_threads))
    _WORKER = _ImageRenderer(config, split_dir)


def _worker_chunk(chunk: tuple[int, int, int]) -> list[tuple[int, dict, dict, dict, list[Path]]]:
    assert _WORKER is not None, "worker not initialised"
    return _WORKER.render_chunk(*chunk)


# --------------------------------------------------------------------------------------
# Records: JSON rewritten only once every image it lists is on disk


class _Records:
    """The JSON records of every scene; :meth:`checkpoint` makes the images listed durable
    and rewrites a scene's JSON in a background thread (in order, one at a time)."""

    def __init__(self, workers: int = 1) -> None:
        self.scenes: dict[Path, tuple[dict, dict, dict]] = {}
        self.pending: dict[Path, list[Path]] = {}
        self.writer = ThreadPoolExecutor(max_workers=1, thread_name_prefix="sarr-viz-json")
        # fsync waits on the disk, not the CPU: enough threads to keep up with every worker.
        self.syncer = ThreadPoolExecutor(max_workers=min(32, 4 * max(1, workers)), thread_name_prefix="sarr-viz-fsync")
        self.jobs: list[Future] = []

    def start(self, scene: Path, existing: tuple[dict, dict, dict]) -> None:
        self.scenes[scene] = existing
        self.pending[scene] = []

    def add(self, scene: Path, records: Iterable[tuple[int, dict, dict, dict, list[Path]]]) -> None:
        gt, info, cams = self.scenes[scene]
        for im, g, i, c, paths in records:
            gt[im], info[im], cams[im] = [g], [i], c
            self.pending[scene].extend(paths)

    def checkpoint(self, scene: Path) -> None:
        """Queue: fsync this scene's new images and their folders, then rewrite its JSON."""
        gt, info, cams = (dict(d) for d in self.scenes[scene])
        paths, self.pending[scene] = self.pending[scene], []
        _wait([j for j in self.jobs if j.done()])  # surface an earlier failure now
        self.jobs = [j for j in self.jobs if not j.done()]
        self.jobs.append(self.writer.submit(self._commit, scene, gt, info, cams, paths))

    def _commit(self, scene: Path, gt: dict, info: dict, cams: dict, paths: list[Path]) -> None:
        list(self.syncer.map(fsync_path, paths))
        list(self.syncer.map(fsync_path, sorted({p.parent for p in paths})))
        # Camera and info first: an image counts as done only once scene_gt lists it, too.
        write_scene_camera(scene / "scene_camera.json", cams)
        write_scene_gt_info(scene / "scene_gt_info.json", info)
        write_scene_gt(scene / "scene_gt.json", gt)

    def close(self) -> None:
        try:
            _wait(self.jobs)
        finally:
            self.writer.shutdown(wait=True)
            self.syncer.shutdown(wait=True)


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
        paths = [_png(scene, "depth", im), mask_path(scene, "mask", im, 0), mask_path(scene, "mask_visib", im, 0)]
        if gray:
            paths.append(_png(scene, "gray", im))
        if not all(p.is_file() for p in paths):
            break
        gt[im], inf[im], cam[im] = gt_raw[im], info[im], {"K": cams[im]["K"], "depth_scale": cams[im]["depth_scale"]}
    return gt, inf, cam


def _chunks(todo: Sequence[tuple[int, int, int]], workers: int) -> list[tuple[int, int, int]]:
    """``(oid, start, stop)`` pieces of the images to render, object by object, in order:
    small enough to keep ``workers`` busy to the end, large enough to amortise a call."""
    left = sum(stop - start for _, start, stop in todo)
    size = max(1, min(32, math.ceil(left / max(1, 4 * workers))))
    return [(oid, lo, min(stop, lo + size)) for oid, start, stop in todo for lo in range(start, stop, size)]


def default_workers(images: int, processes: int | None = None) -> int:
    """Rendering processes for ``images`` images: the free cores, at most one per
    :data:`IMAGES_PER_WORKER` images, at least 1 (``processes`` overrides the cores)."""
    free = processes if processes is not None else cpu_budget().free
    return max(1, min(int(free), math.ceil(images / IMAGES_PER_WORKER)))


def _results(config: RenderConfig, split_dir: Path, scenes: Sequence[_Scene], chunks: Sequence[tuple[int, int, int]],
             workers: int) -> Iterator[tuple[tuple[int, int, int], list]]:
    """``(chunk, records)`` for every chunk, in order: rendered here, or by ``workers`` spawned processes."""
    if workers <= 1:
        r = _ImageRenderer(config, split_dir, scenes)
        try:
            for ch in chunks:
                yield ch, r.render_chunk(*ch)
        finally:
            r.pool.shutdown(wait=True)
        return
    gl_threads = max(1, cpu_budget().cores // workers)
    ctx = multiprocessing.get_context("spawn")
    ex = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_init_worker, initargs=(config, split_dir, gl_threads))
    try:
        yield from zip(chunks, ex.map(_worker_chunk, chunks))
    except BrokenProcessPool as exc:
        raise RenderError(f"a rendering worker process died ({exc}); try --workers 1") from None
    finally:
        ex.shutdown(wait=True, cancel_futures=True)


def render_dataset(
    out: str | os.PathLike,
    config: RenderConfig,
    overwrite: bool = False,
    progress: bool = True,
    checkpoint_every: int = 200,
    workers: int = 0,
) -> RenderSummary:
    """Render a synthetic BOP dataset (resumable).

    Args:
        out: dataset root folder (created).
        config: what to render (see :class:`RenderConfig`).
        overwrite: allow different settings than a previous run in ``out`` (its images are
            re-rendered where they differ); without it such a folder is an error, unless it
            holds no finished image (a run that failed early).
        progress: show a tqdm progress bar.
        checkpoint_every: rewrite the JSON files after about this many images.
        workers: rendering processes (0: :func:`default_workers`); the output does not
            depend on it.

    Returns:
        :class:`RenderSummary` (images rendered now, skipped as already done, seconds of
        rendering, workers used).

    Raises:
        InputError: bad settings, a missing mesh file, or ``out`` holding a dataset rendered
            with other settings (all checked before anything is written).
        RenderError: offscreen rendering unavailable (says what to install).
    """
    import time

    from tqdm import tqdm

    config.validate()
    if isinstance(workers, bool) or int(workers) < 0:
        raise InputError(f"--workers must be >= 0 (0: from the free cores), got {workers}")
    target = _prepare_target(out, config, overwrite)
    scenes = _scenes(config, default_intrinsics(config.size, config.size, config.fov_deg))
    _check_depth_scale(config, scenes)
    _check_distance(config, scenes)
    target.root.mkdir(parents=True, exist_ok=True)
    _remove_stale_temporaries(target)
    _write_dataset_files(target, config, scenes)

    existing: dict[Path, tuple[dict, dict, dict]] = {}
    todo: list[tuple[int, int, int]] = []
    for s in scenes:
        d = s.folder(target.split_dir)
        for sub in ("depth", "mask", "mask_visib") + (("gray",) if config.gray else ()):
            (d / sub).mkdir(parents=True, exist_ok=True)
        existing[d] = _existing(d, config.n, config.gray) if target.resume_ok else ({}, {}, {})
        if len(existing[d][0]) < config.n:
            todo.append((s.oid, len(existing[d][0]), config.n))
    total = config.n * len(scenes)
    skipped = total - sum(stop - start for _, start, stop in todo)
    n_workers = int(workers) or default_workers(total - skipped)
    chunks = _chunks(todo, n_workers)
    n_workers = max(1, min(n_workers, len(chunks)))
    records = _Records(n_workers)
    for d, recs in existing.items():
        records.start(d, recs)
    t0 = time.perf_counter()
    bar = tqdm(total=total, initial=skipped, desc=f"render {target.root.name}", unit="img", disable=not progress, dynamic_ncols=True)
    try:
        rendered = _render_chunks(config, target, scenes, records, chunks, n_workers, checkpoint_every, bar)
    finally:
        bar.close()
        records.close()
    return RenderSummary(
        out=target.root, split_dir=target.split_dir, rendered=rendered, skipped=skipped, total=total,
        seconds=time.perf_counter() - t0, obj_ids={int(k): v for k, v in target.class_map.items()}, workers=n_workers,
    )


def _render_chunks(config: RenderConfig, target: _Target, scenes: Sequence[_Scene], records: _Records,
                   chunks: Sequence[tuple[int, int, int]], workers: int, checkpoint_every: int, bar: Any) -> int:
    """Render ``chunks``, adding their records in order and checkpointing each scene's JSON
    every ``checkpoint_every`` images, at its end, and (best effort) when interrupted."""
    rendered = since = 0
    current: Path | None = None
    try:
        for (oid, _, _), recs in _results(config, target.split_dir, scenes, chunks, workers):
            scene = target.split_dir / f"{oid:06d}"
            if current is not None and scene != current:
                records.checkpoint(current)
                since = 0
            current = scene
            records.add(scene, recs)
            rendered += len(recs)
            since += len(recs)
            bar.update(len(recs))
            if since >= checkpoint_every:
                records.checkpoint(scene)
                since = 0
    finally:
        if current is not None and since:
            records.checkpoint(current)  # what is complete stays done, even after Ctrl-C
    return rendered


def render_splits(
    out: str | os.PathLike,
    config: RenderConfig,
    val_n: int = 0,
    overwrite: bool = False,
    progress: bool = True,
    workers: int = 0,
) -> list[RenderSummary]:
    """``config``'s split and, with ``val_n > 0``, a ``val`` split of ``val_n`` images per
    object (seed + 1): every setting of both checked before either is rendered.

    Raises:
        InputError: as :func:`render_dataset`, or a negative ``val_n`` (naming ``--val-n``).
    """
    import dataclasses

    if isinstance(val_n, bool) or int(val_n) < 0:
        raise InputError(f"--val-n must be >= 0 images per object, got {val_n}")
    runs = [config]
    if val_n:
        if config.split == "val":
            raise InputError("--val-n renders a split named 'val': give the main split another --split name")
        runs.append(dataclasses.replace(config, n=int(val_n), split="val", seed=config.seed + 1))
    for c in runs:
        try:
            c.validate()
        except InputError as exc:
            if c is not config:
                raise InputError(str(exc).replace("--n ", "--val-n ", 1)) from None
            raise
    return [render_dataset(out, c, overwrite=overwrite, progress=progress, workers=workers) for c in runs]


def parse_group_list(groups: str | Sequence[str]) -> list[str]:
    """``"T,O,I,D6@0.1,0.2,0.3,Cinf"`` -> ``["group:T", "group:O", "group:I", "group:D6@0.1,0.2,0.3",
    "group:Cinf"]``: group specs (a bare ``I`` is the icosahedral group here), the three numbers
    of a frame (``@rx,ry,rz`` or ``@axis=x,y,z``) kept with their group; ``detect`` stays as it
    is (the group is detected from the object's mesh).

    Raises:
        InputError: a token that is no group spec, naming it.
    """
    toks = [t.strip() for t in groups.split(",")] if isinstance(groups, str) else [str(t).strip() for t in groups]
    specs = join_frames(toks)
    out = []
    for spec in specs:
        if spec.lower() == "detect":
            out.append("detect")
            continue
        text = spec if spec.lower().startswith("group:") else f"group:{spec}"
        _object_class(text)  # names the bad token
        out.append(text)
    return out


def _detected(mesh: str, units: str | None = None) -> str:
    """The class spec of a mesh's detected rotation group (``group:SPEC``), the mesh read in ``units``."""
    check_mesh_path(mesh)
    group: RotationGroup = detect_symmetry(to_mm(load_mesh(mesh), units, mesh)[0]).group
    return f"group:{group.spec()}"


def parse_objects(classes: Sequence[str] | str | None, meshes: Sequence[str] | None = None,
                  groups: Sequence[str] | str | None = None, units: str | None = None) -> list[ObjectSpec]:
    """Objects from class and group lists and optional mesh files (one per object).

    Args:
        classes: ``"II,III,IV"``, ``"tless:II,itodd:IX"``, kappa such as ``"1,1,6"`` (three
            numbers in a row are one kappa), or a list of those; None for none.
        meshes: mesh files, one per object (classes first, then groups), or None for the
            shipped glyphs.  Meshes without any class or group: each one's group is detected
            (:func:`~sarr_viz.geometry.detect.detect_symmetry`).
        groups: group specs (:func:`parse_group_list`: ``"T,O,I,D6,Cinf,Dinf"``); ``detect``
            takes the group of the object's mesh.
        units: the unit of every mesh's coordinates (``"mm"``, ``"cm"``, ``"m"``); None: mm,
            or guessed with a warning where implausible (:func:`~sarr_viz.geometry.mesh.mesh_units`).

    Raises:
        InputError: an unknown class, group or unit, a unit without meshes, a mesh count that
            does not match, nothing given.
    """
    if units is not None:
        mesh_units(np.zeros((1, 3)), units)  # an unknown unit: one line naming it
        if not meshes:
            raise InputError(f"--units {units} is the unit of the --mesh files: give --mesh")
    names = (split_class_list(classes) if isinstance(classes, str) else list(classes)) if classes else []
    for n in names:
        _object_class(n)
    names += parse_group_list(groups) if groups else []
    meshes = list(meshes or [])
    if meshes and not names:
        names = ["detect"] * len(meshes)
    if not names:
        raise InputError("no objects to render: give --classes, --groups or --mesh")
    if meshes and len(meshes) != len(names):
        raise InputError(f"give one mesh per object: {len(names)} classes and groups, {len(meshes)} meshes")
    if "detect" in names and not meshes:
        raise InputError("--groups detect finds the group of a mesh: give one --mesh per object")
    names = [_detected(meshes[i], units) if n == "detect" else n for i, n in enumerate(names)]
    return [ObjectSpec(n, meshes[i] if meshes else None, units=units) for i, n in enumerate(names)]
