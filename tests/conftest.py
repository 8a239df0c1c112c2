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
# Skips under CI: where the environment variable CI is set (.ci/run sets CI=true), a skipped
# test is a failure unless it is marked ``@pytest.mark.may_skip`` (a skip that is right even
# there, e.g. a permission check that cannot run as root).  So a missing tool, dependency,
# browser, renderer or the ../shared reference data cannot silently turn a test off in CI.
# ``@pytest.mark.required`` documents the tests this rule exists for (the DDP run).  Skip
# inside the test (not at module level), so that the skip reaches this hook.


def _in_ci() -> bool:
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if report.skipped and not hasattr(report, "wasxfail") and _in_ci() and not item.get_closest_marker("may_skip"):
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
        reason = reason.removeprefix("Skipped: ")
        kind = "required test" if item.get_closest_marker("required") else "test"
        report.outcome = "failed"
        report.longrepr = f"{kind} skipped under CI={os.environ['CI']!r}: {reason} (mark it may_skip if that is expected there)"
