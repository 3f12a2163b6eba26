"""Shared helpers of the training tests: one tiny synthetic cache per pytest process.

4 procedural sequences x 10 s -> ``prepare`` -> a cache of 7 clips per sequence at T = 70.
Built once and reused by test_training.py, test_resume_kill.py and test_ddp.py (the audio
feature extraction is the slow part; training at the tiny preset takes well under a second a step).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import torch

_BUILT: dict[str, Path] = {}
REPO = Path(__file__).resolve().parents[1]


def tiny_cache(tmp_path_factory) -> Path:
    """Path of the shared tiny cache (built on first use)."""
    if "cache" not in _BUILT:
        from danceanyway.data import prepare_cache
        from danceanyway.data.synth import write_synthetic_dataset

        root = tmp_path_factory.mktemp("training_data")
        summary = write_synthetic_dataset(root / "aist", sequences=4, seconds=10, seed=0, progress=False)
        prepare_cache(summary.root, summary.root / "wav", root / "cache", progress=False)
        _BUILT["cache"] = root / "cache"
    return _BUILT["cache"]


def cli_env() -> dict[str, str]:
    """Environment of a CLI subprocess: one thread each, the repo importable."""
    env = dict(os.environ)
    env.update(OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", PYTHONUNBUFFERED="1")
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def cli(*args: str, **kwargs) -> subprocess.CompletedProcess:
    """Run ``python -m danceanyway ...`` and capture its output."""
    return subprocess.run([sys.executable, "-m", "danceanyway", *args], env=cli_env(),
                          capture_output=True, text=True, timeout=kwargs.pop("timeout", 300), **kwargs)


def weights(path: Path) -> dict[str, dict[str, torch.Tensor]]:
    """``nets`` of a training checkpoint, read the way a user would (weights_only)."""
    return torch.load(path, map_location="cpu", weights_only=True)["nets"]
