"""Bad input to ``sarr-viz check`` (issue 13.14): one line naming the value, exit 2, no traceback.

Run as a user would, in a fresh process: ``python -m sarr_viz check ...``.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

# (arguments after "check", a text the one error line must contain)
CASES = [
    (["--class", "II", "--step", "0"], "grid step 0 deg"),  # used to fall back to 5 silently
    (["--class", "II", "--space", "so3", "--step", "0.5"], "grid step 0.5 deg"),  # used to run unbounded
    (["--class", "II", "--space", "so3", "--step", "1"], "[2, 90]"),
    (["--class", "II", "--space", "so3", "--step", "7"], "grid step 7 deg"),  # not a divisor of 360
    (["--all", "--space", "so3", "--step", "0"], "grid step 0 deg"),  # --all used to fall back to 10
    (["--class", "II", "--step", "-5"], "grid step -5 deg"),
    (["--class", "II", "--step", "nan"], "grid step nan deg"),
    (["--class", "II", "--space", "so3", "--step", "inf"], "grid step inf deg"),
    (["--class", "II", "--space", "euler:0:360:0,0:1:1,0:360:10"], "got 0"),
    (["--class", "II", "--space", "euler:0:360:0.01,0:360:0.01,0:360:10"], "over the 6,000,000"),
    (["--class", "II", "--space", "random", "-n", "0"], "got 0"),
    (["--class", "II", "--space", "random", "-n", "99999999"], "got 99999999"),
    (["--class", "II", "--space", "T3"], "'T3'"),
    (["--class", "1,1,0"], "'1,1,0'"),
    (["--class", "nosuch"], "'nosuch'"),
    (["--class", "II", "--mesh", "no/such/mesh.ply"], "no/such/mesh.ply"),
    # A detected kappa that is only part of the mesh's group is not its symmetry (issue 11).
    (["--mesh", str(REPO / "assets" / "primitives" / "TETRAHEDRON.ply")], "covers 4 of 12 turns of T"),
    (["--group", "T"], "use --repr harmonic"),
]


@pytest.mark.parametrize("args,names", CASES, ids=[" ".join(a) for a, _ in CASES])
def test_check_bad_input_is_one_line_exit_2(args, names, tmp_path):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.run(
        [sys.executable, "-m", "sarr_viz", "check", *args],
        capture_output=True, text=True, cwd=tmp_path, env=env, timeout=120,
    )
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    assert lines[0].startswith("sarr-viz check: error: ") and names in lines[0], lines[0]
    assert proc.stdout == ""
    assert list(tmp_path.iterdir()) == []  # nothing left behind
