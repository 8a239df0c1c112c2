"""Rotation grids: T-LESS's T1, T2, T (SPEC §2), SO(3) Euler grids, random and custom grids.

A :class:`RotationGrid` holds Euler angles (intrinsic XYZ, radians) and, for structured
grids, the per-axis value lists, so neighbours along each axis can be found by index
arithmetic (with wrap-around on periodic axes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal, Sequence

import numpy as np

from .errors import InputError

__all__ = [
    "RotationGrid",
    "tless_grid",
    "so3_grid",
    "random_so3",
    "euler_grid",
    "make_grid",
    "parse_euler_space",
    "SPACES",
]

SPACES = ("T", "T1", "T2", "so3", "random")


@dataclass
class RotationGrid:
    """Rotations on a grid in Euler-angle space.

    Attributes:
        name: e.g. ``"T"``, ``"so3@10"``, ``"random(1000)"``.
        euler: ``(N, 3)`` intrinsic XYZ angles in radians.
        axes: for structured grids, the angle values of each axis (radians), such that
            ``euler`` is their Cartesian product in C order (one ``blocks`` entry each).
        periodic: whether each axis wraps around (spans 360 degrees).
        blocks: structured grids made of several products (``T = T1 ∪ T2``) list each
            product's ``(start_row, axes)``.
    """

    name: str
    euler: np.ndarray
    periodic: tuple[bool, bool, bool] = (False, False, False)
    blocks: list[tuple[int, tuple[np.ndarray, np.ndarray, np.ndarray]]] = field(default_factory=list)

    def __len__(self) -> int:
        return int(self.euler.shape[0])

    @property
    def euler_deg(self) -> np.ndarray:
        return np.degrees(self.euler)

    @cached_property
    def matrices(self) -> np.ndarray:
        """``(N, 3, 3)`` rotations ``Rx(a) Ry(b) Rz(g)``."""
        from .sarr import euler_to_matrix

        return euler_to_matrix(self.euler)

    def neighbours(self) -> np.ndarray:
        """``(M, 2)`` index pairs of grid neighbours along each axis (structured grids only).

        Periodic axes wrap (so pairs straddle 0/360 degrees); random grids have none.
        """
        pairs = []
        for start, axes in self.blocks:
            shape = tuple(len(a) for a in axes)
            idx = np.arange(int(np.prod(shape))).reshape(shape) + start
            for ax in range(3):
                n = shape[ax]
                if n < 2:
                    continue
                a = idx
                b = np.roll(idx, -1, axis=ax)
                if not self.periodic[ax]:
                    sl = [slice(None)] * 3
                    sl[ax] = slice(0, n - 1)
                    a, b = a[tuple(sl)], b[tuple(sl)]
                pairs.append(np.stack([a.ravel(), b.ravel()], axis=1))
        if not pairs:
            return np.zeros((0, 2), dtype=np.int64)
        return np.concatenate(pairs)


def _product(axes: Sequence[np.ndarray]) -> np.ndarray:
    A, B, G = np.meshgrid(*axes, indexing="ij")
    return np.stack([A.ravel(), B.ravel(), G.ravel()], axis=1)


def _deg_range(start: float, stop: float, step: float) -> np.ndarray:
    if step <= 0:
        raise InputError(f"grid step must be positive, got {step}")
    # Values start, start + step, ... below stop (like range): ceil, with slack for float noise.
    n = int(math.ceil((stop - start) / step - 1e-9))
    return np.radians(start + step * np.arange(max(n, 0)))


def _structured(name: str, blocks_deg: list[tuple[np.ndarray, np.ndarray, np.ndarray]], periodic) -> RotationGrid:
    blocks = []
    eulers = []
    start = 0
    for axes in blocks_deg:
        blocks.append((start, axes))
        e = _product(axes)
        eulers.append(e)
        start += len(e)
    return RotationGrid(name, np.concatenate(eulers), periodic=periodic, blocks=blocks)


def tless_grid(part: Literal["T", "T1", "T2"] = "T", gamma_step: float = 5.0) -> RotationGrid:
    """T-LESS's training view sphere (SPEC §2).

    ``T1``: alpha in {5, 15, ..., 85} deg, beta 0, gamma in {0, 5, ..., 355} deg (648);
    ``T2``: alpha in {275, ..., 355} deg, same beta, gamma; ``T = T1 ∪ T2`` (1296).
    """
    gam = _deg_range(0.0, 360.0, gamma_step)
    beta = np.zeros(1)
    t1 = (_deg_range(5.0, 95.0, 10.0), beta, gam)
    t2 = (_deg_range(275.0, 365.0, 10.0), beta, gam)
    parts = {"T1": [t1], "T2": [t2], "T": [t1, t2]}
    if part not in parts:
        raise InputError(f"unknown T-LESS space {part!r}; choose T, T1 or T2")
    return _structured(part, parts[part], (False, False, True))


def so3_grid(step: float = 10.0) -> RotationGrid:
    """Euler grid over SO(3): alpha, gamma in [0, 360), beta in [-180, 180), at ``step`` deg.

    A full cube in Euler space (it covers SO(3) twice: ``(a, b, g) ~ (a+180, 180-b, g+180)``),
    so 10 deg gives 36^3 = 46,656 poses and 5 deg gives 373,248.  It contains the singular
    poses alpha = 90 deg and beta = +-90 deg exactly.
    """
    if step <= 0 or 360.0 / step != round(360.0 / step):
        raise InputError(f"SO(3) grid step must divide 360 degrees, got {step}")
    a = _deg_range(0.0, 360.0, step)
    b = _deg_range(-180.0, 180.0, step)
    return _structured(f"so3@{step:g}", [(a, b, a.copy())], (True, True, True))


def random_so3(n: int, seed: int = 0) -> RotationGrid:
    """``n`` uniformly random rotations (Haar measure), reproducible by ``seed``."""
    from scipy.spatial.transform import Rotation

    from .sarr import matrix_to_euler

    if n < 1:
        raise InputError(f"number of random rotations must be >= 1, got {n}")
    R = Rotation.random(n, random_state=seed).as_matrix()
    grid = RotationGrid(f"random({n})", matrix_to_euler(R))
    grid.__dict__["matrices"] = R
    return grid


def euler_grid(
    alpha: tuple[float, float, float] = (0.0, 360.0, 10.0),
    beta: tuple[float, float, float] = (0.0, 1.0, 10.0),
    gamma: tuple[float, float, float] = (0.0, 360.0, 10.0),
    name: str = "custom",
) -> RotationGrid:
    """A custom product grid: each axis ``(start, stop, step)`` in degrees, stop exclusive."""
    axes = tuple(_deg_range(*r) for r in (alpha, beta, gamma))
    for label, ax in zip("alpha beta gamma".split(), axes):
        if len(ax) == 0:
            raise InputError(f"custom grid: the {label} range is empty")
    periodic = tuple(bool(abs((r[1] - r[0]) - 360.0) < 1e-9) for r in (alpha, beta, gamma))
    return _structured(name, [axes], periodic)  # type: ignore[arg-type]


def make_grid(space: str = "T", step: float | None = None, n: int = 5000, seed: int = 0) -> RotationGrid:
    """A grid by name: ``T``, ``T1``, ``T2`` (step = gamma step, default 5), ``so3``
    (Euler grid, default step 10), ``random`` (``n`` samples) or a custom product
    ``euler:A0:A1:AS,B0:B1:BS,G0:G1:GS`` (degrees, stop exclusive)."""
    key = space.strip()
    low = key.lower()
    if key in ("T", "T1", "T2"):
        return tless_grid(key, gamma_step=step or 5.0)  # type: ignore[arg-type]
    if low in ("so3", "so(3)"):
        return so3_grid(step or 10.0)
    if low == "random":
        return random_so3(n, seed)
    if low.startswith("euler:"):
        return parse_euler_space(key)
    raise InputError(
        f"unknown rotation space {space!r}; choose one of {', '.join(SPACES)} or "
        "euler:A0:A1:AS,B0:B1:BS,G0:G1:GS (degrees, stop exclusive)"
    )


def parse_euler_space(text: str) -> RotationGrid:
    """``"euler:0:90:5,0:1:1,0:360:5"`` -> :func:`euler_grid` with those (start, stop, step)
    ranges in degrees for alpha, beta, gamma (stop exclusive)."""
    body = text.split(":", 1)[1] if ":" in text else text
    parts = body.split(",")
    if len(parts) != 3:
        raise InputError(f"custom space {text!r}: needs three ranges start:stop:step (alpha, beta, gamma)")
    ranges = []
    for label, part in zip(("alpha", "beta", "gamma"), parts):
        nums = part.split(":")
        try:
            vals = tuple(float(v) for v in nums)
        except ValueError:
            raise InputError(f"custom space {text!r}: {label} range {part!r} is not start:stop:step numbers") from None
        if len(vals) != 3:
            raise InputError(f"custom space {text!r}: {label} range {part!r} needs start:stop:step")
        ranges.append(vals)
    return euler_grid(ranges[0], ranges[1], ranges[2], name=text)
