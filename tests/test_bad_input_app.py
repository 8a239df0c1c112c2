"""``sarr-viz serve`` with bad input: one line on stderr naming the value, exit status 2,
nothing started (issue 13, item 14).

The table runs ``sarr_viz.cli.main`` in-process (a fresh interpreter per row would cost
seconds each); the host that used to hang runs as a real process with a deadline.
"""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sarr_viz.cli import main

ROOT = Path(__file__).resolve().parents[1]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _files(tmp_path: Path) -> dict[str, str]:
    broken = tmp_path / "broken.ply"
    broken.write_bytes(b"ply\nformat nonsense\n")
    gt = tmp_path / "gt.csv"
    gt.write_text("scene_id,im_id,obj_id,score,R,t,time\n1,1,5,1,1 0 0 0 1 0 0 0 1,0 0 0,-1\n")
    return {"broken": str(broken), "gt": str(gt), "missing": str(tmp_path / "nope.ply"), "tmp": str(tmp_path)}


# (arguments after "serve", text the one line must contain); {name} is filled from _files.
CASES = [
    (["--host", "192.0.2.1"], "192.0.2.1"),  # TEST-NET: not an address of this machine
    (["--host", "no-such-host.invalid"], "no-such-host.invalid"),
    (["--port", "70000"], "70000 is outside 0..65535"),
    (["--port", "-1"], "-1 is outside 0..65535"),
    (["--port", "eighty"], "'eighty' is not a port number"),
    (["--mesh", "{missing}"], "nope.ply: no such file"),
    (["--mesh", "{broken}"], "broken.ply"),
    (["--mesh", "{tmp}"], "{tmp}: is a folder"),
    (["--class", "XVII"], "XVII"),
    (["--class", "1,1,0"], "1,1,0"),
    (["--step", "7"], "--step 7"),
    (["--space", "so3", "--step", "0"], "--step 0"),
    (["--space", "S4"], "S4"),
    (["--component", "q_w"], "q_w"),
    (["--class", "group:Q7"], "Q7"),
    (["--class", "group:T@1,2"], "T@1,2"),
    (["--class", "group:T", "--component", "c_alpha"], "no kappa"),
    (["--class", "group:{tmp}/none.json"], "none.json: no such file"),  # issue 24.8: "not read from the browser"
    (["--class", "group:O@"], "nothing after '@'"),  # issue 24.4: read as O
    (["--view", "cube"], "cube"),
    (["--data-root", "{missing}"], "nope.ply: not a folder"),
    (["--gt", "{gt}"], "--pred"),
    (["--gt", "{gt}", "--pred", "{gt}"], "--dataset"),
    (["--gt", "{missing}", "--pred", "{gt}", "--dataset", "tless"], "nope.ply"),
    (["--gt", "{gt}", "--pred", "{gt}", "--dataset", "tless", "--targets", "{missing}"], "nope.ply"),
    (["--targets", "{gt}"], "--targets"),
    (["--point-budget", "0"], "0 must be at least 1"),
    (["--point-budget", "many"], "many"),
]


@pytest.mark.parametrize("args, names", CASES, ids=[" ".join(a) for a, _ in CASES])
def test_bad_serve_input_is_one_line_and_exit_2(args, names, tmp_path, capsys):
    pytest.importorskip("viser")
    f = _files(tmp_path)
    argv = ["serve", "--port", str(_free_port()), *[a.format(**f) for a in args]]
    if "--port" in args:
        argv = ["serve", *[a.format(**f) for a in args]]
    t0 = time.monotonic()
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's usage errors
        code = exc.code
    took = time.monotonic() - t0
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 2, (code, err)
    assert len(lines) == 1, err
    assert lines[0].startswith("sarr-viz serve: error:"), lines[0]
    assert names.format(**f) in lines[0], lines[0]
    assert took < 30, f"took {took:.1f} s"


def test_unreachable_host_fails_fast_as_a_process():
    """``serve --host 192.0.2.1`` used to hang without a word (viser retried ports forever)."""
    t0 = time.monotonic()
    r = subprocess.run(
        [sys.executable, "-m", "sarr_viz", "serve", "--host", "192.0.2.1", "--port", str(_free_port())],
        capture_output=True, text=True, cwd=ROOT, timeout=60,
    )
    assert r.returncode == 2, r.stderr
    assert r.stdout == ""  # no ready line
    (line,) = r.stderr.strip().splitlines()
    assert "--host 192.0.2.1" in line and "cannot listen there" in line
    assert time.monotonic() - t0 < 30
