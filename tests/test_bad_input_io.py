"""Bad input and bad output paths, table-driven over every subcommand that reads BOP CSVs or
writes an output file (issue 13, items 11-14 and 17): each case ends in exit code 2, exactly
one line on stderr naming the value, file or line, no traceback, and nothing left behind."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sarr_viz.cli import main
from sarr_viz.io.bop import PoseTable, write_results

from .conftest import random_rotations

HEADER = "scene_id,im_id,obj_id,score,R,t,time"


def _row(R: np.ndarray, im: int = 1, obj: int = 5, score: str = "1", t: str = "0 0 500", time: str = "-1") -> str:
    return f"1,{im},{obj},{score},{' '.join(repr(float(v)) for v in R.ravel())},{t},{time}"


@pytest.fixture
def files(tmp_path: Path) -> dict[str, str]:
    """Inputs in a folder of their own; outputs go to ``tmp_path/out``."""
    inp = tmp_path / "in"
    inp.mkdir()
    (tmp_path / "out").mkdir()
    R = random_rotations(2, seed=41)
    n = 2
    good = PoseTable(scene_id=[1] * n, im_id=[1, 2], obj_id=[5, 5], R=R, score=np.ones(n), t=np.tile([0, 0, 500.0], (n, 1)),
                     extra={"gt_sym_cls": ["II", "II"], "pred_sym_cls": ["II", "I"]},
                     columns=[*HEADER.split(","), "gt_sym_cls", "pred_sym_cls"])
    write_results(inp / "good.csv", good)
    bad = {
        "inf_t": _row(R[0], t="0 0 inf"),
        "inf_score": _row(R[0], score="inf"),
        "inf_time": _row(R[0], time="inf"),
        "huge_id": _row(R[0], im=99999999999999999999),
        "unknown_obj": _row(R[0], obj=99),
        "two_r": _row(2 * R[0]),
        "reflection": _row(R[0] @ np.diag([1.0, 1.0, -1.0])),
        "inf_r": _row(np.full((3, 3), np.inf)),  # issue 24.5: was counted as a nan (missing) rotation
        "nan_t": _row(R[0], t="nan nan nan"),  # issue 24.5: was written back as an empty t
    }
    out = {"good": str(inp / "good.csv"), "dir": str(inp), "mem": "/proc/self/mem"}
    for name, row in bad.items():
        p = inp / f"{name}.csv"
        p.write_text(f"{HEADER},gt_sym_cls,pred_sym_cls\n{_row(R[1], im=2)},II,II\n{row},II,II\n")
        out[name] = str(p)
    out["folder_out"] = str(tmp_path / "out")
    return out


# Commands that read a BOP CSV given as {BAD}; {GOOD} is a clean file; {OUT} an output path.
READERS = {
    "map": ["map", "{BAD}", "--dataset", "tless", "--out", "{OUT}/o.csv"],
    "track": ["track", "{BAD}", "--dataset", "tless", "--out", "{OUT}/o.csv"],
    "eval": ["eval", "--gt", "{GOOD}", "--pred", "{BAD}", "--dataset", "tless", "--json", "{OUT}/o.json"],
    "eval-gt": ["eval", "--gt", "{BAD}", "--pred", "{GOOD}"],
    "plot-recall": ["plot", "recall", "--gt", "{GOOD}", "--pred", "{BAD}", "--out", "{OUT}/o.png"],
    "plot-confusion": ["plot", "confusion", "--pred", "{BAD}", "--out", "{OUT}/o.png"],
    "plot-overlay": ["plot", "overlay", "--gt", "{GOOD}", "--pred", "{BAD}", "--dataset", "tless", "--out", "{OUT}/o.png"],
}
# (input, expected text on the one stderr line); a "{FILE}" is replaced by the input's path.
BAD_INPUTS = [
    ("inf_t", "{FILE}:3: t is not finite: '0 0 inf'"),
    ("inf_score", "{FILE}:3: score 'inf' is not finite"),
    ("inf_time", "{FILE}:3: time 'inf' is not finite"),
    ("huge_id", "{FILE}:3: im_id '99999999999999999999' is out of range"),
    ("inf_r", "{FILE}:3: R is not finite: 'inf inf inf"),
    ("nan_t", "{FILE}:3: t is not finite: 'nan nan nan'"),
    ("mem", "/proc/self/mem: cannot read ("),
    ("dir", "{FILE}: is a folder, not a file"),
]
# Rows only some commands have: they validate rotations or know the classes.
EXTRA = [
    ("map", "unknown_obj", "{FILE}:3: unknown obj_id 99 for class map tless"),
    ("map", "two_r", "{FILE}:3: R is not a rotation matrix: off SO(3) by 3"),
    ("map", "reflection", "{FILE}:3: R is not a rotation matrix: det -1 < 0; use --repair"),
    ("track", "unknown_obj", "{FILE}:3: unknown obj_id 99 for class map tless"),
    ("track", "reflection", "{FILE}:3: R is not a rotation matrix: det -1 < 0; use --lenient"),
    ("eval", "unknown_obj", "{FILE}:3: prediction: unknown obj_id 99"),
    ("eval", "two_r", "{FILE}:3: R is not a rotation matrix: off SO(3) by 3 (> 0.001); --as-published scores it"),
    ("eval", "reflection", "{FILE}:3: R is not a rotation matrix: det -1 < 0; --as-published scores it"),
    ("plot-recall", "two_r", "{FILE}:3: R is not a rotation matrix"),
]
# Commands that write {OUT}: the output path is the value under test.
WRITERS = {
    "map": ["map", "{GOOD}", "--dataset", "tless", "--out", "{OUT}"],
    "track": ["track", "{GOOD}", "--dataset", "tless", "--out", "{OUT}"],
    "eval": ["eval", "--gt", "{GOOD}", "--pred", "{GOOD}", "--json", "{OUT}"],
    "check": ["check", "--class", "II", "--space", "T1", "--step", "30", "--out", "{OUT}"],
    "plot-recall": ["plot", "recall", "--gt", "{GOOD}", "--pred", "{GOOD}", "--out", "{OUT}"],
}
BAD_OUTPUTS = [
    ("folder{EXT}", "it is a folder"),
    ("/proc/sarr_viz_out{EXT}", "cannot write /proc/sarr_viz_out{EXT}: folder /proc does not accept new files"),
    ("missing/o{EXT}", "folder {TMP}/missing does not exist"),
]
EXT = {"map": ".csv", "track": ".csv", "eval": ".json", "check": ".json", "plot-recall": ".png"}


# Usage errors (issue 24.8): argparse's own, as one line naming the flag and --help.
USAGE = [
    (["plot", "confusion", "--gt", "{GOOD}", "--pred", "{GOOD}"], "plot confusion", "unrecognized arguments: --gt"),  # was --gt-column
    (["eval", "--gt", "{GOOD}", "--pred", "{GOOD}", "--thresholds", "x", "--dataset", "tless"], "eval", "(see sarr-viz eval --help)"),
    (["map", "{GOOD}", "--kap", "1,1,2", "--out", "{OUT}/o.csv"], "map", "--kap"),
    (["plot", "--dpi", "x"], "plot", "argument --dpi: invalid float value: 'x' (see sarr-viz plot --help)"),
    (["nosuch"], "", "invalid choice: 'nosuch'"),
]


@pytest.mark.parametrize("argv, command, expected", USAGE, ids=[" ".join(a[:2]) for a, _, _ in USAGE])
def test_usage_errors_are_one_line(files, tmp_path, capsys, argv, command, expected):
    argv = [_fill(a, {"{GOOD}": files["good"], "{OUT}": files["folder_out"]}) for a in argv]
    line = _run_one_line(argv, capsys)
    assert line.startswith(" ".join(["sarr-viz", command]).strip() + ": error: "), line
    assert expected in line and line.endswith("--help)"), line


def _listing(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def _run_one_line(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    """Run the CLI; assert exit 2 and exactly one stderr line; return that line."""
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse
        rc = exc.code
    except BaseException as exc:  # what would print a traceback
        pytest.fail(f"{' '.join(argv)}: uncaught {type(exc).__name__}: {exc}")
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert rc == 2, (argv, rc, err)
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


UNUSED_BY_EVAL = {"inf_t": "t", "nan_t": "t", "inf_score": "score", "inf_time": "time"}  # eval ignores and counts them
UNUSED_BY_CMDS = ("eval", "eval-gt", "plot-recall")  # plot recall reads the predictions as eval does


def _cases_in():
    for cmd in READERS:
        for name, text in BAD_INPUTS:
            if cmd in UNUSED_BY_CMDS and name in UNUSED_BY_EVAL:
                continue  # test_eval_counts_malformed_unused_fields
            yield pytest.param(cmd, name, text, id=f"{cmd}-{name}")
    for cmd, name, text in EXTRA:
        yield pytest.param(cmd, name, text, id=f"{cmd}-{name}")


@pytest.mark.parametrize("cmd, name, expected", list(_cases_in()))
def test_bad_input(files, tmp_path, capsys, cmd, name, expected):
    sub = {"{BAD}": files[name], "{GOOD}": files["good"], "{OUT}": files["folder_out"]}
    argv = [_fill(a, sub) for a in READERS[cmd]]
    before = _listing(tmp_path)
    line = _run_one_line(argv, capsys)
    assert expected.replace("{FILE}", files[name]) in line, line
    assert _listing(tmp_path) == before  # no output, no temporary file


@pytest.mark.parametrize("cmd", UNUSED_BY_CMDS)
@pytest.mark.parametrize("name", sorted(UNUSED_BY_EVAL))
def test_eval_counts_malformed_unused_fields(files, capsys, cmd, name):
    """A malformed t, score or time (eval does not use them) is a counted warning, not a refusal."""
    sub = {"{BAD}": files[name], "{GOOD}": files["good"], "{OUT}": files["folder_out"]}
    assert main([_fill(a, sub) for a in READERS[cmd]]) == 0
    err = capsys.readouterr().err
    assert f"{files[name]}: read: 1 malformed {UNUSED_BY_EVAL[name]} ignored (line 3)" in err, err


def _cases_out():
    for cmd in WRITERS:
        for target, text in BAD_OUTPUTS:
            yield pytest.param(cmd, target, text, id=f"{cmd}-{target.split('/')[0] or 'proc'}")


@pytest.mark.parametrize("cmd, target, expected", list(_cases_out()))
def test_bad_output(files, tmp_path, capsys, cmd, target, expected):
    ext = EXT[cmd]
    target = target.replace("{EXT}", ext)
    out = target if target.startswith("/") else str(tmp_path / target)
    if target.startswith("folder"):
        Path(out).mkdir()
    argv = [_fill(a, {"{GOOD}": files["good"], "{OUT}": out}) for a in WRITERS[cmd]]
    before = _listing(tmp_path)
    line = _run_one_line(argv, capsys)
    assert expected.replace("{EXT}", ext).replace("{TMP}", str(tmp_path)) in line, line
    assert _listing(tmp_path) == before
    assert not os.path.exists(f"/proc/sarr_viz_out{ext}")


@pytest.mark.parametrize("cmd", ["map", "eval", "check"])
def test_special_files_are_written_in_place(files, tmp_path, cmd):
    """``--out /dev/null`` (as root) must not turn the device into a regular file."""
    null = tmp_path / "null"
    os.mknod(null, stat.S_IFCHR | 0o666, os.makedev(1, 3))
    argv = [_fill(a, {"{GOOD}": files["good"], "{OUT}": str(null)}) for a in WRITERS[cmd]]
    assert main(argv) == 0
    assert stat.S_ISCHR(os.stat(null).st_mode)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".null")]


def test_console_script_prints_one_line_for_bad_input(files):
    """The real entry point: one line, exit 2, no traceback."""
    r = subprocess.run([sys.executable, "-m", "sarr_viz", "map", files["huge_id"], "--dataset", "tless", "--out", files["folder_out"]],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


def _fill(arg: str, sub: dict[str, str]) -> str:
    for k, v in sub.items():
        arg = arg.replace(k, v)
    return arg
