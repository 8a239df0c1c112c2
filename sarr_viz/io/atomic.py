"""Files in and out: atomic output, checked input.

Output goes to a temporary file beside the target, is fsynced, then renamed over it: a
failed or interrupted run never leaves a partial output file (either the old file, or
none, or the complete new one is there).  A target that exists and is not a regular file
(a character device such as ``/dev/null``, a FIFO, ``/dev/stdout``) is never renamed over:
the complete output is written into it in place, once the work has succeeded.  Folders,
block devices and sockets are refused.

Input is read through :func:`read_input_bytes`, whose errors name the file and say what is
wrong (missing, a folder, unreadable).
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import stat
import sys
import tempfile
from pathlib import Path
from typing import Iterator, Literal

from ..errors import InputError

__all__ = ["atomic_path", "atomic_write_text", "atomic_write_bytes", "check_writable", "fsync_path", "read_input_bytes"]

TargetKind = Literal["file", "special", "stream"]

# Paths that name an already open file descriptor of this process: written through that
# descriptor (at its current position), never reopened or truncated.
_STREAM_RE = re.compile(r"^/(?:dev/(?:fd/(\d+)|(stdout|stderr))|proc/self/fd/(\d+))$")
_STREAM_FDS = {"stdout": 1, "stderr": 2}


def _stream_fd(target: Path) -> int | None:
    m = _STREAM_RE.match(str(target))
    if not m:
        return None
    if m.group(2):
        return _STREAM_FDS[m.group(2)]
    return int(m.group(1) or m.group(3))


def _target_kind(target: Path) -> TargetKind:
    """How ``target`` is written: replaced atomically, written in place, or through an fd.

    Raises:
        InputError: the target is a folder, a block device or a socket.
    """
    if _stream_fd(target) is not None:
        return "stream"
    try:
        st = os.stat(target)
    except FileNotFoundError:
        return "file"
    except OSError as exc:
        raise InputError(f"cannot write {target}: {exc.strerror or exc}") from None
    if stat.S_ISDIR(st.st_mode):
        raise InputError(f"cannot write {target}: it is a folder (give a file name)")
    if stat.S_ISREG(st.st_mode):
        return "file"
    if stat.S_ISCHR(st.st_mode) or stat.S_ISFIFO(st.st_mode):
        return "special"
    what = "block device" if stat.S_ISBLK(st.st_mode) else "socket" if stat.S_ISSOCK(st.st_mode) else "special file"
    raise InputError(f"cannot write {target}: it is a {what}, not a file")


def _real_target(target: Path) -> Path:
    """A symbolic link is followed, so the link stays and the file it names is replaced."""
    return Path(os.path.realpath(target)) if target.is_symlink() else target


def check_writable(path: str | os.PathLike) -> Path:
    """The folder ``path`` would be written into; checked first so long work fails early.

    A target that is a device, FIFO or open stream (``/dev/null``, ``/dev/stdout``) is
    accepted as it is (it will be written in place).  Otherwise the folder must exist and
    accept a new file: a probe file is created and removed there (this catches ``/proc``
    and read-only mounts, which ``os.access`` does not).

    Returns:
        The folder the temporary file goes into.

    Raises:
        InputError: the target is a folder (or a block device or socket), its folder does not
            exist, or no file can be created there.
    """
    target = Path(path)
    kind = _target_kind(target)
    folder = _folder_for(target, kind)
    if kind == "file":
        real = _real_target(target)
        try:
            fd, probe = tempfile.mkstemp(prefix=f".{real.name}.", suffix=".probe", dir=folder)
        except OSError as exc:
            raise InputError(_refused(target, folder, exc)) from None
        os.close(fd)
        os.unlink(probe)
    return folder


def _folder_for(target: Path, kind: TargetKind) -> Path:
    """The folder of :func:`check_writable`, with every check but the probe file."""
    if kind == "stream":
        try:
            os.fstat(_stream_fd(target))  # type: ignore[arg-type]
        except OSError:
            raise InputError(f"cannot write {target}: that file descriptor is not open") from None
        return Path(tempfile.gettempdir())
    if kind == "special":
        if not os.access(target, os.W_OK):
            raise InputError(f"cannot write {target}: permission denied")
        return Path(tempfile.gettempdir())
    real = _real_target(target)
    folder = real.parent if str(real.parent) else Path(".")
    if not folder.is_dir():
        raise InputError(f"cannot write {target}: folder {folder} does not exist")
    if not os.access(folder, os.W_OK):
        raise InputError(f"cannot write {target}: folder {folder} is not writable")
    return folder


def _refused(target: Path, folder: Path, exc: OSError) -> str:
    return f"cannot write {target}: folder {folder} does not accept new files ({exc.strerror or exc})"


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None, fsync: bool = True) -> Iterator[Path]:
    """Yield a temporary path; on success its content becomes ``path``.

    A regular (or new) target is replaced atomically by renaming the temporary file, which
    lies beside it.  A device, FIFO or open stream (``/dev/null``, ``/dev/stdout``) gets the
    complete content written in place instead (the temporary file then lies in the system's
    temporary folder).  The temporary file keeps the target's extension (matplotlib and
    imageio pick the format from it).  On any exception the temporary file is removed and
    ``path`` is left untouched.  ``fsync=False`` skips flushing the file and its folder to
    disk (still atomic for readers and after a killed process; a caller writing many files
    fsyncs them in one batch later with :func:`fsync_path`, as ``render-dataset`` does).

    Raises:
        InputError: see :func:`check_writable`; also an operating-system error while
            putting the finished file in place (no space left, ...), naming the target.
    """
    target = Path(path)
    kind = _target_kind(target)
    # The checks of check_writable; its probe file is the temporary file itself here (one
    # file made per write, not two: render-dataset writes thousands).
    folder = _folder_for(target, kind)
    real = _real_target(target) if kind == "file" else target
    ext = suffix if suffix is not None else target.suffix
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=f".{real.name}.", suffix=f".tmp{ext}", dir=folder)
    except OSError as exc:
        raise InputError(_refused(target, folder, exc) if kind == "file" else f"cannot write {target}: {exc.strerror or exc}") from None
    os.close(fd)
    tmp = Path(tmp_name)
    # mkstemp makes a private (0600) file; outputs get the mode a plain open() would give.
    os.chmod(tmp, 0o666 & ~_umask())
    try:
        yield tmp  # an error of the caller's writing propagates as it is (the CLI prints one line)
        try:
            if kind == "file":
                _replace(tmp, real, folder, fsync)
            else:
                _write_in_place(tmp, target)
        except OSError as exc:
            raise InputError(f"cannot write {target}: {exc.strerror or exc}") from None
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def _replace(tmp: Path, real: Path, folder: Path, fsync: bool = True) -> None:
    if fsync:
        fsync_path(tmp)
    os.replace(tmp, real)
    if fsync:
        with contextlib.suppress(OSError):
            fsync_path(folder)


def fsync_path(path: str | os.PathLike) -> None:
    """Flush a file's (or folder's) data and metadata to disk."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _write_in_place(tmp: Path, target: Path) -> None:
    """Copy the finished temporary file into a device, FIFO or open descriptor."""
    fd = _stream_fd(target)
    with open(tmp, "rb") as src:
        if fd is None:
            with open(target, "wb") as dst:
                shutil.copyfileobj(src, dst)
            return
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        while chunk := src.read(1 << 20):
            view = memoryview(chunk)
            while view:
                view = view[os.write(fd, view) :]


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


def read_input_bytes(path: str | os.PathLike) -> bytes:
    """The bytes of an input file (a regular file, a FIFO or ``/dev/stdin`` alike).

    Raises:
        InputError: ``"FILE: no such file"``, ``"FILE: is a folder, not a file"`` or
            ``"FILE: cannot read (reason)"`` (permissions, I/O errors such as ``/proc/self/mem``).
    """
    p = Path(path)
    try:
        with open(p, "rb") as fh:
            return fh.read()
    except FileNotFoundError:
        raise InputError(f"{p}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{p}: is a folder, not a file") from None
    except OSError as exc:
        raise InputError(f"{p}: cannot read ({exc.strerror or exc})") from None
