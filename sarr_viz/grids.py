"""Rotation grids: T-LESS's T1, T2, T (SPEC §2), SO(3) Euler grids, random and custom grids.

A :class:`RotationGrid` holds Euler angles (intrinsic XYZ, radians) and, for structured
grids, the per-axis value lists.  Neighbours are found by rotation distance on the whole
grid (a KD-tree of the matrices), so they straddle every seam of the Euler parametrisation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Callable, Literal, Sequence

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from .errors import InputError
from .sarr import euler_to_matrix, matrix_to_euler

__all__ = [
    "RotationGrid",
    "tless_grid",
    "so3_grid",
    "random_so3",
    "euler_grid",
    "make_grid",
    "parse_euler_space",
    "rotation_pairs",
    "QuaternionIndex",
    "check_step",
    "SPACES",
    "STEP_RANGES",
]

SPACES = ("T", "T1", "T2", "so3", "random")

# Accepted grid steps (degrees, divisors of 360): the SO(3) grid has (360 / step)^3 poses,
# so 2 deg gives 5.8 million; T's gamma step gives 18 x 360 / step poses.
STEP_RANGES: dict[str, tuple[float, float]] = {"T": (0.5, 90.0), "so3": (2.0, 90.0)}
MAX_POSES = 6_000_000  # the most poses a custom or random grid may have (so3 at 2 deg: 5.8 M)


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
    _neighbour_cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)
    _derived_cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __len__(self) -> int:
        return int(self.euler.shape[0])

    @property
    def euler_deg(self) -> np.ndarray:
        return np.degrees(self.euler)

    @cached_property
    def matrices(self) -> np.ndarray:
        """``(N, 3, 3)`` rotations ``Rx(a) Ry(b) Rz(g)``."""
        return euler_to_matrix(self.euler)

    @property
    def step_deg(self) -> float | None:
        """The widest gap between consecutive values of any axis of a structured grid (deg).

        ``T``: 10 (alpha; gamma is 5), ``so3@10``: 10; None for an unstructured grid.
        """
        gaps = [float(np.degrees(np.max(np.diff(np.sort(a))))) for _, axes in self.blocks for a in axes if len(a) > 1]
        return max(gaps) if gaps else None

    def derived(self, kind: str, source: np.ndarray, make: Callable[[], Any]) -> Any:
        """``make()``, once per ``(kind, source)`` on this grid: a value computed from one of the
        grid's own arrays (such as its cached neighbour pairs) that every measurement repeats.

        The entry holds ``source`` itself, so a key (its ``id``) is never reused by another array
        while it is cached; the cache lives and dies with the grid.
        """
        key = (kind, id(source))
        hit = self._derived_cache.get(key)
        if hit is not None and hit[0] is source:
            return hit[1]
        value = make()
        self._derived_cache[key] = (source, value)
        return value

    @cached_property
    def distinct(self) -> np.ndarray:
        """``(N,)`` int64: for each pose, the first pose that is the same rotation (itself if none).

        The SO(3) Euler grid covers SO(3) twice (``(a, b, g) ~ (a + 180, 180 - b, g + 180)``)
        and collapses whole rows at gimbal lock; T has no duplicates.  Same rotation: the
        matrices agree to 1e-8 in every entry.
        """
        N = len(self)
        q = np.round(self.matrices.reshape(N, 9) * 1e8).astype(np.int64)
        keys = np.ascontiguousarray(q).view(np.dtype((np.void, q.dtype.itemsize * 9))).ravel()
        _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
        return first[inverse.reshape(-1)].astype(np.int64)

    def neighbours(self, radius_deg: float | None = None, k: int = 6) -> np.ndarray:
        """``(M, 2)`` index pairs ``i < j`` of distinct rotations close to each other, on the whole grid.

        Found by rotation angle, not by index, so pairs straddle every seam: alpha and gamma
        at 0/360 deg, the T1/T2 seam of ``T`` (alpha 355 -> 5 deg), beta across +-90 deg and
        the two Euler branches of the SO(3) grid.  Poses that are the same rotation appear
        once, as their :attr:`distinct` representative (the first of them).

        Args:
            radius_deg: pair rotations at most this far apart (degrees).  Default: the grid's
                :attr:`step_deg` (axis neighbours, and the seams, are exactly one step apart).
            k: for an unstructured grid (no step) without ``radius_deg``: each pose's ``k``
                nearest poses.

        Returns:
            ``(M, 2)`` int64 grid indices, each pair once, sorted.
        """
        key = (radius_deg, k)
        if key not in self._neighbour_cache:
            r = radius_deg if radius_deg is not None else self.step_deg
            local = self.index.pairs(r, k)
            self._neighbour_cache[key] = self.reps[local]  # reps is increasing: still sorted
        return self._neighbour_cache[key]

    @cached_property
    def reps(self) -> np.ndarray:
        """``(U,)`` int64: the poses that are their own :attr:`distinct` representative, increasing."""
        return np.flatnonzero(self.distinct == np.arange(len(self)))

    @cached_property
    def index(self) -> QuaternionIndex:
        """A :class:`QuaternionIndex` of the distinct rotations ``matrices[reps]``."""
        return QuaternionIndex(self.matrices[self.reps])


class QuaternionIndex:
    """Rotations indexed for look-ups by angle: a KD-tree on unit quaternions with both signs.

    ``|q1 - q2| = 2 sin(angle / 4)`` for the nearer sign, monotone in the rotation angle.

    Args:
        R: ``(U, 3, 3)`` rotations.
    """

    def __init__(self, R: np.ndarray) -> None:
        self.size = len(R)
        self.quats = Rotation.from_matrix(R).as_quat() if len(R) else np.zeros((0, 4))  # (x, y, z, w)
        self.tree = cKDTree(np.concatenate([self.quats, -self.quats]))

    def pairs(self, radius_deg: float | None, k: int = 6) -> np.ndarray:
        """``(M, 2)`` int64 pairs ``i < j`` at most ``radius_deg`` apart (None: each one's ``k`` nearest)."""
        U = self.size
        if U < 2:
            return np.zeros((0, 2), dtype=np.int64)
        if radius_deg is None:
            _, j = self.tree.query(self.quats, k=min(k + 1, U))  # the nearest is the rotation itself
            i = np.repeat(np.arange(U)[:, None], j.shape[1], axis=1)
            pairs = np.stack([i.ravel(), j.ravel() % U], axis=1)
        else:
            # Chordal radius of the angle, with slack for the rounding of exact one-step gaps.
            chord = 2.0 * math.sin(math.radians(min(float(radius_deg), 180.0)) / 4.0) * (1 + 1e-9) + 1e-12
            p = self.tree.query_pairs(chord, output_type="ndarray")
            same = p[(p[:, 0] < U) & (p[:, 1] < U)]  # the copy (-Q, -Q) repeats these pairs
            cross = p[(p[:, 0] < U) & (p[:, 1] >= U)] % U  # q_i near -q_j: found as (i, j+U) and (j, i+U)
            pairs = np.concatenate([same, cross])
        pairs = np.sort(pairs.astype(np.int64), axis=1)
        key = np.unique(pairs[:, 0] * U + pairs[:, 1])  # each pair once, sorted
        pairs = np.stack([key // U, key % U], axis=1)
        return pairs[pairs[:, 0] != pairs[:, 1]]

    def find_turned(self, g: np.ndarray, tol_rad: float = 2e-7) -> np.ndarray:
        """``(U,)`` int64: for each indexed ``R``, the index of the rotation ``R @ g`` (-1: none).

        ``R @ g`` is the quaternion product ``q_R q_g``, a fixed linear map of ``q_R``.
        """
        px, py, pz, pw = Rotation.from_matrix(g).as_quat()
        right = np.array([[pw, pz, -py, px], [-pz, pw, px, py], [py, -px, pw, pz], [-px, -py, -pz, pw]])
        d, j = self.tree.query(self.quats @ right.T, k=1, distance_upper_bound=tol_rad)
        return np.where(np.isfinite(d), j % max(self.size, 1), -1).astype(np.int64)


def rotation_pairs(R: np.ndarray, radius_deg: float | None, k: int = 6) -> np.ndarray:
    """``(M, 2)`` int64 pairs ``i < j`` of ``(N, 3, 3)`` rotations at most ``radius_deg`` apart
    (by angle); with ``radius_deg=None`` each rotation's ``k`` nearest others instead."""
    return QuaternionIndex(R).pairs(radius_deg, k)


def _product(axes: Sequence[np.ndarray]) -> np.ndarray:
    A, B, G = np.meshgrid(*axes, indexing="ij")
    return np.stack([A.ravel(), B.ravel(), G.ravel()], axis=1)


def check_step(space: str, step: float | None) -> float | None:
    """Validate a grid step for a space: the one rule ``check``, ``plot`` and ``serve`` share.

    Args:
        space: ``T``, ``T1``, ``T2`` (the step is T's gamma step) or ``so3``; other spaces
            have no step (custom grids give theirs per axis) and pass.
        step: degrees, or None for the space's default.

    Returns:
        ``step`` as a float (None stays None).

    Raises:
        InputError: one line naming the step and the accepted range, for a step that is not
            a divisor of 360 degrees within :data:`STEP_RANGES`.
    """
    if step is None:
        return None
    key = "so3" if space.strip().lower() in ("so3", "so(3)") else "T" if space.strip() in ("T", "T1", "T2") else None
    if key is None:
        return float(step)
    lo, hi = STEP_RANGES[key]
    ok = math.isfinite(step) and lo <= step <= hi and abs(360.0 / step - round(360.0 / step)) < 1e-9
    if not ok:
        what = "the SO(3) grid step" if key == "so3" else f"the {space.strip()} gamma step"
        raise InputError(
            f"grid step {step:g} deg is out of range: {what} must divide 360 and lie in [{lo:g}, {hi:g}] deg"
            + (" (the grid has (360/step)^3 poses)" if key == "so3" else "")
        )
    return float(step)


def _deg_range(start: float, stop: float, step: float) -> np.ndarray:
    if not (math.isfinite(step) and step > 0):
        raise InputError(f"grid step must be a positive number of degrees, got {step:g}")
    if not (math.isfinite(start) and math.isfinite(stop)):
        raise InputError(f"grid range {start:g}..{stop:g} deg must be finite")
    if (stop - start) / step > MAX_POSES:
        raise InputError(f"grid step {step:g} deg gives over {MAX_POSES:,} values on {start:g}..{stop:g} deg")
    # Values start, start + step, ... below stop (like range): ceil, with slack for float noise.
    n = int(math.ceil((stop - start) / step - 1e-9))
    return np.radians(start + step * np.arange(max(n, 0)))


def _structured(
    name: str, blocks_deg: list[tuple[np.ndarray, np.ndarray, np.ndarray]], periodic: tuple[bool, bool, bool]
) -> RotationGrid:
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
    check_step(part, gamma_step)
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
    check_step("so3", step)
    a = _deg_range(0.0, 360.0, step)
    b = _deg_range(-180.0, 180.0, step)
    return _structured(f"so3@{step:g}", [(a, b, a.copy())], (True, True, True))


def random_so3(n: int, seed: int = 0) -> RotationGrid:
    """``n`` uniformly random rotations (Haar measure), reproducible by ``seed``."""
    if not 1 <= n <= MAX_POSES:
        raise InputError(f"number of random rotations must lie in [1, {MAX_POSES:,}], got {n}")
    if not 0 <= seed <= 2**32 - 1:
        raise InputError(f"seed {seed} of a random grid must lie in [0, {2**32 - 1}]")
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
    count = math.prod(len(ax) for ax in axes)
    if count > MAX_POSES:
        raise InputError(f"custom grid {name!r} has {count:,} poses, over the {MAX_POSES:,} a grid may have")
    periodic = (bool(abs((alpha[1] - alpha[0]) - 360.0) < 1e-9), bool(abs((beta[1] - beta[0]) - 360.0) < 1e-9),
                bool(abs((gamma[1] - gamma[0]) - 360.0) < 1e-9))
    return _structured(name, [(axes[0], axes[1], axes[2])], periodic)


def make_grid(space: str = "T", step: float | None = None, n: int = 5000, seed: int = 0) -> RotationGrid:
    """A grid by name: ``T``, ``T1``, ``T2`` (step = gamma step, default 5), ``so3``
    (Euler grid, default step 10), ``random`` (``n`` samples) or a custom product
    ``euler:A0:A1:AS,B0:B1:BS,G0:G1:GS`` (degrees, stop exclusive)."""
    key = space.strip()
    low = key.lower()
    if key in ("T", "T1", "T2"):
        return tless_grid(key, gamma_step=5.0 if step is None else step)  # type: ignore[arg-type]
    if low in ("so3", "so(3)"):
        return so3_grid(10.0 if step is None else step)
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
