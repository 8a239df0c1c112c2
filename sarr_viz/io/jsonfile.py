"""JSON in and out: one reader with errors a user can act on, one sanitiser, one atomic writer."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from .atomic import atomic_write_text, read_input_bytes

__all__ = ["read_json", "to_jsonable", "write_json"]


def read_json(path: str | os.PathLike) -> Any:
    """Parse a JSON file.

    Raises:
        InputError: ``"FILE: no such file"``, ``"FILE: is a folder, not a file"``,
            ``"FILE: cannot read (...)"`` or ``"FILE:LINE: not valid JSON (...)"``.
    """
    p = Path(path)
    try:
        text = read_input_bytes(p).decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{p}: not a text (UTF-8) JSON file") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{p}:{exc.lineno}: not valid JSON ({exc.msg})") from None
    except RecursionError:
        raise InputError(f"{p}: JSON nested too deeply") from None


def to_jsonable(x: Any, digits: int | None = None) -> Any:
    """Any nest of dicts, lists, tuples, numpy arrays and scalars -> plain JSON values.

    The one sanitiser for every JSON output: numpy scalars and arrays become Python
    numbers and lists, tuples become lists, dict keys become strings, and non-finite
    floats (which JSON cannot hold) become ``None``.  With ``digits``, floats are rounded
    to that many decimals and ``-0.0`` becomes ``0.0``, so files are stable across runs.
    """
    if isinstance(x, dict):
        return {str(k): to_jsonable(v, digits) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [to_jsonable(v, digits) for v in x]
    if isinstance(x, np.ndarray):
        return to_jsonable(x.tolist(), digits)
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        v = float(x)
        if not math.isfinite(v):
            return None
        return v if digits is None else round(v, digits) + 0.0
    return x


def write_json(path: str | os.PathLike, obj: Any, indent: int | None = 2, digits: int | None = None,
               sort_keys: bool = False) -> None:
    """Write ``to_jsonable(obj)`` as JSON (with a final newline) atomically to ``path``."""
    text = json.dumps(to_jsonable(obj, digits), indent=indent, sort_keys=sort_keys)
    atomic_write_text(path, text + "\n")
