from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
os.environ.setdefault("MPLBACKEND", "Agg")

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
REFERENCE = SHARED / "data" / "reference" / "tless"


@pytest.fixture
def reference_dir() -> Path:
    """The authors' published T-LESS files in ../shared (skips with a reason where absent)."""
    if not (REFERENCE / "gt_tless-test.csv").is_file():
        pytest.skip(f"reference data not found at {REFERENCE} (../shared beside the checkout)")
    return REFERENCE


def random_rotations(n: int, seed: int = 0) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.random(n, random_state=seed).as_matrix()


# --------------------------------------------------------------------------------------
# Required tests: where the environment variable CI is set (CI services set CI=true), a
# skip of a test marked ``@pytest.mark.required`` is a failure, so a missing tool or
# dependency cannot silently turn such a test off there.  Skip inside the test (not at
# module level), so that the skip reaches this hook.


def _in_ci() -> bool:
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if report.skipped and not hasattr(report, "wasxfail") and _in_ci() and item.get_closest_marker("required"):
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
        reason = reason.removeprefix("Skipped: ")
        report.outcome = "failed"
        report.longrepr = f"required test skipped under CI={os.environ['CI']!r}: {reason}"
