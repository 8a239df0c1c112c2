"""Measure where a representation holds: the properties P1-P4 (SPEC §4) and P6 (SPEC §9) on a rotation grid.

``check(sym, space)`` measures SARR, ``check(sym, space, representation="harmonic")`` the
harmonic embedding of SPEC §9 for any rotation group; :func:`measure` does the same for any
representation given as a :class:`Subject` (an encoder, a decoder to rotations and ``d_G``).
At every grid pose ``R``:

* **P1** equivalence: ``d_G(R, canonicalize(R))`` (degrees).
* **P2** uniqueness: ``|encode(R @ g) - encode(R)|`` for the elements ``g`` of ``G`` (sampled for
  a continuous group), and for every pair of grid poses that are visually identical to each
  other (``d_G = 0``: found with a KD-tree, not by canonicalizing).
* **P3** idempotence: ``angle(canonicalize(canonicalize(R)), canonicalize(R))`` (degrees).
* **P4** continuity: a local Lipschitz estimate ``|encode(R) - encode(R')| / d_G(R, R')`` over
  the grid's neighbours (found by rotation distance on the whole grid, so pairs straddle
  every seam: alpha and gamma at 0/360 deg, T's T1/T2 seam, beta across +-90 deg) and over
  small turns ``R' = R @ exp(+-h e_k)`` about each object axis, which cross the symmetry
  boundary wherever a pose lies on it; a jump test at ``h = 1e-6`` rad finds
  discontinuities.
* **P6** injectivity margin: the smallest ``|encode(R1) - encode(R2)| / d_G(R1, R2)`` over the
  grid's neighbour pairs, random pairs of grid poses, grid poses whose values coincide (found
  by hashing the values) and random SO(3) pairs; it must be positive (a representation that is
  unique but not injective cannot be decoded).

Poses at or next to gimbal lock (``beta = +-90 deg``, where any Euler-based representation is
discontinuous) are masked in ``gimbal`` and reported separately.  Per-pose arrays are
aligned with ``result.grid.euler`` so plots and the web app can colour violations.

The package's parts: :mod:`.result` (tolerances, :class:`CheckResult` and its per-property parts
:class:`P1Part` ... :class:`P6Part`), :mod:`.subjects`
(:class:`Subject` and the SARR / harmonic subjects), :mod:`.measurements` (:func:`measure`)
and :mod:`.report` (:func:`check`, :func:`check_all`, the table, the violation masks).
"""

from __future__ import annotations

from .measurements import _one_blas_thread as _one_blas_thread  # for benchmarks/bench_check.py
from .measurements import measure
from .report import check, check_all, format_table, named_groups, random_frames, violation_masks
from .result import (
    DEFAULT_SPACES,
    FOLD_REASON,
    FRAME_SEED,
    GIMBAL_REASON,
    JUMP_H,
    JUMP_TOL,
    NAMED_GROUPS,
    NU_REASON,
    P1_TOL_DEG,
    P2_TOL,
    P3_TOL_DEG,
    P4_SLACK,
    P6_GRID_PAIRS,
    P6_MIN_DG,
    P6_RANDOM_PAIRS,
    P6_TOL,
    PROPERTIES,
    REPRESENTATIONS,
    CheckResult,
    P1Part,
    P2Part,
    P3Part,
    P4Part,
    P6Part,
)
from .subjects import Findings, Subject, harmonic_subject, sarr_subject

__all__ = [
    "CheckResult",
    "P1Part",
    "P2Part",
    "P3Part",
    "P4Part",
    "P6Part",
    "Findings",
    "Subject",
    "sarr_subject",
    "harmonic_subject",
    "measure",
    "check",
    "check_all",
    "named_groups",
    "random_frames",
    "format_table",
    "PROPERTIES",
    "REPRESENTATIONS",
    "DEFAULT_SPACES",
    "NAMED_GROUPS",
    "violation_masks",
    "FRAME_SEED",
    "P1_TOL_DEG",
    "P2_TOL",
    "P3_TOL_DEG",
    "P4_SLACK",
    "P6_TOL",
    "P6_MIN_DG",
    "P6_GRID_PAIRS",
    "P6_RANDOM_PAIRS",
    "JUMP_H",
    "JUMP_TOL",
    "GIMBAL_REASON",
    "FOLD_REASON",
    "NU_REASON",
]
