"""What every figure shares: the Agg backend, sizes, output formats and a deterministic save.

Figures are built on :class:`matplotlib.figure.Figure` directly (no ``pyplot``, no global
figure manager, no display), so they work headless and leave no state behind.  Saving
strips everything that would make two runs differ: no dates, no software versions in the
PNG/PDF/SVG metadata, and a fixed ``svg.hashsalt`` for the ids inside an SVG.  Files are
written through :func:`sarr_viz.io.atomic.atomic_path`, so a failed run leaves no partial
file.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np

from ..errors import InputError
from ..io.atomic import atomic_path, check_writable
from ..io.bop import read_results

__all__ = [
    "FORMATS",
    "DEFAULT_DPI",
    "output_format",
    "check_output",
    "parse_size",
    "figure_size",
    "new_figure",
    "save_figure",
    "plot_style",
    "AXIS_COLORS",
    "AXIS_NAMES",
    "AXIS_SYMBOLS",
    "default_output",
    "read_table",
]

# Output formats by file extension (matplotlib's format names).
FORMATS = {"png": "png", "pdf": "pdf", "svg": "svg"}
DEFAULT_DPI = 150
# Metadata keys set to None are left out of the file: no date, no software version (PDF, SVG).
_METADATA = {
    "pdf": {"Creator": None, "Producer": None, "CreationDate": None, "ModDate": None},
    "svg": {"Creator": None, "Date": None, "Format": None, "Type": None},
}
# The paper's axis colours (x red, y green, z blue), used for alpha, beta, gamma curves.
AXIS_COLORS = ("#d62728", "#2ca02c", "#1f5fd6")
AXIS_NAMES = ("alpha", "beta", "gamma")
AXIS_SYMBOLS = (r"\alpha", r"\beta", r"\gamma")

_STYLE: dict[Any, Any] = {
    "svg.hashsalt": "sarr-viz",  # deterministic ids inside SVG files
    "svg.fonttype": "path",
    "pdf.fonttype": 42,
    "font.size": 9.0,
    "axes.titlesize": 9.5,
    "axes.labelsize": 9.0,
    "xtick.labelsize": 8.0,
    "ytick.labelsize": 8.0,
    "legend.fontsize": 8.0,
    "figure.titlesize": 11.0,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "path.simplify": False,
    "image.interpolation": "nearest",
}


@contextlib.contextmanager
def plot_style() -> Iterator[None]:
    """The project's matplotlib settings, applied only inside the ``with`` block."""
    import matplotlib

    with matplotlib.rc_context(_STYLE):
        yield


def output_format(path: str | os.PathLike) -> str:
    """The figure format named by a file's extension (``fig.png`` -> ``"png"``).

    Raises:
        InputError: the extension is missing or not one of png, pdf, svg.
    """
    ext = Path(path).suffix.lower().lstrip(".")
    if ext not in FORMATS:
        shown = f"extension {Path(path).suffix!r}" if ext else "no extension"
        raise InputError(f"{path}: unsupported figure format ({shown}); use .png, .pdf or .svg")
    return FORMATS[ext]


def check_output(path: str | os.PathLike) -> Path:
    """Validate an output path before any work is done: format and a writable folder.

    Returns:
        The path.

    Raises:
        InputError: unsupported extension, missing or unwritable folder, or a folder
            given as the file.
    """
    p = Path(path)
    output_format(p)
    if p.is_dir():
        raise InputError(f"cannot write {p}: it is a folder")
    check_writable(p)
    return p


_SIZE_RE = re.compile(r"^\s*([0-9]*\.?[0-9]+)\s*[x,X×]\s*([0-9]*\.?[0-9]+)\s*(px|in)?\s*$")


def parse_size(text: str | Sequence[float] | None, dpi: float, default: tuple[float, float]) -> tuple[float, float]:
    """A figure size in inches from ``"8x4"`` (inches), ``"1200x600px"`` (pixels at ``dpi``) or a pair.

    Raises:
        InputError: unparsable text, or a size that is not positive or absurdly large.
    """
    if text is None:
        return default
    if isinstance(text, str):
        m = _SIZE_RE.match(text)
        if not m:
            raise InputError(f"invalid figure size {text!r}; write WIDTHxHEIGHT in inches (8x4) or pixels (1200x600px)")
        w, h = float(m.group(1)), float(m.group(2))
        if m.group(3) == "px":
            w, h = w / dpi, h / dpi
    else:
        try:
            w, h = (float(v) for v in text)
        except (TypeError, ValueError):
            raise InputError(f"invalid figure size {text!r}; expected (width, height) in inches") from None
    if not (w > 0 and h > 0 and math.isfinite(w) and math.isfinite(h)):
        raise InputError(f"invalid figure size {text!r}: width and height must be positive")
    if w * dpi > 20000 or h * dpi > 20000:
        raise InputError(f"figure size {text!r} at {dpi:g} dpi exceeds 20000 pixels on a side")
    return (w, h)


def figure_size(size: tuple[float, float], dpi: float) -> tuple[int, int]:
    """The pixel size ``(width, height)`` a raster file gets for ``size`` inches at ``dpi``."""
    return int(round(size[0] * dpi)), int(round(size[1] * dpi))


def check_dpi(dpi: float) -> float:
    if not (isinstance(dpi, (int, float)) and math.isfinite(dpi) and 10 <= dpi <= 1200):
        raise InputError(f"invalid dpi {dpi!r}; choose a value between 10 and 1200")
    return float(dpi)


def new_figure(size: tuple[float, float], dpi: float = DEFAULT_DPI) -> Any:
    """A headless ``matplotlib.figure.Figure`` (Agg canvas, constrained layout)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Any, path: str | os.PathLike) -> Path:
    """Write a figure atomically and deterministically; the format follows the extension.

    The file has exactly the figure's size at the figure's dpi (no tight bounding box), so
    ``--size`` and ``--dpi`` give a predictable pixel size.  PNG files are 8-bit RGB (the
    figure is opaque, an alpha channel would only add bytes) with no text chunks.

    Returns:
        The path written.
    """
    p = check_output(path)
    fmt = output_format(p)
    with plot_style(), atomic_path(p) as tmp:
        if fmt == "png":
            from PIL import Image

            fig.canvas.draw()
            rgba = np.asarray(fig.canvas.buffer_rgba())
            Image.fromarray(np.ascontiguousarray(rgba[..., :3])).save(tmp, format="PNG", dpi=(fig.dpi, fig.dpi))
        else:
            fig.savefig(tmp, format=fmt, dpi=fig.dpi, metadata=_METADATA[fmt])
    return p


def default_output(kind: str, *parts: str) -> str:
    """A file name for a figure when ``--out`` is not given, e.g. ``sarr_grid_II_s_gamma.png``."""
    clean = [re.sub(r"[^A-Za-z0-9_.-]+", "-", p).strip("-") for p in parts if p]
    return "_".join(["sarr", kind, *clean]) + ".png"


def finite_range(values: np.ndarray) -> tuple[float, float]:
    """Min and max of the finite entries (0, 0 if none)."""
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return 0.0, 0.0
    return float(v.min()), float(v.max())


def read_table(path: str | os.PathLike, what: str = "results") -> Any:
    """A BOP results CSV (:func:`sarr_viz.io.bop.read_results`) that must hold rows.

    Raises:
        InputError: the reader's errors, or a file with a header but no rows.
    """
    table = read_results(path)
    if len(table) == 0:
        raise InputError(f"{path}: {what} file has a header but no rows")
    return table
