"""Training checkpoints: written atomically, complete enough to resume a run exactly.

A checkpoint (a ``torch.save`` dict, ``.pt``) holds the model, optimiser, scheduler and
AMP-scaler states, the python / numpy / torch (and CUDA) RNG states, the epoch, the
position inside the epoch and the global step, the run's config, the representation and
the model spec, the data normalisation and class list (what ``predict`` needs), and the
metric history.  Files are written through :func:`sarr_viz.io.atomic.atomic_path`
(temporary file beside the target, fsync, rename): a run killed while saving leaves the
previous checkpoint intact.

:func:`check_compatible` turns a checkpoint from another representation or model size into
one clear line before any training starts; :func:`model_from_checkpoint` rebuilds the
network, representation, classes and config a checkpoint was made with.
"""

from __future__ import annotations

import os
import random
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import torch

from ..errors import InputError
from ..io.atomic import atomic_path
from ..mapping import GroupClass, ObjectClass, resolve_object_class
from ..representations import Representation, get_representation
from ..symmetry import SymmetryClass, parse_kappa
from .config import TrainConfig, load_config
from .model import ModelSpec, PoseRegressor, build_model

__all__ = [
    "FORMAT",
    "VERSION",
    "save_checkpoint",
    "load_checkpoint",
    "check_compatible",
    "rng_state",
    "set_rng_state",
    "seed_everything",
    "class_to_record",
    "class_from_record",
    "model_from_checkpoint",
    "representation_from_checkpoint",
]

FORMAT = "sarr-viz-checkpoint"
VERSION = 1


