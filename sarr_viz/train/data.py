"""The BOP dataset loader and the paper's preprocessing (appendix C.1), as a torch ``Dataset``.

:class:`BopDataset` serves one ground-truth instance per item from a BOP split (real
T-LESS / ITODD, or one rendered by ``sarr-viz render-dataset``)::

    ds = BopDataset("data/glyphs", "train", size=64, min_visib=0.1, representation="sarr")
    item = ds[0]   # {"image": (1, 64, 64) float32, "target": (6,), "R": (3, 3) float64, ...}

Preprocessing of a depth instance (:class:`Preprocessing` holds the settings and the
statistics fitted on the training data, so validation and prediction repeat it exactly):

1. crop the bounding box of the object mask (``mask/``; ``mask_visib/`` where absent);
2. fill invalid depth inside the mask (0, or outside the depth range) with the mean depth of
   the visible, valid pixels (``mask_visib``);
3. optionally divide by the class's mean centre depth ``t_z`` (written in mm as
   ``d * t_mean / t_mean_class`` so the depth range keeps its units);
4. clamp to the depth range ``[lo, hi]`` mm (default: from the training instances'
   ``t_z`` and the models' diameters);
5. invert linearly, ``(hi - d) / (hi - lo)``: near is 1, far 0, and the masked-out
   background 0 (the farthest);
6. resize (bilinear, antialiased) and zero-pad to a ``size x size`` square keeping the aspect
   ratio;
7. standardise with the mean and std of the training patches (per scope: the statistics
   are those of whatever objects this dataset holds).

Steps 4-5 come before resizing, not after as the paper lists them, so that bilinear
resizing blends the object's edge with the background value of "far" and cannot
overshoot the range (the paper clamps after resizing for that reason).  Gray images
(``gray/``, or ``rgb/`` converted with ITU-R 601 weights) are cropped, masked, resize-padded
and standardised the same way.

Items are dicts of tensors: ``image (C, S, S) float32``, ``R (3, 3) float64`` (raw ground
truth), ``R_canonic (3, 3) float64``, ``t (3,) float64`` mm, ``kappa (3,) float64``
(``inf`` entries), ``class_index`` (into :attr:`BopDataset.classes`), ``obj_id``,
``scene_id``, ``im_id``, ``gt_idx`` (int64), ``visib_fract (float64)`` and, when a
representation is given, ``target (size,) float32``.

The trainer's seams: :class:`TrainData` (what the loop trains on), :func:`train_data_from_config`
(a ``TrainConfig`` -> ``TrainData``), :func:`build_data_for_checkpoint` (the loader
``predict`` runs over) and :class:`MemoryDataset` / :func:`cache_in_memory`.
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal, Mapping, Sequence

import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset

from ..errors import InputError
from ..groups import same_group
from ..io.bop_dataset import (
    SplitIndex,
    find_models_info,
    image_path,
    mask_path,
    read_depth,
    read_image,
    read_mask,
    read_models_info,
    read_split,
    resolve_split,
)
from ..mapping import ClassMap, GroupClass, ObjectClass, load_symmetry_map, resolve_object_class
from ..representations import get_representation
from ..sarr import canonicalize
from ..symmetry import SymmetryClass
from .checkpoint import class_from_record

__all__ = [
    "TrainData",
    "MemoryDataset",
    "cache_in_memory",
    "subset_objects",
    "build_data_for_checkpoint",
    "Preprocessing",
    "BopDataset",
    "resolve_class_map",
    "resize_pad",
    "holdout_split",
    "train_data_from_config",
    "predict_dataset_from_checkpoint",
]

Modality = Literal["depth", "gray"]
MaskKind = Literal["full", "visib"]


# --------------------------------------------------------------------------------------
# Settings + fitted statistics


@dataclass
class Preprocessing:
    """Preprocessing settings and the statistics fitted on training data (JSON-able).

    Attributes:
        size: output square size, pixels.
        modality: ``"depth"`` or ``"gray"``.
        mask: ``"full"`` (the object's silhouette, the paper) or ``"visib"`` (visible part).
        depth_range: ``(lo, hi)`` mm to clamp to; None until fitted (from ``t_z`` and diameters).
        divide_center_depth: divide depth by the class's mean centre depth (step 3).
        center_depth: obj_id -> mean ``t_z`` (mm) of its training instances.
        center_depth_all: mean ``t_z`` over all training instances (0 until fitted).
        standardize: subtract ``mean``, divide by ``std`` (step 7).
        mean, std: statistics of the training patches (before standardising).
        fitted: whether the statistics are set.
    """

    size: int = 64
    modality: Modality = "depth"
    mask: MaskKind = "full"
    depth_range: tuple[float, float] | None = None
    divide_center_depth: bool = False
    center_depth: dict[int, float] = field(default_factory=dict)
    center_depth_all: float = 0.0
    standardize: bool = True
    mean: float = 0.0
    std: float = 1.0
    fitted: bool = False

    def __post_init__(self) -> None:
        if int(self.size) < 4:
            raise InputError(f"input size must be at least 4 pixels, got {self.size}")
        if self.modality not in ("depth", "gray"):
            raise InputError(f"unknown modality {self.modality!r}; choose depth or gray")
        if self.mask not in ("full", "visib"):
            raise InputError(f"unknown mask {self.mask!r}; choose full or visib")
        if self.depth_range is not None:
            lo, hi = (float(v) for v in self.depth_range)
            if not (0 <= lo < hi and math.isfinite(hi)):
                raise InputError(f"depth range must be 0 <= lo < hi (mm), got {self.depth_range}")
            self.depth_range = (lo, hi)
        self.size = int(self.size)
        self.center_depth = {int(k): float(v) for k, v in self.center_depth.items()}

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["center_depth"] = {str(k): v for k, v in self.center_depth.items()}
        d["depth_range"] = list(self.depth_range) if self.depth_range is not None else None
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Preprocessing":
        known = {f for f in cls.__dataclass_fields__}
        extra = set(d) - known
        if extra:
            raise InputError(f"unknown preprocessing keys {sorted(extra)}; known: {sorted(known)}")
        kw = dict(d)
        if kw.get("depth_range") is not None:
            kw["depth_range"] = tuple(kw["depth_range"])
        return cls(**kw)


# --------------------------------------------------------------------------------------
# Class maps


def resolve_class_map(spec: Any, root: Path) -> tuple[dict[int, ObjectClass], str]:
    """obj_id -> class from a spec, and a description of where it came from.

    Args:
        spec: None or ``""`` (the dataset's own ``ROOT/classes.json``), ``"tless"`` / ``"itodd"``,
            a path to a JSON class map, a ``{obj_id: class, kappa or group spec}`` mapping, or a
            :class:`~sarr_viz.mapping.ClassMap`.
        root: the dataset root.

    Raises:
        InputError: no class map can be found or read.
    """
    if isinstance(spec, ClassMap):
        return dict(spec.table), spec.source
    if isinstance(spec, Mapping):
        table = {}
        for k, v in spec.items():
            if isinstance(v, (SymmetryClass, GroupClass)):
                table[int(k)] = v
            elif isinstance(v, Mapping) and "kappa" in v:  # a checkpoint's class record
                table[int(k)] = class_from_record(v)
            else:
                table.update(load_symmetry_map({k: v}, "class map"))
        return table, "class map"
    if spec is None or spec == "":
        p = root / "classes.json"
        if not p.is_file():
            raise InputError(
                f"{root}: no class map: the dataset has no classes.json; pass class_map='tless' or 'itodd' "
                "(or a JSON file mapping obj_id to a class name or kappa)"
            )
        cm = ClassMap.from_args(classes_file=p)
        return dict(cm.table), str(p)
    text = str(spec)
    if text.lower() in ("tless", "itodd"):
        cm = ClassMap.from_args(dataset=text)
    else:
        cm = ClassMap.from_args(classes_file=text)
    return dict(cm.table), cm.source


# --------------------------------------------------------------------------------------
# Image operations


def resize_pad(patch: np.ndarray, size: int) -> np.ndarray:
    """Resize an ``(h, w)`` patch so its longer side is ``size`` (bilinear, antialiased), then
    zero-pad it, centred, to ``(size, size)`` float32."""
    h, w = patch.shape
    out = np.zeros((size, size), np.float32)
    if h == 0 or w == 0:
        return out
    s = size / max(h, w)
    nh, nw = max(1, min(size, round(h * s))), max(1, min(size, round(w * s)))
    if (nh, nw) == (h, w):
        resized = patch.astype(np.float32)
    else:
        t = torch.from_numpy(np.ascontiguousarray(patch, dtype=np.float32))[None, None]
        resized = torch.nn.functional.interpolate(t, size=(nh, nw), mode="bilinear", align_corners=False,
                                                  antialias=nh < h or nw < w)[0, 0].numpy()
    y0, x0 = (size - nh) // 2, (size - nw) // 2
    out[y0 : y0 + nh, x0 : x0 + nw] = resized
    return out


def _bbox_slices(mask: np.ndarray) -> tuple[slice, slice] | None:
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(mask.any(axis=0))
    return slice(int(rows[0]), int(rows[-1]) + 1), slice(int(cols[0]), int(cols[-1]) + 1)


def holdout_split(index: SplitIndex, fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``(train_rows, val_rows)``: a random ``fraction`` of the *images* (all their
    instances) held out for validation, reproducible by ``seed``."""
    keys = index.scene_id.astype(np.int64) * 10_000_000 + index.im_id.astype(np.int64)
    uniq = np.unique(keys)
    rng = np.random.default_rng(seed)
    n_val = int(round(fraction * len(uniq)))
    if fraction > 0 and len(uniq) > 1:
        n_val = min(max(n_val, 1), len(uniq) - 1)
    val_keys = rng.choice(uniq, size=n_val, replace=False) if n_val else np.zeros(0, np.int64)
    is_val = np.isin(keys, val_keys)
    return np.flatnonzero(~is_val), np.flatnonzero(is_val)


# --------------------------------------------------------------------------------------
# The dataset


class BopDataset(Dataset):
    """Ground-truth instances of a BOP split, preprocessed (see the module notes).

    Args:
        path: dataset root (with ``split``) or a split folder.
        split: split name (``"train"``, ``"test_primesense"``...), None if ``path`` is a split.
        class_map: where object classes come from (see :func:`resolve_class_map`).
        objects: keep only these obj ids (the object scope).
        classes: keep only objects of these classes (names or kappa; the symmetry scope).
        min_visib: keep instances with ``visib_fract >= min_visib`` (needs scene_gt_info).
        tz_range: keep instances with ``lo < t_z < hi`` mm (the paper's ITODD filter).
        max_samples: keep at most this many instances (a seeded random subset; 0 = all).
        preprocessing: fitted settings (from training: validation, prediction); when given,
            ``size``/``modality``/``mask``/``depth_range``/``divide_center_depth``/``standardize``
            are ignored and nothing is fitted.
        size, modality, mask, depth_range, divide_center_depth, standardize: settings.
        representation: add ``target`` to each item (a name such as ``"trig|C"`` or a
            :class:`~sarr_viz.representations.Representation`).
        fit: fit the statistics on this dataset now (else call :meth:`fit`).
        stats_samples: instances used to fit mean and std.
        seed: seed of ``max_samples`` and the statistics sample.

    Raises:
        InputError: not BOP layout, an object id not in the class map (naming the
            ``scene_gt.json``), a filter that leaves nothing, missing ``scene_gt_info.json``
            with ``min_visib > 0``, missing models_info where the depth range is needed.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        split: str | None = None,
        *,
        class_map: Any = None,
        objects: Sequence[int] | None = None,
        classes: Sequence[Any] | None = None,
        min_visib: float = 0.0,
        tz_range: tuple[float, float] | None = None,
        max_samples: int = 0,
        preprocessing: Preprocessing | Mapping[str, Any] | None = None,
        size: int = 64,
        modality: Modality = "depth",
        mask: MaskKind = "full",
        depth_range: tuple[float, float] | None = None,
        divide_center_depth: bool = False,
        standardize: bool = True,
        representation: Any = None,
        fit: bool = True,
        stats_samples: int = 256,
        seed: int = 0,
    ) -> None:
        index = read_split(path, split)
        self.root, self.split_dir = index.root, index.split_dir
        self.class_table, self.class_source = resolve_class_map(class_map, self.root)
        keep = np.ones(len(index), bool)
        if objects:
            wanted = np.asarray([int(o) for o in objects])
            keep &= np.isin(index.obj_id, wanted)
        unknown = sorted(set(np.unique(index.obj_id[keep]).tolist()) - set(self.class_table))
        if unknown:
            row = int(np.flatnonzero(keep & (index.obj_id == unknown[0]))[0])
            where = index.scene_dir(row) / "scene_gt.json"
            known = ", ".join(str(k) for k in sorted(self.class_table))
            raise InputError(f"{where}: obj_id {unknown[0]} is not in the class map {self.class_source} (known ids: {known})")
        if classes:
            wanted_cls = [resolve_object_class(c) for c in classes]
            names = {c.name for c in wanted_cls}
            kappas = {c.kappa for c in wanted_cls if c.name.startswith("custom:")}
            ok_ids = [o for o, c in self.class_table.items() if c.name in names or c.kappa in kappas]
            keep &= np.isin(index.obj_id, np.asarray(ok_ids, dtype=np.int64))
        if min_visib > 0:
            if not index.has_info:
                missing = next(s / "scene_gt_info.json" for s in index.sources.values() if not (s / "scene_gt_info.json").is_file())
                raise InputError(f"{missing}: missing, but min_visib = {min_visib} needs the visible fractions")
            keep &= np.nan_to_num(index.visib_fract, nan=0.0) >= min_visib
        if tz_range is not None:
            lo, hi = tz_range
            keep &= (index.t[:, 2] > lo) & (index.t[:, 2] < hi)
        rows = np.flatnonzero(keep)
        if max_samples and len(rows) > max_samples:
            rows = np.sort(np.random.default_rng(seed).choice(rows, size=max_samples, replace=False))
        self.index = index.subset(rows)
        if preprocessing is None:
            preprocessing = Preprocessing(size=size, modality=modality, mask=mask, depth_range=depth_range,
                                          divide_center_depth=divide_center_depth, standardize=standardize)
            must_fit = fit
        else:
            if isinstance(preprocessing, Mapping):
                preprocessing = Preprocessing.from_dict(preprocessing)
            must_fit = False
        self.preprocessing: Preprocessing = preprocessing
        self.stats_samples = int(stats_samples)
        self.seed = int(seed)
        self._setup_labels()
        self.representation: Any = None
        self.targets: np.ndarray | None = None
        if representation is not None:
            self.set_representation(representation)
        if must_fit:
            self.fit()

    # -- labels --------------------------------------------------------------------------
    def _setup_labels(self) -> None:
        present = set(np.unique(self.index.obj_id).tolist())
        order: list[ObjectClass] = []
        for oid, c in self.class_table.items():
            if oid in present and c not in order:
                order.append(c)
        self.classes: tuple[ObjectClass, ...] = tuple(order)
        self.object_class: dict[int, ObjectClass] = {o: self.class_table[o] for o in sorted(present)}
        n = len(self.index)
        self.class_index = np.zeros(n, np.int64)
        self.kappa = np.full((n, 3), np.nan)  # nan rows: a group without a kappa
        self.R_canonic = self.index.R.astype(np.float64, copy=True)  # such a group has no canonic pose
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # known SO(3) failures warn once elsewhere
            for ci, c in enumerate(self.classes):
                ids = [o for o, cc in self.object_class.items() if cc == c]
                rows = np.isin(self.index.obj_id, ids)
                self.class_index[rows] = ci
                if rows.any() and c.kappa is not None:
                    self.kappa[rows] = c.kappa
                    self.R_canonic[rows] = canonicalize(self.index.R[rows], c.kappa)

    def set_representation(self, representation: Any) -> None:
        """Compute ``target`` for every instance with this representation (each object's class;
        harmonic bound to this dataset's classes)."""
        rep = get_representation(representation).bind(self.classes)
        targets = np.zeros((len(self.index), rep.size), np.float32)
        for ci, c in enumerate(self.classes):
            rows = self.class_index == ci
            if rows.any():
                targets[rows] = rep.encode(self.index.R[rows], c if rep.needs_symmetry else None)
        self.representation = rep
        self.targets = targets

    # -- fitting -------------------------------------------------------------------------
    def _models_info(self) -> dict[int, dict]:
        p = find_models_info(self.root)
        if p is None:
            raise InputError(
                f"{self.root}/models/models_info.json: missing; it is needed for the automatic depth range "
                "(give depth_range=(lo, hi) mm to do without)"
            )
        return read_models_info(p)

    def fit(self) -> Preprocessing:
        """Fit the statistics (centre depths, depth range, mean/std) on this dataset's instances."""
        if len(self.index) == 0:
            raise InputError(f"{self.split_dir}: no instances to fit the preprocessing on (check the filters)")
        pp = self.preprocessing
        tz = self.index.t[:, 2]
        pp.center_depth = {int(o): float(tz[self.index.obj_id == o].mean()) for o in np.unique(self.index.obj_id)}
        pp.center_depth_all = float(tz.mean())
        if pp.modality == "depth" and pp.depth_range is None:
            info = self._models_info()
            missing = [o for o in pp.center_depth if o not in info]
            if missing:
                raise InputError(f"{find_models_info(self.root)}: obj_id {missing[0]} has no entry (missing model)")
            diam = np.array([info[int(o)]["diameter"] for o in self.index.obj_id])
            z = tz * self._depth_scale_factor()
            lo = float(max(1.0, np.min(z - 0.6 * diam)))
            hi = float(np.max(z + 0.6 * diam))
            pp.depth_range = (math.floor(lo), math.ceil(hi))
        pp.mean, pp.std = 0.0, 1.0
        if pp.standardize:
            rng = np.random.default_rng(self.seed + 17)
            n = min(len(self.index), max(1, self.stats_samples))
            rows = np.sort(rng.choice(len(self.index), size=n, replace=False))
            patches = np.stack([self.patch(int(i), standardize=False) for i in rows])
            pp.mean = float(patches.mean())
            pp.std = float(max(patches.std(), 1e-6))
        pp.fitted = True
        return pp

    def _depth_scale_factor(self, rows: Any = slice(None)) -> np.ndarray:
        pp = self.preprocessing
        if not pp.divide_center_depth:
            return np.ones(len(self.index))[rows]
        mean_c = np.array([pp.center_depth.get(int(o), pp.center_depth_all) for o in self.index.obj_id])
        return (pp.center_depth_all / mean_c)[rows]

    # -- items ---------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.index)

    def _read(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, Path]:
        """``(image, mask, mask_visib, image_path)`` at full resolution, shapes checked."""
        idx = self.index
        scene = idx.scene_dir(i)
        im, gi = int(idx.im_id[i]), int(idx.gt_idx[i])
        pp = self.preprocessing
        if pp.modality == "depth":
            ipath = image_path(scene, "depth", im)
            img = read_depth(ipath, float(idx.depth_scale[i]))
        else:
            ipath = image_path(scene, "gray", im)
            if not ipath.is_file():
                ipath = image_path(scene, "rgb", im)
            img = read_image(ipath, gray=True)
        vpath = mask_path(scene, "mask_visib", im, gi)
        mv = read_mask(vpath)
        if mv.shape != img.shape[:2]:
            raise InputError(f"{ipath}: image is {img.shape[1]}x{img.shape[0]} but its mask {vpath.name} is {mv.shape[1]}x{mv.shape[0]}")
        mf = mv
        if pp.mask == "full":
            fpath = mask_path(scene, "mask", im, gi)
            if fpath.is_file():
                mf = read_mask(fpath)
                if mf.shape != mv.shape:
                    raise InputError(f"{fpath}: mask is {mf.shape[1]}x{mf.shape[0]} but {vpath.name} is {mv.shape[1]}x{mv.shape[0]}")
        return img, mf, mv, ipath

    def patch(self, i: int, standardize: bool = True) -> np.ndarray:
        """The preprocessed ``(size, size)`` float32 image of instance ``i`` (numpy)."""
        pp = self.preprocessing
        img, mf, mv, _ = self._read(i)
        box = _bbox_slices(mf) or _bbox_slices(mv)
        if box is None:  # nothing of the object is seen: an empty patch
            out = np.zeros((pp.size, pp.size), np.float32)
        else:
            img, mf, mv = img[box], mf[box], mv[box]
            if pp.modality == "depth":
                if pp.depth_range is None:
                    raise InputError("the depth range is not fitted: call fit() or pass depth_range")
                lo, hi = pp.depth_range
                scale = float(self._depth_scale_factor(i)) if pp.divide_center_depth else 1.0
                ok = (img > 0) & (img * scale >= lo) & (img * scale <= hi)
                seen = mv & ok
                fill = float(img[seen].mean()) if seen.any() else float(self.index.t[i, 2])
                d = np.where(ok, img, np.float32(fill)) * np.float32(scale)
                d = np.clip(d, lo, hi)
                patch = np.where(mf, (hi - d) / (hi - lo), 0.0).astype(np.float32)
            else:
                patch = np.where(mf, img, 0.0).astype(np.float32)
            out = resize_pad(patch, pp.size)
        if standardize and pp.standardize:
            out = (out - np.float32(pp.mean)) / np.float32(pp.std)
        return out

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        i = int(i)
        if not 0 <= i < len(self):
            raise IndexError(f"instance {i} out of range for {len(self)} instances")
        idx = self.index
        item = {
            "image": torch.from_numpy(self.patch(i))[None],
            "R": torch.from_numpy(idx.R[i].copy()),
            "R_canonic": torch.from_numpy(self.R_canonic[i].copy()),
            "t": torch.from_numpy(idx.t[i].copy()),
            "kappa": torch.from_numpy(self.kappa[i].copy()),
            "class_index": torch.tensor(int(self.class_index[i])),
            "obj_id": torch.tensor(int(idx.obj_id[i])),
            "scene_id": torch.tensor(int(idx.scene_id[i])),
            "im_id": torch.tensor(int(idx.im_id[i])),
            "gt_idx": torch.tensor(int(idx.gt_idx[i])),
            "visib_fract": torch.tensor(float(idx.visib_fract[i]), dtype=torch.float64),
        }
        if self.targets is not None:
            item["target"] = torch.from_numpy(self.targets[i].copy())
        return item

    # -- views ---------------------------------------------------------------------------
    def subset(self, rows: Sequence[int] | np.ndarray, preprocessing: Preprocessing | None = None) -> "BopDataset":
        """A dataset of some of these instances, sharing the class map (and, by default, the
        same :class:`Preprocessing` object)."""
        sub = BopDataset.__new__(BopDataset)
        sub.__dict__.update(self.__dict__)
        sub.index = self.index.subset(np.asarray(rows, dtype=np.int64))
        sub.preprocessing = preprocessing if preprocessing is not None else self.preprocessing
        sub._setup_labels()
        if self.representation is not None:
            sub.set_representation(self.representation)
        return sub

    def meta(self) -> dict[str, Any]:
        """What rebuilding the same inputs needs (stored in checkpoints)."""
        return {
            "dataset": str(self.root.resolve()),
            "split": self.split_dir.name,
            "class_map": self.class_source,
            "preprocessing": self.preprocessing.to_dict(),
            "in_channels": 1,
        }

    def __repr__(self) -> str:
        pp = self.preprocessing
        return (f"BopDataset({self.split_dir}, {len(self)} instances, {len(self.object_class)} objects, "
                f"classes {[c.short_name for c in self.classes]}, {pp.modality} {pp.size}x{pp.size})")


# --------------------------------------------------------------------------------------
# Trainer seams


@dataclass
class TrainData:
    """What the loop trains on.

    Attributes:
        train: dataset of sample dicts: ``image (C,H,W)``, ``R (3,3)``, ``obj_id``,
            ``scene_id``, ``im_id`` and optionally ``t (3,)`` mm.
        val: validation dataset (None: no validation; ``best`` then follows the train loss).
        classes: the symmetry classes trained on, in class-head order.
        object_class: obj_id -> class for every object in the data.
        in_channels: image channels.
        meta: what predicting needs to rebuild the same preprocessing (normalisation
            statistics, modality, input size, split names...); stored in checkpoints.
        source: a description for messages (the dataset path).
    """

    train: Dataset
    val: Dataset | None
    classes: tuple[ObjectClass, ...]
    object_class: Mapping[int, ObjectClass]
    in_channels: int = 1
    meta: dict[str, Any] = field(default_factory=dict)
    source: str = "<in memory>"

    @property
    def reads_files(self) -> bool:
        """Whether serving the training items reads and preprocesses files (data-loader
        workers help) rather than indexing tensors in memory."""
        return isinstance(self.train, BopDataset)


def dataset_len(ds: Dataset) -> int:
    """``len(ds)`` (torch types ``Dataset`` without ``__len__``; every dataset here has one)."""
    return len(ds)  # type: ignore[arg-type]


class MemoryDataset(Dataset):
    """Every item of a dataset, collated once into tensors and kept in memory.

    Exact only for deterministic items (no random augmentation in ``__getitem__``), which is
    what :class:`BopDataset` serves; it saves re-reading and re-preprocessing images every
    epoch (CPU training, the comparison's repeated runs).
    """

    def __init__(self, dataset: Dataset, batch_size: int = 256, progress: bool = False, desc: str = "cache") -> None:
        from torch.utils.data import default_collate
        from tqdm import tqdm

        n = dataset_len(dataset)
        parts: list[dict[str, Any]] = []
        for lo in tqdm(range(0, n, batch_size), desc=desc, disable=not progress, leave=False, unit="batch"):
            parts.append(default_collate([dataset[i] for i in range(lo, min(n, lo + batch_size))]))
        self.n = n
        self.items: dict[str, torch.Tensor] = {k: torch.cat([p[k] for p in parts]) for k in (parts[0] if parts else {})}
        self.source = dataset

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        return {k: v[i] for k, v in self.items.items()}

    def select(self, rows: np.ndarray) -> "MemoryDataset":
        """The items at ``rows`` (a bool mask or indices), in order, sharing nothing mutable."""
        sub = MemoryDataset.__new__(MemoryDataset)
        idx = torch.as_tensor(np.flatnonzero(rows) if np.asarray(rows).dtype == bool else np.asarray(rows), dtype=torch.long)
        sub.items = {k: v.index_select(0, idx) for k, v in self.items.items()}
        sub.n = int(len(idx))
        sub.source = self.source
        return sub


def _dataset_objects(ds: Dataset, keep: np.ndarray) -> Dataset:
    if isinstance(ds, MemoryDataset):
        return ds.select(np.isin(ds.items["obj_id"].numpy(), keep))
    if isinstance(ds, BopDataset):
        return ds.subset(np.flatnonzero(np.isin(ds.index.obj_id, keep)))
    raise InputError(f"cannot select objects of a {type(ds).__name__} (a BopDataset or MemoryDataset can)")


def subset_objects(data: TrainData, objects: Sequence[int]) -> TrainData:
    """``data`` restricted to some objects, with the same preprocessing (its statistics are not
    refitted) and the classes of those objects in the same order.

    Raises:
        InputError: no object left, or datasets whose objects cannot be selected.
    """
    keep = np.asarray(sorted(int(o) for o in objects), dtype=np.int64)
    object_class = {o: c for o, c in data.object_class.items() if o in set(keep.tolist())}
    if not object_class:
        raise InputError(f"{data.source}: none of the objects {keep.tolist()} is in the data")
    classes = tuple(c for c in data.classes if c in object_class.values())
    val = _dataset_objects(data.val, keep) if data.val is not None else None
    return TrainData(_dataset_objects(data.train, keep), val, classes, object_class, data.in_channels, dict(data.meta), data.source)


def cache_in_memory(data: TrainData, progress: bool = False) -> TrainData:
    """``data`` with its train and val datasets held in memory (:class:`MemoryDataset`)."""
    train = data.train if isinstance(data.train, MemoryDataset) else MemoryDataset(data.train, progress=progress, desc="cache train")
    val = data.val
    if val is not None and not isinstance(val, MemoryDataset):
        val = MemoryDataset(val, progress=progress, desc="cache val")
    return TrainData(train, val, data.classes, data.object_class, data.in_channels, data.meta, data.source)


def _split_exists(root: Path, split: str) -> bool:
    try:
        resolve_split(root, split)
        return True
    except InputError:
        return False


def _validation_split(cfg: Any, root: Path, train: BopDataset, common: Mapping[str, Any]) -> tuple[BopDataset, BopDataset | None]:
    """``(train, val)``: the ``val_split`` where it exists, else ``val_fraction`` of the training images."""
    if cfg.val_split and _split_exists(root, cfg.val_split):
        val = BopDataset(root, cfg.val_split, fit=False, preprocessing=train.preprocessing,
                         **{**common, "objects": sorted(train.object_class)})
        return train, val
    if cfg.val_split and cfg.val_split != "val":
        raise InputError(f"{root}/{cfg.val_split}: no such BOP split (use val_split='' to hold out val_fraction of {cfg.train_split})")
    if cfg.val_split:
        warnings.warn(f"{root} has no 'val' split: holding out {cfg.val_fraction:.0%} of the {cfg.train_split} images", stacklevel=3)
    if cfg.val_fraction <= 0:
        return train, None
    tr_rows, va_rows = holdout_split(train.index, cfg.val_fraction, cfg.seed)
    return train.subset(tr_rows), train.subset(va_rows)


def train_data_from_config(cfg: Any) -> TrainData:
    """The config's BOP dataset as :class:`TrainData`.

    Reads ``cfg.dataset``'s ``train_split`` (and ``val_split``; where that split does not
    exist, or ``val_split`` is ``""``, a ``val_fraction`` of the training images is held
    out), filters by ``objects`` / ``classes`` / ``min_visib`` / ``max_samples``, fits the
    preprocessing on the training instances and applies it to the validation ones.
    """
    if not cfg.dataset:
        raise InputError("no dataset: give --dataset DIR (a BOP dataset, e.g. made by `sarr-viz render-dataset`)")
    root, _ = resolve_split(cfg.dataset, cfg.train_split)
    common = dict(class_map=cfg.class_map or None, objects=tuple(cfg.objects) or None, classes=tuple(cfg.classes) or None,
                  min_visib=cfg.min_visib, size=cfg.input_size, modality=cfg.modality, seed=cfg.seed)
    train = BopDataset(root, cfg.train_split, max_samples=cfg.max_samples, fit=False, **common)
    if len(train) == 0:
        raise InputError(f"{train.split_dir}: no training instances left after the filters (objects, classes, min_visib)")
    train, val = _validation_split(cfg, root, train, common)
    train.fit()
    if val is not None:
        val.preprocessing = train.preprocessing
    meta = train.meta()
    meta.update({"train_split": cfg.train_split, "val_split": val.split_dir.name if val is not None else None,
                 "val_instances": len(val) if val is not None else 0})
    # Objects (and classes) of either split: a held-out image may show an object the training
    # images do not (validation would otherwise meet an object it has no class for).
    object_class = {**(val.object_class if val is not None else {}), **train.object_class}
    classes = tuple(dict.fromkeys(train.classes + (val.classes if val is not None else ())))
    return TrainData(train=train, val=val, classes=classes, object_class=dict(sorted(object_class.items())),
                     in_channels=1, meta=meta, source=str(train.split_dir))


def _checkpoint_dataset(ckpt: Mapping[str, Any], dataset: str | os.PathLike | None) -> Path:
    """The dataset to predict on: the one given, else the (resolved) one the checkpoint was trained on."""
    if dataset:
        return Path(dataset)
    meta = ckpt.get("data_meta") or {}
    path = meta.get("dataset") or (ckpt.get("config") or {}).get("dataset")
    if not path:
        raise InputError("the checkpoint names no dataset: give --dataset DIR")
    p = Path(path)
    if not p.is_absolute() and not p.is_dir():
        # Checkpoints before 0.1 stored the path as given (relative to where training ran).
        raise InputError(f"{ckpt.get('path', 'checkpoint')}: trained on {path}, a relative path not found from here; give --dataset DIR")
    return p


def _same_symmetry(a: ObjectClass, b: ObjectClass) -> bool:
    if a.kappa is not None and b.kappa is not None:
        return a.kappa == b.kappa
    return a.kappa is None and b.kappa is None and same_group(a.group(), b.group())


def _shown(c: ObjectClass) -> str:
    return f"{c.short_name} ({c.kappa_str if c.kappa is not None else c.group().type_name})"


def _warn_class_differences(root: Path, trained: Mapping[str, Any]) -> None:
    """Warn where the dataset's own class map gives an object another kappa than the checkpoint's."""
    try:
        table, source = resolve_class_map(None, root)
    except InputError:  # no classes.json: nothing to compare with
        return
    differ = []
    for key, rec in trained.items():
        c = class_from_record(rec)
        there = table.get(int(key))
        if there is not None and not _same_symmetry(there, c):
            differ.append(f"obj_id {int(key)} is {_shown(there)} there, {_shown(c)} in the checkpoint")
    if differ:
        more = f" and {len(differ) - 3} more" if len(differ) > 3 else ""
        warnings.warn(f"{source}: the dataset's classes differ from the checkpoint's: {'; '.join(differ[:3])}{more}; "
                      "predictions are decoded with the checkpoint's classes", UserWarning, stacklevel=3)


def predict_dataset_from_checkpoint(ckpt: Mapping[str, Any], dataset: str | os.PathLike | None, split: str) -> BopDataset:
    """The split to predict on, preprocessed exactly as the checkpoint's training data,
    restricted to the objects it was trained on (classes from the checkpoint).

    Warns (``UserWarning``) where the dataset's ``classes.json`` gives one of those objects
    another kappa than the checkpoint (a dataset whose object ids mean other objects).
    """
    meta = ckpt.get("data_meta") or {}
    root = _checkpoint_dataset(ckpt, dataset)
    if "preprocessing" not in meta:
        raise InputError(f"{ckpt.get('path', 'checkpoint')}: holds no preprocessing record (data_meta.preprocessing)")
    table = ckpt["object_class"]
    ds = BopDataset(root, split, class_map=dict(table), objects=[int(k) for k in table], min_visib=0.0,
                    preprocessing=Preprocessing.from_dict(meta["preprocessing"]))
    _warn_class_differences(ds.root, table)
    return ds


def build_data_for_checkpoint(
    ckpt: Mapping[str, Any], dataset: str | os.PathLike | None, split: str, batch_size: int, workers: int
) -> DataLoader:
    """A loader over ``split`` of ``dataset`` (default: the training dataset) with the
    checkpoint's preprocessing, restricted to the objects the checkpoint was trained on."""
    ds = predict_dataset_from_checkpoint(ckpt, dataset, split)
    return DataLoader(ds, batch_size=batch_size, shuffle=False, num_workers=workers)
