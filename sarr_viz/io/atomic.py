"""Atomic output: write to a temporary file beside the target, fsync, then rename.

A failed or interrupted run never leaves a partial output file: either the old file (or
none) or the complete new one is there.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import Iterator

from ..errors import InputError

__all__ = ["atomic_path", "atomic_write_text", "atomic_write_bytes", "check_writable", "fsync_path"]


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None, fsync: bool = True) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it replaces ``path`` atomically.

    The temporary file keeps the target's extension (matplotlib and imageio pick the
    format from it).  On any exception the temporary file is removed and ``path`` is
    left untouched.  ``fsync=False`` skips flushing the file and its folder to disk (still
    atomic for readers and after a killed process; a caller writing many files fsyncs them
    in one batch later, as ``render-dataset`` does).

    Raises:
        InputError: the target's folder does not exist or is not writable.
    """
    target = Path(path)
    folder = check_writable(target)
    ext = suffix if suffix is not None else target.suffix
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=f".tmp{ext}", dir=folder)
    os.close(fd)
    tmp = Path(tmp_name)
    # mkstemp makes a private (0600) file; outputs get the mode a plain open() would give.
    os.chmod(tmp, 0o666 & ~_umask())
    try:
        yield tmp
        if fsync:
            with open(tmp, "rb+") as fh:
                fh.flush()
                os.fsync(fh.fileno())
        os.replace(tmp, target)
        if fsync:
            with contextlib.suppress(OSError):
                fsync_path(folder)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def fsync_path(path: str | os.PathLike) -> None:
    """Flush a file's (or folder's) data and metadata to disk."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def check_writable(path: str | os.PathLike) -> Path:
    """The folder ``path`` would be written into; checked first so long work fails early.

    Raises:
        InputError: the folder does not exist or is not writable.
    """
    target = Path(path)
    folder = target.parent if str(target.parent) else Path(".")
    if not folder.is_dir():
        raise InputError(f"cannot write {target}: folder {folder} does not exist")
    if not os.access(folder, os.W_OK):
        raise InputError(f"cannot write {target}: folder {folder} is not writable")
    return folder


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_text(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding=encoding)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
