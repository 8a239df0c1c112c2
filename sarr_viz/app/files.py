"""Which files the explorer may read: an allow-list, and checks on uploads from the browser.

The browser can name a file (a results CSV, a class map, a mesh) only inside the allowed
roots (``--data-root``, the shipped assets folder) or as one of the files given on the
command line (``--mesh``).  Paths are resolved (symlinks and ``..`` included) before the
check, so ``../../etc/passwd`` or a link pointing out of a root is refused.  Uploaded
meshes are size-capped, their names sanitised, and parsed with trimesh before use.
"""

from __future__ import annotations

import os
import re
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from ..errors import InputError
from ..geometry import load_mesh, surface_centroid
from ..geometry.mesh import decimate, to_mm

__all__ = [
    "FileAccess",
    "MAX_UPLOAD_BYTES",
    "MESH_SUFFIXES",
    "UploadedMesh",
    "check_upload",
    "format_mib",
    "load_uploaded_mesh",
]

# A CAD model of a few 100k faces is a few MiB; 32 MiB leaves room without letting a
# browser fill the server's memory (viser's websocket limit is 50 MiB per message).
MAX_UPLOAD_BYTES = 32 * 1024 * 1024
_MIB = 1024 * 1024


def format_mib(n_bytes: int) -> str:
    """A size in binary megabytes, as every upload message writes it: ``"32 MiB"``, ``"40.2 MiB"``."""
    mib = n_bytes / _MIB
    return f"{mib:.0f} MiB" if abs(mib - round(mib)) < 0.05 else f"{mib:.1f} MiB"
# Formats trimesh reads on its own (no extra packages needed).
MESH_SUFFIXES = (".ply", ".obj", ".stl", ".off", ".glb", ".gltf")


@dataclass
class FileAccess:
    """The allow-list of readable paths.

    Attributes:
        roots: folders whose files (recursively) may be read; the first is where relative
            paths typed in the browser are resolved (``--data-root``).
        files: single files that may be read (``--mesh`` arguments).
    """

    roots: list[Path] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)

    @classmethod
    def build(
        cls,
        data_root: str | os.PathLike | None = None,
        extra_roots: Iterable[str | os.PathLike] = (),
        files: Iterable[str | os.PathLike] = (),
    ) -> "FileAccess":
        """Resolve and check the roots (they must exist) and the single files."""
        roots: list[Path] = []
        if data_root is not None:
            root = Path(data_root).expanduser()
            if not root.is_dir():
                raise InputError(f"--data-root {data_root}: not a folder")
            roots.append(root.resolve())
        for r in extra_roots:
            p = Path(r)
            if p.is_dir():
                roots.append(p.resolve())
        singles: list[Path] = []
        for f in files:
            p = Path(f).expanduser()
            if p.is_dir():
                raise InputError(f"--mesh {f}: is a folder, not a mesh file")
            if not p.is_file():
                raise InputError(f"--mesh {f}: no such file")
            singles.append(p.resolve())
        return cls(roots, singles)

    @property
    def data_root(self) -> Path | None:
        return self.roots[0] if self.roots else None

    def resolve(self, user_path: str | os.PathLike, kind: str = "file") -> Path:
        """Turn a path typed in the browser into an allowed, existing file.

        Relative paths are taken relative to the data root.  Raises :class:`InputError`
        naming the path when it is empty, outside every allowed root, or missing.
        """
        text, resolved = self._absolute(user_path, kind)
        if not self.allowed(resolved):
            raise InputError(
                f"{kind} {text!r} is outside the readable folders ({self.describe()}); "
                "start the server with --data-root DIR to read files there"
            )
        if resolved.is_dir():
            raise InputError(f"{kind} {text!r} is a folder, not a file{self._where(text, resolved)}")
        if not resolved.is_file():
            raise InputError(f"{kind} {text!r}: no such file{self._where(text, resolved)}")
        return resolved

    def _where(self, text: str, resolved: Path) -> str:
        """Where a relative path was looked for (empty for an absolute one)."""
        if Path(text).expanduser().is_absolute():
            return ""
        return f" (looked for {resolved}: relative paths start at the data root {self.data_root})"

    def _absolute(self, user_path: str | os.PathLike, kind: str) -> tuple[str, Path]:
        """The typed text and its resolved absolute path (relative to the data root)."""
        text = str(user_path).strip()
        if not text:
            raise InputError(f"no {kind} path given")
        if "\x00" in text:
            raise InputError(f"{kind} path {text!r} contains a NUL byte")
        p = Path(text).expanduser()
        if not p.is_absolute():
            if self.data_root is None:
                raise InputError(f"{kind} {text!r}: relative paths need --data-root (none was given)")
            p = self.data_root / p
        return text, p.resolve()

    def allowed(self, resolved: Path) -> bool:
        """Whether an already resolved path lies in a root or is a listed file."""
        if resolved in self.files:
            return True
        return any(resolved == r or resolved.is_relative_to(r) for r in self.roots)

    def describe(self) -> str:
        parts = [str(r) for r in self.roots] + [str(f) for f in self.files]
        return ", ".join(parts) if parts else "none"

    def resolve_dir(self, user_path: str | os.PathLike, kind: str = "folder") -> Path:
        """Like :meth:`resolve` for a folder (e.g. a BOP ``models`` directory)."""
        text, resolved = self._absolute(user_path, kind)
        if not any(resolved == r or resolved.is_relative_to(r) for r in self.roots):
            raise InputError(f"{kind} {text!r} is outside the readable folders ({self.describe()})")
        if not resolved.is_dir():
            raise InputError(f"{kind} {text!r}: not a folder{self._where(text, resolved)}")
        return resolved


