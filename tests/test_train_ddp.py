"""DistributedDataParallel on CPU: ``torchrun`` with 2 gloo processes trains in step and
writes one set of files (rank 0 only).

The workers run ``python -m tests.test_train_ddp OUT`` on the tiny in-memory
:class:`tests.test_train.Synth` data.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

torch = pytest.importorskip("torch")

REPO = Path(__file__).resolve().parents[1]
N_TRAIN, BATCH, EPOCHS = 40, 4, 2


def _worker(out: str, reports: str) -> None:
    from tests.test_train import synth_data
    from sarr_viz.train.config import load_config
    from sarr_viz.train.loop import train

    cfg = load_config(overrides=dict(out=out, epochs=EPOCHS, batch_size=BATCH, width=4, depth=1, stages=2, input_size=16,
                                     progress=False, tensorboard=False, threads=1, device="cpu"))
    res = train(cfg, synth_data(N_TRAIN, 8))
    # Every rank reports what it ended with (a file each: stdout lines of two processes can
    # interleave); the test compares them.
    rank = int(os.environ["RANK"])
    rec = {"rank": rank, "world": res.world_size, "steps": res.steps, "checksum": res.checksum}
    (Path(reports) / f"rank{rank}.json").write_text(json.dumps(rec))


@pytest.mark.slow
def test_torchrun_two_gloo_processes(tmp_path):
    torchrun = shutil.which("torchrun")
    if torchrun is None:
        pytest.skip("torchrun not on PATH")
    out = tmp_path / "run"
    rep_dir = tmp_path / "reports"
    rep_dir.mkdir()
    cmd = [torchrun, "--standalone", "--nproc-per-node", "2", "-m", "tests.test_train_ddp", str(out), str(rep_dir)]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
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


if __name__ == "__main__":
    _worker(sys.argv[1], sys.argv[2])
