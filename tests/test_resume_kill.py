"""A real `danceanyway train` process killed mid-run: last.pt stays loadable and resume finishes.

SIGKILL gives the process no chance to clean up, so this checks that every checkpoint write is
atomic. SIGINT is the polite stop: the run exits 130 at once, keeping the last finished epoch.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest
import torch

from danceanyway.training.state import load_train_state

from fixtures.cli import cli_env, run_cli
from fixtures.training import tiny_cache


@pytest.fixture(scope="session")
def cache(tmp_path_factory):
    return tiny_cache(tmp_path_factory)


def _start(cache, run, epochs):
    cmd = [sys.executable, "-m", "danceanyway", "train", "--data", str(cache), "--out", str(run),
           "--stage", "bps", "--preset", "tiny", "--epochs", str(epochs), "--batch-size", "2",
           "--device", "cpu", "--quiet"]
    return subprocess.Popen(cmd, env=cli_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_checkpoint(proc, path, timeout=120.0):
    deadline = time.monotonic() + timeout
    while not path.exists():
        if proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(f"training exited ({proc.returncode}) before writing {path}: {err[-2000:]}")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"no {path} after {timeout} s")
        time.sleep(0.05)


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT], ids=["SIGKILL", "SIGINT"])
def test_killed_run_leaves_a_loadable_checkpoint_and_resumes(cache, tmp_path, sig):
    last = tmp_path / "bps" / "last.pt"
    proc = _start(cache, tmp_path, epochs=200)  # far more than it will get to run
    try:
        _wait_for_checkpoint(proc, last)
        time.sleep(0.3)  # land the signal mid-epoch, or mid-write of the next checkpoint
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    if sig == signal.SIGINT:
        assert proc.returncode == 130, err[-2000:]
    else:
        assert proc.returncode == -signal.SIGKILL
    # Whatever the signal hit (a step, or the rename-into-place write), last.pt is whole.
    state = load_train_state(last, stage="bps")
    done = state["epoch"]
    assert done >= 1 and not state["finished"]
    res = run_cli("train", "--data", str(cache), "--out", str(tmp_path), "--stage", "bps", "--preset",
                  "tiny", "--epochs", str(done + 1), "--batch-size", "2", "--device", "cpu", "--quiet",
                  "--resume")
    assert res.returncode == 0, res.stderr[-2000:]
    final = load_train_state(last, stage="bps")
    assert final["epoch"] == done + 1 and final["finished"]
    assert final["step"] > state["step"]
    assert torch.load(tmp_path / "model.pt", weights_only=True)["stages"] == ["bps"]
