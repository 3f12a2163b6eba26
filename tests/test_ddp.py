"""Two CPU processes under torchrun (gloo): every rank ends a stage with the same weights."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
import torch

from danceanyway.training.distributed import RANK_SHA_ENV, weights_sha

from fixtures.cli import cli_env
from fixtures.training import tiny_cache


@pytest.fixture(scope="session")
def cache(tmp_path_factory):
    return tiny_cache(tmp_path_factory)


def test_two_gloo_ranks_hold_identical_weights(cache, tmp_path):
    from danceanyway.config import ModelConfig
    from danceanyway.models import BPS, Discriminator, RPSGenerator, TrajectoryPredictor
    from danceanyway.training import TrainConfig

    env = cli_env()
    env[RANK_SHA_ENV] = "1"
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", "2",
           "-m", "danceanyway", "train", "--data", str(cache), "--out", str(tmp_path),
           "--stage", "all", "--preset", "tiny", "--batch-size", "2", "--max-steps", "3",
           "--device", "cpu", "--quiet"]
    res = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=240)
    assert res.returncode == 0, res.stderr[-3000:]
    cfg = TrainConfig().recipe_model_config(ModelConfig.preset("tiny"))  # as the default recipe trains it
    fresh = {"bps": BPS(cfg), "rps": RPSGenerator(cfg), "disc": Discriminator(cfg),
             "traj": TrajectoryPredictor(cfg)}
    for stage in ("bps", "rps", "traj"):
        sha0 = json.loads((tmp_path / stage / "rank0.sha").read_text())
        sha1 = json.loads((tmp_path / stage / "rank1.sha").read_text())
        assert sha0 == sha1, stage
        ckpt = torch.load(tmp_path / stage / "last.pt", weights_only=True)
        assert ckpt["step"] == 3
        for name, state in ckpt["nets"].items():
            net = fresh[name]
            net.load_state_dict(state)
            # rank 0's checkpoint is what both ranks trained
            assert weights_sha(net) == sha0[name]
    # Only rank 0 writes: one log, one model file.
    assert (tmp_path / "model.pt").is_file()
    assert sorted(p.name for p in (tmp_path / "bps").iterdir()) == [
        "best.pt", "last.pt", "log.jsonl", "rank0.sha", "rank1.sha"]
