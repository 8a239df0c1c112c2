"""Reading a JSON file with errors a user can act on (one reader for every JSON input)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from ..errors import InputError

__all__ = ["read_json"]


def read_json(path: str | os.PathLike) -> Any:
    """Parse a JSON file.

    Raises:
        InputError: ``"FILE: no such file"``, ``"FILE: cannot read (...)"`` or
            ``"FILE:LINE: not valid JSON (...)"``.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{p}: no such file") from None
    except UnicodeDecodeError:
        raise InputError(f"{p}: not a text (UTF-8) JSON file") from None
    except OSError as exc:
        raise InputError(f"{p}: cannot read ({exc.strerror or exc})") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{p}:{exc.lineno}: not valid JSON ({exc.msg})") from None