def rng_state() -> dict[str, Any]:
    """The python, numpy and torch (CPU and CUDA) generator states."""
    state: dict[str, Any] = {
        "python": random.getstate(),
        "numpy": np.random.get_state(),
        "torch": torch.get_rng_state(),
    }
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: Mapping[str, Any]) -> None:
    """Restore what :func:`rng_state` captured."""
    random.setstate(state["python"])
    np.random.set_state(state["numpy"])
    torch.set_rng_state(state["torch"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def seed_everything(seed: int) -> None:
    """Seed python, numpy and torch (all devices)."""
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def save_checkpoint(path: str | os.PathLike, state: Mapping[str, Any]) -> Path:
    """Write ``state`` (plus format tags) atomically to ``path``; returns the path."""
    p = Path(path)
    payload = {"format": FORMAT, "version": VERSION, **state}
    with atomic_path(p) as tmp:
        torch.save(payload, tmp)
    return p


def load_checkpoint(path: str | os.PathLike, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """Read a checkpoint written by :func:`save_checkpoint`.

    Raises:
        InputError: missing file, not a torch file, or not a sarr-viz checkpoint.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such checkpoint")
    try:
        # The file holds numpy RNG states and plain python objects, so the full unpickler
        # is needed; only load checkpoints you (or this tool) wrote.
        data = torch.load(p, map_location=map_location, weights_only=False)
    except Exception as exc:  # torch raises many types for a bad file
        raise InputError(f"{p}: not a readable checkpoint ({type(exc).__name__}: {str(exc).splitlines()[0][:120]})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise InputError(f"{p}: not a sarr-viz training checkpoint")
    if int(data.get("version", 0)) > VERSION:
        raise InputError(f"{p}: checkpoint format version {data['version']} is newer than this sarr-viz ({VERSION})")
    data["path"] = str(p)
    return data


def check_compatible(ckpt: Mapping[str, Any], representation: str, model: Mapping[str, Any], what: str = "the config") -> None:
    """Refuse a checkpoint made for another representation or network size.

    Args:
        ckpt: from :func:`load_checkpoint`.
        representation: the label the run uses (``Representation.label``, e.g. ``"trig|C"``).
        model: the run's :class:`~sarr_viz.train.model.ModelSpec` as a dict.
        what: how to name the other side in the message.

    Raises:
        InputError: one line naming the checkpoint and the first difference.
    """
    where = ckpt.get("path", "checkpoint")
    theirs = ckpt.get("representation")
    if theirs != representation:
        raise InputError(f"{where}: checkpoint was trained with representation {theirs!r}, but {what} asks for {representation!r}")
    spec = ckpt.get("model_spec", {})
    for key, value in model.items():
        if spec.get(key) != value:
            raise InputError(
                f"{where}: checkpoint model has {key} = {spec.get(key)!r}, but {what} gives {key} = {value!r} "
                f"(a checkpoint only resumes the same network size)"
            )


def class_to_record(c: ObjectClass) -> dict[str, Any]:
    """A class as the JSON-able record checkpoints store (a group without a kappa: ``kappa``
    None and its ``group`` spec)."""
    rec = {"name": c.name, "kappa": c.kappa_str if c.kappa is not None else None, "space": c.space,
           "description": c.description, "object_ids": list(c.object_ids)}
    if isinstance(c, GroupClass):
        rec["group"] = c.spec
    return rec


def class_from_record(rec: Mapping[str, Any]) -> ObjectClass:
    """A class from a ``{"name", "kappa", ...}`` record: the shipped class of that name where
    its kappa agrees, else a class with the recorded fields (a group: from its spec)."""
    if rec.get("kappa") is None:
        return GroupClass(name=str(rec["name"]), spec=str(rec["group"]), space=str(rec.get("space", "so3")),
                          description=str(rec.get("description", "")), object_ids=tuple(rec.get("object_ids", ())))
    kappa = parse_kappa(str(rec["kappa"]))
    name = str(rec.get("name", ""))
    try:
        shipped = resolve_object_class(name)
        if shipped.kappa == kappa and shipped.name == name:
            return shipped
    except Exception:  # a custom or unknown name: keep the record as it is
        pass
    return SymmetryClass(name=name or f"custom:{rec['kappa']}", kappa=kappa, space=str(rec.get("space", "so3")),
                         description=str(rec.get("description", "")), object_ids=tuple(rec.get("object_ids", ())))


def representation_from_checkpoint(ckpt: Mapping[str, Any]) -> Representation:
    """The checkpoint's representation, with the output blocks it was trained with (harmonic).

    Raises:
        InputError: the checkpoint was trained with other module settings of the representation
            (harmonic's C1 columns: a checkpoint from before issue 23 has two, where the recorded
            model's output size says so), naming the setting to change.
    """
    rep = get_representation(ckpt["representation"])
    blocks = ckpt.get("representation_blocks") or ()
    rep = Representation(rep.name, rep.form, tuple((str(n), str(g)) for n, g in blocks)) if blocks else rep
    _check_settings(ckpt, rep)
    return rep


def _check_settings(ckpt: Mapping[str, Any], rep: Representation) -> None:
    """The representation's module settings now against those the checkpoint was trained with."""
    where = ckpt.get("path", "checkpoint")
    saved = ckpt.get("representation_settings")
    if saved is None and rep.settings and rep.blocks:  # written before settings were recorded
        out_dim = int((ckpt.get("model_spec") or {}).get("out_dim", rep.size))
        if out_dim != rep.size and rep.settings.get("harmonic_c1_columns") == 3:
            saved = {**rep.settings, "harmonic_c1_columns": 2}  # the only setting there was: C1's two columns
    for key, value in (saved or {}).items():
        if rep.settings.get(key) != value:
            raise InputError(
                f"{where}: trained with {key} = {value}, today {rep.settings.get(key)}; set "
                f"sarr_viz.harmonic.C1_COLUMNS = {value} before loading it (Python), or train again")


def model_from_checkpoint(ckpt: Mapping[str, Any]) -> tuple[PoseRegressor, Any, tuple[ObjectClass, ...], dict[int, ObjectClass], TrainConfig]:
    """Rebuild ``(model, representation, classes, object_class, config)`` from a checkpoint.

    Raises:
        InputError: the weights do not fit the recorded model.
    """
    cfg = load_config(base=ckpt["config"])
    model = build_model(ModelSpec(**ckpt["model_spec"]))
    try:
        model.load_state_dict(ckpt["model"])
    except RuntimeError as exc:
        raise InputError(f"{ckpt.get('path', 'checkpoint')}: weights do not fit the recorded model ({str(exc).splitlines()[0]})") from None
    classes = tuple(class_from_record(c) for c in ckpt["classes"])
    object_class = {int(k): class_from_record(v) for k, v in ckpt["object_class"].items()}
    return model, representation_from_checkpoint(ckpt), classes, object_class, cfg
