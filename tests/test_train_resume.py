"""Exact resume: a run killed mid-epoch by a real signal, then resumed, ends with the very
weights of an uninterrupted run with the same seed (CPU, one thread).

The run is a subprocess (``python -m tests.test_train_resume OUT``) training on the tiny
in-memory :class:`tests.test_train.Synth` data, slowed down per sample so that the signal
lands inside an epoch.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

torch = pytest.importorskip("torch")

REPO = Path(__file__).resolve().parents[1]
SETTINGS = dict(epochs=2, batch_size=4, width=4, depth=1, stages=2, input_size=16, progress=False,
                tensorboard=False, threads=1, checkpoint_every=1, seed=7)


def _run(out: str, resume: bool, delay: float) -> None:
    from sarr_viz.train.config import load_config
    from sarr_viz.train.loop import TrainingInterrupted, train
    from tests.test_train import synth_data

    cfg = load_config(overrides={**SETTINGS, "out": out})
    try:
        train(cfg, synth_data(40, 8, delay=delay), resume=resume)
    except TrainingInterrupted as exc:
        print(exc, file=sys.stderr)
        sys.exit(exc.exit_code)


def _start(out: Path, resume: bool = False, delay: float = 0.0) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "tests.test_train_resume", str(out), "resume" if resume else "fresh", str(delay)]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _position(out: Path) -> tuple[int, int] | None:
    from sarr_viz.errors import InputError
    from sarr_viz.train.checkpoint import load_checkpoint

    if not (out / "last.pt").exists():
        return None
    try:
        ck = load_checkpoint(out / "last.pt")
    except InputError:
        return None
    return int(ck["epoch"]), int(ck["step_in_epoch"])


def _kill_mid_epoch(out: Path, sig: int) -> tuple[int, int]:
    proc = _start(out, delay=0.02)
    try:
        deadline = time.time() + 60
        while time.time() < deadline:
            pos = _position(out)
            if pos is not None and pos[0] == 0 and pos[1] >= 3:
                break
            if proc.poll() is not None:
                pytest.fail(f"training ended before the signal: {proc.stderr.read()[-2000:]}")
            time.sleep(0.02)
        else:
            pytest.fail("no mid-epoch checkpoint within 60 s")
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode in (128 + sig, -sig), err[-2000:]
    pos = _position(out)
    assert pos is not None and pos[0] == 0 and 0 < pos[1] < 10, f"not killed mid-epoch: {pos}"
    return pos


def _finish(out: Path, resume: bool) -> dict:
    proc = _start(out, resume=resume)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err[-2000:]
    from sarr_viz.train.checkpoint import load_checkpoint

    return load_checkpoint(out / "last.pt")


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> dict:
    """The uninterrupted run (in this process: same seed, one thread)."""
    from sarr_viz.train.checkpoint import load_checkpoint

    out = tmp_path_factory.mktemp("straight")
    _run(str(out / "run"), resume=False, delay=0.0)
    return load_checkpoint(out / "run" / "last.pt")


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_killed_run_resumes_to_identical_weights(tmp_path, sig, reference):
    _kill_mid_epoch(tmp_path / "killed", sig)
    resumed = _finish(tmp_path / "killed", resume=True)
    assert resumed["step"] == reference["step"] == 2 * 10
    for name, ref in reference["model"].items():
        assert torch.equal(resumed["model"][name], ref), name
    for a, b in zip(resumed["optimizer"]["state"].values(), reference["optimizer"]["state"].values()):
        assert torch.equal(a["exp_avg"], b["exp_avg"])
    # The logs are the uninterrupted run's too (same per-epoch train loss).
    ref_log = [r["train_loss"] for r in reference["history"]]
    assert [r["train_loss"] for r in resumed["history"]] == ref_log


def _slow_steps(seconds: float) -> None:
    """Make every training forward pass take ``seconds`` (a network too large for the machine)."""
    from sarr_viz.train import model

    forward = model.PoseRegressor.forward

    def slow(self, x):
        if self.training:
            time.sleep(seconds)
        return forward(self, x)

    model.PoseRegressor.forward = slow  # type: ignore[method-assign]


@pytest.mark.slow
def test_sigterm_inside_a_long_step_stops_at_once_and_resumes_exactly(tmp_path, reference):
    """Issue 24.6: SIGTERM used to wait for the step to end (140 s for a huge network).  Now the
    step is abandoned, ``last.pt`` (atomic) holds the position before it, and the resumed run
    ends with the uninterrupted run's weights."""
    out = tmp_path / "slow"
    cmd = [sys.executable, "-m", "tests.test_train_resume", str(out), "fresh", "0", "60"]
    proc = subprocess.Popen(cmd, cwd=REPO, env={**os.environ, "OMP_NUM_THREADS": "1"}, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 120
        while not (out / "config.json").exists() and time.time() < deadline and proc.poll() is None:
            time.sleep(0.05)
        time.sleep(1.0)  # inside the first (60 s) step
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=50)
        took = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 128 + signal.SIGTERM, err[-2000:]
    assert took < 20, f"stopped {took:.1f} s after SIGTERM"
    assert "stopped by signal SIGTERM at epoch 1, step 0" in err
    assert _position(out) == (0, 0)
    resumed = _finish(out, resume=True)
    for name, ref in reference["model"].items():
        assert torch.equal(resumed["model"][name], ref), name


if __name__ == "__main__":
    if len(sys.argv) > 4:
        _slow_steps(float(sys.argv[4]))
    _run(sys.argv[1], sys.argv[2] == "resume", float(sys.argv[3]))