_SAFE_NAME = re.compile(r"[^A-Za-z0-9._-]+")


def check_upload(
    name: str,
    content: bytes,
    max_bytes: int = MAX_UPLOAD_BYTES,
    suffixes: Sequence[str] = MESH_SUFFIXES,
) -> str:
    """Validate an uploaded file's name and size; return a safe base name.

    Raises:
        InputError: empty or oversized content, or a suffix not in ``suffixes``.
    """
    base = Path(str(name).replace("\\", "/")).name
    safe = _SAFE_NAME.sub("_", base).lstrip(".") or "upload"
    suffix = Path(safe).suffix.lower()
    if suffix not in suffixes:
        raise InputError(f"upload {base!r}: unsupported file type {suffix or '(none)'}; use one of {', '.join(suffixes)}")
    size = len(content)
    if size == 0:
        raise InputError(f"upload {base!r} is empty")
    if size > max_bytes:
        raise InputError(f"upload {base!r} is {format_mib(size)}; the limit is {format_mib(max_bytes)}")
    return safe


@dataclass(frozen=True)
class UploadedMesh:
    """An uploaded mesh, checked and parsed.

    Attributes:
        name: the sanitised file name.
        mesh: ``trimesh.Trimesh`` in mm, centred (its surface centroid at the origin).
        display: the same, decimated for drawing (at most ``max_faces`` faces).
        offset_mm: ``(3,)`` where the centroid was before centring (the mesh was moved by
            ``-offset_mm``); zeros when it was already centred.
        units: the unit the upload was read in (:class:`sarr_viz.geometry.mesh.UnitChoice`:
            mm, or guessed with a warning when its diameter is implausible in mm).
    """

    name: str
    mesh: Any
    display: Any
    offset_mm: np.ndarray
    units: Any = None

    @property
    def recentred(self) -> bool:
        """Whether centring moved the mesh by more than a micrometre."""
        return bool(np.linalg.norm(self.offset_mm) > 1e-3)


def load_uploaded_mesh(name: str, content: bytes, max_faces: int | None = 20000, max_bytes: int = MAX_UPLOAD_BYTES) -> UploadedMesh:
    """Check and parse an uploaded mesh with :func:`sarr_viz.geometry.load_mesh`, then centre it.

    The bytes are written to a private temporary folder (removed afterwards) so that the
    one mesh loader the project has does the parsing and validation.

    Returns:
        :class:`UploadedMesh` (full mesh for symmetry detection, decimated one for drawing).
    """
    safe = check_upload(name, content, max_bytes)
    with tempfile.TemporaryDirectory(prefix="sarr-viz-upload-") as tmp:
        path = Path(tmp) / safe
        path.write_bytes(content)
        try:
            mesh = load_mesh(path)
        except InputError as exc:
            # The temporary path means nothing to the user: name the upload instead.
            raise InputError(str(exc).replace(str(path), f"upload {safe}")) from None
    mesh, units = to_mm(mesh, None, f"upload {safe}")
    offset = np.asarray(surface_centroid(mesh), dtype=np.float64)
    mesh.apply_translation(-offset)
    display = decimate(mesh, max_faces) if max_faces is not None and len(mesh.faces) > max_faces else mesh
    return UploadedMesh(safe, mesh, display, offset, units)
