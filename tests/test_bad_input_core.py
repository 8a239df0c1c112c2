"""Bad input to ``sarr-viz check`` (issue 13.14, 24.4, 24.6, 24.8): one line naming the value,
exit 2, no traceback, nothing written.

The table runs ``sarr_viz.cli.main`` in-process; its first case also runs as a user would, in
a fresh process (``python -m sarr_viz check ...``).  ``{in}`` is a folder of input files
(group JSON files); the command runs in an empty folder that must stay empty.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from .conftest import assert_one_line_error, run_cli, run_cli_process

REPO = Path(__file__).resolve().parents[1]

ROT_Z90 = [0, -1, 0, 1, 0, 0, 0, 0, 1]
# Group files: name -> "elements" (issue 24.4: each used to become C1 with exit 0).
GROUP_FILES = {
    "scaled": [[2, 0, 0, 0, 1, 0, 0, 0, 1]],
    "reflection": [[1, 0, 0, 0, 1, 0, 0, 0, -1]],
    "nan": "[[NaN, 0, 0, 0, 1, 0, 0, 0, 1]]",
    "empty": [],
    "open": [[1, 0, 0, 0, 1, 0, 0, 0, 1], ROT_Z90],  # not closed: C4 with a warning
}

H = ["--repr", "harmonic", "--step", "30"]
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
    # issue 24.4: an empty frame was read as no frame; group files that are not groups
    (["--group", "O@", *H], "invalid group 'O@': nothing after '@'"),
    (["--group", "group:{in}/scaled.json", *H], "scaled.json: elements[0] is not a rotation (not orthonormal)"),
    (["--group", "group:{in}/reflection.json", *H], "reflection.json: elements[0] is a reflection (det < 0)"),
    (["--group", "group:{in}/nan.json", *H], "nan.json: elements[0] has a non-finite entry"),
    (["--group", "group:{in}/empty.json", *H], "empty.json: 'elements' is empty"),
    # issue 24.6: tracebacks
    (["--group", "T@1e300,0,0", *H], "frame rotation vector [1e+300, 0.0, 0.0] is longer than 1e+06 rad"),
    (["--group", "group:{in}/frame.json", *H], "frame rotation vector [1e+300, 0.0, 0.0] is longer than 1e+06 rad"),
    (["--class", "II", "--space", "random", "--seed", "-1"], "seed -1 of a random grid must lie in [0, 4294967295]"),
    # issue 24.8: the bound, not the generic message; argparse errors in one line
    (["--group", "C100000", *H], "invalid group 'C100000': C<n> needs 1 <= n <= 360"),
    (["--class", "II", "--step", "five"], "argument --step: invalid float value: 'five' (see sarr-viz check --help)"),
    (["--class", "II", "--sp", "so3"], "unrecognized arguments: --sp"),  # no abbreviations
]


@pytest.fixture
def folders(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> tuple[Path, Path]:
    """``(inputs, cwd)``: the group files, and an empty current folder."""
    inp, cwd = tmp_path / "in", tmp_path / "cwd"
    inp.mkdir()
    cwd.mkdir()
    for name, elements in GROUP_FILES.items():
        text = elements if isinstance(elements, str) else json.dumps(elements)
        (inp / f"{name}.json").write_text(f'{{"elements": {text}}}')
    (inp / "frame.json").write_text('{"group": {"type": "T", "frame": [1e300, 0, 0]}}')  # as detect --json writes it
    monkeypatch.chdir(cwd)
    return inp, cwd


def _argv(args: list[str], inp: Path) -> list[str]:
    return ["check", *[a.replace("{in}", str(inp)) for a in args]]


@pytest.mark.parametrize("args,names", CASES, ids=[" ".join(a) for a, _ in CASES])
def test_check_bad_input_is_one_line_exit_2(args, names, folders, capsys):
    inp, cwd = folders
    code, out, err = run_cli(_argv(args, inp), capsys)
    assert_one_line_error(code, err, "check", names)
    assert out == ""
    assert list(cwd.iterdir()) == []  # nothing left behind


def test_check_bad_input_as_a_process(folders):
    inp, cwd = folders
    args, names = CASES[0]
    code, out, err = run_cli_process(_argv(args, inp), cwd)
    assert_one_line_error(code, err, "check", names)
    assert out == "" and list(cwd.iterdir()) == []


def test_a_group_file_that_is_not_closed_is_closed_with_a_warning(folders, capsys):
    """``{I, Rz90}`` used to become C4 without a word (issue 24.4)."""
    inp, _ = folders
    code, out, err = run_cli(_argv(["--group", "group:{in}/open.json", *H], inp), capsys)
    assert code == 0, err
    (line,) = err.strip().splitlines()
    assert line.startswith("sarr-viz check: warning: ") and "open.json" in line, line
    assert "not closed under products" in line and "C4" in line and "(4 rotations)" in line, line
    assert " C4 " in out  # the closure is what was checked
    # A closed set (C4 listed whole, identity left out) says nothing.
    (inp / "c4.json").write_text(json.dumps({"elements": [ROT_Z90, [-1, 0, 0, 0, -1, 0, 0, 0, 1], [0, 1, 0, -1, 0, 0, 0, 0, 1]]}))
    code, _, err = run_cli(_argv(["--group", "group:{in}/c4.json", *H], inp), capsys)
    assert code == 0 and err == "", err
