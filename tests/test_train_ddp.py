"""DistributedDataParallel on CPU: torchrun (``python -m torch.distributed.run``, so no
``torchrun`` on PATH is needed) with 2 gloo processes trains in step, writes one set of
files (rank 0 only), and rank 0 alone reports "done" for every rank.

The workers run ``python -m tests.test_train_ddp OUT REPORTS`` on the tiny in-memory
:class:`tests.test_train.Synth` data.  The test is ``required``: where ``CI`` is set a skip
fails (tests/conftest.py).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
N_TRAIN, BATCH, EPOCHS = 40, 4, 2


def _worker(out: str, reports: str) -> None:
    from sarr_viz.cli.train import done_message
    from sarr_viz.train.config import load_config
    from sarr_viz.train.loop import train
    from tests.test_train import synth_data

    cfg = load_config(overrides=dict(out=out, epochs=EPOCHS, batch_size=BATCH, width=4, depth=1, stages=2, input_size=16,
                                     progress=False, tensorboard=False, threads=1, device="cpu"))
    res = train(cfg, synth_data(N_TRAIN, 8))
    # Every rank records what it ended with (a file each: stdout lines of two processes can
    # interleave); the test compares them.  The CLI's report goes to stdout, as `train` does.
    rank = int(os.environ["RANK"])
    rec = {"rank": rank, "world": res.world_size, "steps": res.steps, "checksum": res.checksum}
    (Path(reports) / f"rank{rank}.json").write_text(json.dumps(rec))
    msg = done_message(res)
    if msg:
        print(msg, flush=True)


@pytest.mark.slow
@pytest.mark.required
def test_torchrun_two_gloo_processes(tmp_path):
    pytest.importorskip("torch")
    out = tmp_path / "run"
    rep_dir = tmp_path / "reports"
    rep_dir.mkdir()
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", "2",
           "-m", "tests.test_train_ddp", str(out), str(rep_dir)]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    reports = [json.loads((rep_dir / f"rank{r}.json").read_text()) for r in (0, 1)]
    assert [r["rank"] for r in reports] == [0, 1]
    # In step: each rank took ceil(40 / (2 * 4)) = 5 steps per epoch and holds the same weights.
    steps = EPOCHS * math.ceil(N_TRAIN / (2 * BATCH))
    assert all(r["world"] == 2 and r["steps"] == steps for r in reports)
    assert reports[0]["checksum"] == pytest.approx(reports[1]["checksum"], rel=1e-12)
    # One set of outputs, written by rank 0 only.
    files = sorted(p.name for p in out.iterdir())
    assert files == ["best.pt", "config.json", "last.pt", "metrics.csv", "metrics.jsonl", "summary.json"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["world_size"] == 2 and summary["steps"] == steps
    assert len((out / "metrics.csv").read_text().splitlines()) == 1 + EPOCHS
    assert proc.stderr.count("sarr-viz train: SARR") == 1  # only rank 0 logs
    # Rank 0 reports once, for both ranks (not one "done" per rank with different contents).
    done = [line for line in proc.stdout.splitlines() if line.startswith("done:")]
    assert len(done) == 1 and f"{steps} steps on each of 2 processes" in done[0], proc.stdout


def test_required_skip_fails_under_ci(tmp_path):
    """The conftest hook: a skip fails where CI is set (unless marked ``may_skip``), and only there."""
    (tmp_path / "test_probe.py").write_text(textwrap.dedent("""
        import pytest

        @pytest.mark.required
        def test_needs_a_tool():
            pytest.skip("tool missing")

        @pytest.mark.may_skip
        def test_optional():
            pytest.skip("tool missing")
    """))
    base = [sys.executable, "-m", "pytest", "-q", "-p", "tests.conftest", "-p", "no:cacheprovider", str(tmp_path / "test_probe.py")]
    env = {k: v for k, v in os.environ.items() if k != "CI"}
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")])
    local = subprocess.run(base, cwd=REPO, env=env, capture_output=True, text=True, timeout=120)
    assert local.returncode == 0 and "2 skipped" in local.stdout, local.stdout
    ci = subprocess.run(base, cwd=REPO, env={**env, "CI": "true"}, capture_output=True, text=True, timeout=120)
    assert ci.returncode == 1 and "1 failed, 1 skipped" in ci.stdout, ci.stdout
    assert "required test skipped under CI='true': tool missing" in ci.stdout


if __name__ == "__main__":
    _worker(sys.argv[1], sys.argv[2])
