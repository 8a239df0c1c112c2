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


# --------------------------------------------------------------------------------------
# The command line, in-process and as a user runs it.  The bad-input tables run ``main(argv)``
# in this interpreter (a fresh one costs seconds per case, the train ones importing torch);
# one case per subcommand also runs as a real process, where an interpreter traceback or a
# broken entry point would show.


def run_cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """``sarr_viz.cli.main(argv)`` in-process: ``(exit code, stdout, stderr)``; an uncaught
    exception (what would print a traceback) fails the test."""
    from sarr_viz.cli import main

    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's usage errors
        code = exc.code if isinstance(exc.code, int) else 1
    except BaseException as exc:  # noqa: BLE001 - what a user would see as a traceback
        pytest.fail(f"sarr-viz {' '.join(argv)}: uncaught {type(exc).__name__}: {exc}")
    out = capsys.readouterr()
    return code, out.out, out.err


def run_cli_process(argv: list[str], cwd: Path, timeout: float = 180) -> tuple[int, str, str]:
    """``python -m sarr_viz ARGV`` in a fresh interpreter in ``cwd``: ``(exit code, stdout, stderr)``."""
    import subprocess
    import sys

    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]),
           "PYTHONWARNINGS": "ignore::DeprecationWarning"}
    proc = subprocess.run([sys.executable, "-m", "sarr_viz", *argv], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout)
    return proc.returncode, proc.stdout, proc.stderr


def assert_one_line_error(code: int, err: str, command: str, needle: str) -> str:
    """Exit 2, no traceback, exactly one non-empty stderr line ``sarr-viz COMMAND: error: ...``
    containing ``needle``; returns that line."""
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2, (code, err[-2000:])
    assert "Traceback" not in err, err[-2000:]
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"sarr-viz {command}: error: "), lines[0]
    assert needle in lines[0], (needle, lines[0])
    return lines[0]


def first_per_command(cases: list[tuple[str, list[str]]]) -> list[str]:
    """The ids of the first case of each subcommand (``(id, argv)`` pairs): those also run as a process."""
    seen: dict[str, str] = {}
    for case_id, argv in cases:
        seen.setdefault(argv[0], case_id)
    return list(seen.values())
