"""The trainer's typed configuration: defaults < config file (JSON or TOML) < command-line flags.

One flat dataclass, :class:`TrainConfig`; every field is a key of the config file and a
flag of ``sarr-viz train`` (``batch_size`` <-> ``--batch-size``).  Unknown keys, values of
the wrong type and out-of-range values raise :class:`~sarr_viz.errors.InputError` with one
line naming the file and key, before anything is loaded or trained.

Example ``run.toml``::

    dataset = "data/glyphs"
    representation = "trig|C"
    scope = "dataset"
    input_size = 64
    epochs = 10
    batch_size = 32
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Literal, Mapping

from ..errors import InputError
from ..io.jsonfile import read_json
from ..representations import get_representation

__all__ = ["TrainConfig", "load_config", "config_fields", "coerce_value", "Scope", "SCOPES"]

Scope = Literal["object", "symmetry", "dataset", "dataset*"]
SCOPES: tuple[str, ...] = ("object", "symmetry", "dataset", "dataset*")


@dataclass
class TrainConfig:
    """One training run.  Field docs are the ``--help`` text of the matching flags."""

    # -- data ------------------------------------------------------------------------
    dataset: str = field(default="", metadata={"help": "BOP dataset root (rendered by `sarr-viz render-dataset`, or real)"})
    train_split: str = field(default="train", metadata={"help": "split folder to train on"})
    val_split: str = field(default="val", metadata={"help": "split folder to validate on ('' = hold out val_fraction of the training split)"})
    val_fraction: float = field(default=0.1, metadata={"help": "fraction of training images held out when val_split is ''"})
    classes: tuple[str, ...] = field(default=(), metadata={"help": "symmetry classes to train on, e.g. I,II,III (default: all in the dataset)"})
    objects: tuple[int, ...] = field(default=(), metadata={"help": "object ids to train on (the object scope trains one network on these)"})
    class_map: str = field(default="", metadata={"help": "where object classes come from: tless, itodd, a JSON class map, or '' for the dataset's own"})
    modality: Literal["depth", "gray"] = field(default="depth", metadata={"help": "input images"})
    input_size: int = field(default=64, metadata={"help": "square network input in pixels (the paper: 384)"})
    min_visib: float = field(default=0.1, metadata={"help": "keep instances with at least this visible fraction"})
    max_samples: int = field(default=0, metadata={"help": "use at most this many training instances (0 = all)"})
    cache_data: bool = field(default=False, metadata={"help": "preprocess every sample once and keep it in memory (deterministic preprocessing only)"})
    # -- what to learn ---------------------------------------------------------------
    representation: str = field(default="sarr", metadata={"help": "sarr, euler, matrix, 6d, quaternion, trig or harmonic; add |C for the canonic form (trig|C), |min for the min-over-symmetries loss (matrix|min, 6d|min)"})
    scope: Scope = field(default="dataset", metadata={"help": "object, symmetry, dataset or dataset* (adds a symmetry-class head that picks kappa)"})
    class_heads: bool = field(default=False, metadata={"help": "one rotation output block per symmetry class instead of one shared (harmonic has one per class anyway)"})
    # -- model -----------------------------------------------------------------------
    backbone: str = field(default="resnet", metadata={"help": "backbone name (see sarr_viz.train.model.BACKBONES)"})
    width: int = field(default=32, metadata={"help": "channels of the first backbone stage"})
    depth: int = field(default=2, metadata={"help": "residual blocks per stage"})
    stages: int = field(default=4, metadata={"help": "backbone stages"})
    # -- optimisation (defaults: the paper, appendix C.2) ----------------------------
    epochs: int = field(default=40, metadata={"help": "training epochs"})
    batch_size: int = field(default=4, metadata={"help": "images per step (per process under torchrun)"})
    lr: float = field(default=6e-4, metadata={"help": "Adam learning rate"})
    weight_decay: float = field(default=0.0, metadata={"help": "Adam weight decay"})
    lr_factor: float = field(default=0.5, metadata={"help": "ReduceLROnPlateau factor"})
    lr_patience: int = field(default=2, metadata={"help": "ReduceLROnPlateau patience (epochs)"})
    lr_threshold: float = field(default=0.15, metadata={"help": "ReduceLROnPlateau relative threshold"})
    lr_cooldown: int = field(default=1, metadata={"help": "ReduceLROnPlateau cooldown (epochs)"})
    loss_reduction: Literal["sum", "mean"] = field(default="sum", metadata={"help": "reduction of the per-sample losses over a batch"})
    class_loss: Literal["focal", "ce"] = field(default="focal", metadata={"help": "loss of the symmetry-class head (dataset*)"})
    focal_gamma: float = field(default=2.0, metadata={"help": "focal loss gamma"})
    class_loss_weight: float = field(default=1.0, metadata={"help": "weight of the class loss (the paper: 1)"})
    seed: int = field(default=0, metadata={"help": "seed of weights, shuffling and augmentation"})
    max_nonfinite: int = field(default=10, metadata={"help": "stop after this many non-finite losses in a row (each is skipped)"})
    best_metric: Literal["ar_c", "ar_s"] = field(default="ar_c", metadata={"help": "validation figure that picks best.pt: ar_c (canonic ground truth; the paper) or ar_s (d_G: any group)"})
    # -- machinery -------------------------------------------------------------------
    device: Literal["auto", "cpu", "cuda"] = field(default="auto", metadata={"help": "auto: the GPU when CUDA is available"})
    amp: bool = field(default=False, metadata={"help": "mixed precision on CUDA (bfloat16 autocast)"})
    workers: int = field(default=-1, metadata={"help": "data-loader worker processes (-1 = auto: none for data in memory or under 4 free cores, else one per 4 free cores, at most 4)"})
    threads: int = field(default=0, metadata={"help": "torch CPU threads per process (0 = auto: the free cores, i.e. cores available less the load average, less the workers)"})
    out: str = field(default="runs/train", metadata={"help": "output folder: checkpoints, metrics.csv/jsonl, config.json"})
    checkpoint_every: int = field(default=0, metadata={"help": "also write the 'last' checkpoint every N steps (0 = at epoch ends)"})
    progress: bool = field(default=True, metadata={"help": "show a progress bar"})
    tensorboard: bool = field(default=True, metadata={"help": "also log to TensorBoard when it is installed"})

    # ------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {f.name: _jsonable(getattr(self, f.name)) for f in dataclasses.fields(self)}

    def replace(self, **changes: Any) -> "TrainConfig":
        cfg = dataclasses.replace(self, **{k: coerce_value(k, v) for k, v in changes.items()})
        return cfg

    def validate(self, source: str = "config") -> "TrainConfig":
        """Check ranges and cross-field rules; returns ``self``.  Raises InputError (one line)."""
        self._check_ranges(source)
        try:
            get_representation(self.representation)
        except InputError as exc:
            raise InputError(f"{source}: representation: {exc}") from None
        from .model import BACKBONES  # lazy: torch (the registry lives with the networks; a config loads without it)

        if self.backbone not in BACKBONES:
            raise self._bad(source, "backbone", f"unknown backbone; known: {', '.join(sorted(BACKBONES))}")
        if self.scope == "object" and not self.objects:
            raise InputError(f"{source}: scope 'object' trains one network per object: give objects (e.g. --objects 5)")
        if self.scope == "symmetry" and len(self.classes) != 1:
            raise InputError(
                f"{source}: scope 'symmetry' trains one network per symmetry class: give exactly one class "
                f"(e.g. --classes II), got {list(self.classes) or 'none'}"
            )
        return self

    def _bad(self, source: str, key: str, why: str) -> InputError:
        return InputError(f"{source}: {key} = {getattr(self, key)!r}: {why}")

    def _check_ranges(self, source: str) -> None:
        """The numeric bounds of the keys (one line naming the first one out of range)."""
        for keys, ok, why in (
            (("input_size", "width", "depth", "stages", "epochs", "batch_size", "max_nonfinite"), lambda v: v >= 1, "must be >= 1"),
            (("threads", "checkpoint_every", "max_samples", "lr_patience", "lr_cooldown"), lambda v: v >= 0, "must be >= 0"),
            (("workers",), lambda v: v >= -1, "must be >= 0 (or -1: auto)"),
            (("lr", "lr_factor"), lambda v: math.isfinite(v) and v > 0, "must be a positive number"),
            (("lr_factor",), lambda v: 0 < v < 1, "must be in (0, 1)"),
            (("val_fraction",), lambda v: 0.0 <= v < 1.0, "must be in [0, 1)"),
            (("min_visib",), lambda v: 0.0 <= v <= 1.0, "must be in [0, 1]"),
            (("lr_threshold", "weight_decay", "focal_gamma", "class_loss_weight"), lambda v: math.isfinite(v) and v >= 0, "must be >= 0"),
        ):
            for key in keys:
                if not ok(getattr(self, key)):
                    raise self._bad(source, key, why)

    @property
    def rep(self) -> Any:
        """The :class:`~sarr_viz.representations.Representation` this run learns."""
        return get_representation(self.representation)


def _jsonable(v: Any) -> Any:
    return list(v) if isinstance(v, tuple) else v


def config_fields() -> list[dataclasses.Field]:
    """The config keys in declaration order (for the CLI's flags)."""
    return list(dataclasses.fields(TrainConfig))


_HINTS: dict[str, Any] = {}


def _hint(key: str) -> Any:
    if not _HINTS:
        _HINTS.update(typing.get_type_hints(TrainConfig))
    return _HINTS[key]


def _unknown_key(key: str, source: str) -> InputError:
    names = [f.name for f in dataclasses.fields(TrainConfig)]
    close = difflib.get_close_matches(key, names, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return InputError(f"{source}: unknown config key {key!r}{hint}; known keys: {', '.join(names)}")


def coerce_value(key: str, value: Any, source: str = "config") -> Any:
    """Convert a file or flag value to the field's type; InputError naming ``key`` otherwise."""
    names = {f.name for f in dataclasses.fields(TrainConfig)}
    if key not in names:
        raise _unknown_key(key, source)
    hint = _hint(key)
    origin = typing.get_origin(hint)

    def fail(expected: str) -> InputError:
        return InputError(f"{source}: {key} = {value!r}: expected {expected}")

    if origin is Literal:
        choices = typing.get_args(hint)
        if value not in choices:
            raise fail("one of " + ", ".join(repr(c) for c in choices))
        return value
    if origin is tuple:
        return _coerce_list(value, typing.get_args(hint)[0], fail)
    convert = _SCALARS.get(hint)
    if convert is None:  # pragma: no cover - a new field type needs a converter
        raise AssertionError(f"unhandled config type {hint!r} for {key}")
    return convert(value, fail)


Fail = Callable[[str], InputError]


def _coerce_list(value: Any, item: type, fail: Fail) -> tuple:
    if isinstance(value, str):
        parts: list[Any] = [p.strip() for p in value.split(",") if p.strip()]
    elif isinstance(value, (list, tuple)):
        parts = list(value)
    else:
        raise fail(f"a list of {item.__name__}")
    try:
        return tuple(_as_int(p) for p in parts) if item is int else tuple(str(p).strip() for p in parts)
    except ValueError:
        raise fail(f"a comma-separated list of {item.__name__}") from None


def _coerce_bool(value: Any, fail: Fail) -> bool:
    if isinstance(value, bool):
        return value
    if isinstance(value, str) and value.strip().lower() in ("1", "true", "yes", "on", "0", "false", "no", "off"):
        return value.strip().lower() in ("1", "true", "yes", "on")
    raise fail("true or false")


def _coerce_int(value: Any, fail: Fail) -> int:
    try:
        return _as_int(value)
    except ValueError:
        raise fail("an integer") from None


def _coerce_float(value: Any, fail: Fail) -> float:
    if isinstance(value, bool):
        raise fail("a number")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise fail("a number") from None


def _coerce_str(value: Any, fail: Fail) -> str:
    if isinstance(value, (str, os.PathLike)):
        return str(value)
    raise fail("a string")


_SCALARS: dict[Any, Callable[[Any, Fail], Any]] = {bool: _coerce_bool, int: _coerce_int, float: _coerce_float, str: _coerce_str}


def _as_int(v: Any) -> int:
    if isinstance(v, bool):
        raise ValueError(v)
    if isinstance(v, int):
        return v
    if isinstance(v, float) and v.is_integer():
        return int(v)
    if isinstance(v, str):
        return int(v.strip())
    raise ValueError(v)


def _read_file(path: str | os.PathLike) -> dict[str, Any]:
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such config file")
    if p.suffix.lower() == ".toml":
        text = p.read_text(encoding="utf-8")
        try:
            import tomllib
        except ImportError:  # Python 3.10
            try:
                import tomli as tomllib  # type: ignore[no-redef]
            except ImportError:
                raise InputError(f"{p}: reading TOML needs Python 3.11 or `pip install tomli` (or use a .json config)") from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise InputError(f"{p}: not a TOML file ({exc})") from None
    elif p.suffix.lower() == ".json":
        data = read_json(p)
    else:
        raise InputError(f"{p}: config files are .toml or .json")
    if not isinstance(data, dict):
        raise InputError(f"{p}: expected a table/object of config keys")
    for k, v in data.items():
        if isinstance(v, dict):
            raise InputError(f"{p}: key {k!r} is a section; the config is flat (write e.g. batch_size = 32 at the top level)")
    return data


def load_config(
    path: str | os.PathLike | None = None,
    overrides: Mapping[str, Any] | None = None,
    base: TrainConfig | Mapping[str, Any] | None = None,
) -> TrainConfig:
    """Build and validate a config: ``base`` (defaults), then the file, then ``overrides``.

    Args:
        path: a ``.toml`` or ``.json`` file with flat keys, or None.
        overrides: key -> value (flags; strings are converted), None values ignored.
        base: a starting config or mapping (e.g. a preset) instead of the defaults.

    Raises:
        InputError: unknown key, bad value or failed validation (one line naming it).
    """
    if isinstance(base, TrainConfig):
        values = base.to_dict()
    else:
        values = TrainConfig().to_dict()
        for k, v in (base or {}).items():
            values[k] = coerce_value(k, v, "preset")
    source = "flags"
    if path is not None:
        source = str(path)
        for k, v in _read_file(path).items():
            values[k] = coerce_value(k, v, str(path))
    for k, v in (overrides or {}).items():
        if v is not None:
            values[k] = coerce_value(k, v, "flags")
    cfg = TrainConfig(**{k: coerce_value(k, v) for k, v in values.items()})
    return cfg.validate(source)
