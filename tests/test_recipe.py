"""The "dance" recipe: motion statistics (L_ms), ground-truth beat poses for RPS, and the flag
that gives back the paper's exact recipe."""

from __future__ import annotations

import json

import pytest
import torch

from danceanyway.errors import ConfigError
from danceanyway.losses import LossWeights, bps_loss, motion_statistics_loss, pose_motion_loss
from danceanyway.training import TrainConfig

from fixtures.cli import run_cli
from fixtures.training import tiny_cache


def waves(b: int, t: int, *, amplitude: float, seed: int) -> torch.Tensor:
    """(b, t, 1, 3) unit-ish directions swinging with a random phase per clip."""
    g = torch.Generator().manual_seed(seed)
    phase = torch.rand(b, 1, generator=g) * 2 * torch.pi
    time = torch.arange(t, dtype=torch.float32)[None] * 0.6
    x = amplitude * torch.sin(time + phase)
    return torch.stack([x, torch.ones_like(x), torch.zeros_like(x)], dim=-1)[:, :, None]


def test_motion_statistics_is_zero_on_the_target_and_the_speed_of_a_still_pose():
    target = waves(4, 30, amplitude=0.4, seed=0)
    assert float(motion_statistics_loss(target, target)) == 0.0
    still = target.mean(dim=1, keepdim=True).expand_as(target).contiguous()
    speed = target.diff(dim=1).norm(dim=-1).mean(dim=1).mean()
    accel = target.diff(dim=1).diff(dim=1).norm(dim=-1).mean(dim=1).mean()
    assert torch.isclose(motion_statistics_loss(still, target), speed + accel, atol=1e-6)
    only_speed = motion_statistics_loss(still, target, orders=(1,))
    assert torch.isclose(only_speed, speed, atol=1e-6)


def test_masked_frames_do_not_count():
    target = waves(2, 20, amplitude=0.4, seed=1)
    pred = target.clone()
    pred[:, 10:] = 0.0  # garbage where the mask is off
    mask = torch.zeros(2, 20, dtype=torch.bool)
    mask[:, :10] = True
    assert float(motion_statistics_loss(pred, target, mask=mask)) == 0.0


def _fit(loss_fn, steps: int = 300) -> float:
    """Fit one free sequence per clip to phase-random waves; return its amplitude / the target's."""
    target = waves(512, 40, amplitude=0.5, seed=2)
    # The generator cannot know the phase: one shared prediction for all clips.
    pred = torch.zeros(1, 40, 1, 3, requires_grad=True)
    with torch.no_grad():
        pred[..., 1] = 1.0
        pred[..., 0] = 0.01 * torch.randn(1, 40, 1, generator=torch.Generator().manual_seed(0))
    opt = torch.optim.Adam([pred], lr=0.02)
    for _ in range(steps):
        loss = loss_fn(pred.expand_as(target), target)
        opt.zero_grad()
        loss.backward()
        opt.step()
    return float(pred.detach()[..., 0].std() / target[..., 0].std())


def test_pose_loss_alone_collapses_to_the_mean_and_motion_statistics_keep_it_moving():
    """The mechanism of docs/findings/paper-recipe-mean-pose.md: L_pm of a phase-uncertain target is lowest for the mean
    pose; adding L_ms brings the motion back."""
    paper = _fit(lambda p, t: 5 * pose_motion_loss(p, t, kind="smooth_l1"))
    dance = _fit(lambda p, t: 5 * pose_motion_loss(p, t, kind="smooth_l1")
                 + 10 * motion_statistics_loss(p, t))
    assert paper < 0.2
    assert dance > 0.6


def test_recipes_and_the_paper_flag():
    assert TrainConfig().recipe == "dance"
    assert TrainConfig().loss_weights.ms > 0 and TrainConfig().rps_gt_beats > 0
    paper = TrainConfig(recipe="paper")
    assert paper.loss_weights == LossWeights() and paper.rps_gt_beats == 0.0
    # The dance recipe's GAN term is ten times the paper's, and its RPS keeps the last epoch.
    assert TrainConfig().loss_weights.gen == 10 * LossWeights().gen == 0.5
    assert TrainConfig().rps_keeps_last and not paper.rps_keeps_last
    assert paper.rps_dropout is None and TrainConfig().rps_dropout == 0.0
    assert TrainConfig.from_json(paper.to_json()) == paper
    with pytest.raises(ConfigError, match="recipe must be one of"):
        TrainConfig(recipe="fast")
    pred = waves(2, 20, amplitude=0.3, seed=3).expand(-1, -1, 23, -1)
    target = waves(2, 20, amplitude=0.3, seed=4).expand(-1, -1, 23, -1)
    mask = torch.ones(2, 20, dtype=torch.bool)
    assert "ms" not in bps_loss(pred, target, mask=mask)[1]
    assert "ms" in bps_loss(pred, target, mask=mask, weights=TrainConfig().loss_weights)[1]


@pytest.mark.parametrize("recipe", ["paper", "dance"])
def test_train_cli_recipe_flag(tmp_path_factory, tmp_path, recipe):
    cache = tiny_cache(tmp_path_factory)
    out = tmp_path / "run"
    proc = run_cli("train", "--data", str(cache), "--out", str(out), "--stage", "bps", "--preset", "tiny",
                   "--max-steps", "2", "--batch-size", "4", "--recipe", recipe, "--device", "cpu", "--quiet")
    assert proc.returncode == 0, proc.stderr
    steps = [json.loads(line) for line in (out / "bps" / "log.jsonl").read_text().splitlines()]
    assert all(("ms" in s) == (recipe == "dance") for s in steps if s["type"] == "step")
    state = torch.load(out / "bps" / "last.pt", map_location="cpu", weights_only=True)
    assert json.loads(state["train_config"])["recipe"] == recipe if isinstance(state["train_config"], str) \
        else state["train_config"]["recipe"] == recipe


def test_dance_recipe_standardises_the_audio_and_gives_rps_song_positions():
    from danceanyway.config import ModelConfig

    base = ModelConfig.preset("tiny")
    dance = TrainConfig().recipe_model_config(base)
    assert dance.feature_norm and dance.position_period == 3000
    assert TrainConfig(recipe="paper").recipe_model_config(base) == base
    assert not base.feature_norm and base.position_period == 0


def test_rps_frame_encoding_counts_song_frames_when_the_model_says_so():
    from danceanyway.config import ModelConfig
    from danceanyway.models import RPSGenerator
    from danceanyway.models.model import example_inputs

    cfg = ModelConfig.preset("tiny")
    x = example_inputs(cfg, batch=2, generator=torch.Generator().manual_seed(0))
    kw = dict(mfcc=x["mfcc"], chroma=x["chroma"], seed_bones=x["bones"][:, :20], beat_bones=x["beat_bones"],
              beat_frames=x["beat_frames"], beat_mask=x["beat_mask"], noise=torch.zeros(2, 70, cfg.rps_noise_dim))
    torch.manual_seed(0)
    local = RPSGenerator(cfg).eval()
    torch.manual_seed(0)
    song = RPSGenerator(cfg.replace(position_period=100)).eval()
    with torch.no_grad():
        base = local(**kw)[0]
        torch.testing.assert_close(local(**kw, frame_offset=torch.tensor([37, 5]))[0], base)  # paper: ignored
        torch.testing.assert_close(song(**kw, frame_offset=torch.tensor([0, 0]))[0], base)
        torch.testing.assert_close(song(**kw, frame_offset=torch.tensor([100, 300]))[0], base)  # modulo
        assert not torch.allclose(song(**kw, frame_offset=torch.tensor([37, 5]))[0], base)


def test_standardised_audio_encoder_sees_the_standardised_input():
    from danceanyway.models.encoders import AudioConvEncoder

    torch.manual_seed(0)
    plain = AudioConvEncoder(3, 4, kernel=3, layers=2)
    norm = AudioConvEncoder(3, 4, kernel=3, layers=2, standardize=True)
    norm.net.load_state_dict(plain.net.state_dict())
    mean, std = torch.tensor([-200.0, 5.0, 0.0]), torch.tensor([30.0, 2.0, 1.0])
    norm.set_stats(mean, std)
    x = torch.randn(2, 9, 3) * std + mean
    torch.testing.assert_close(norm(x), plain((x - mean) / std))
    assert set(norm.state_dict()) - set(plain.state_dict()) == {"mean", "std"}
    with pytest.raises(ValueError, match="without standardize"):
        plain.set_stats(mean, std)


def test_dance_recipe_model_file_carries_the_training_sets_feature_statistics(tmp_path_factory, tmp_path):
    from danceanyway.config import ClipConfig
    from danceanyway.data import ClipDataset

    cache = tiny_cache(tmp_path_factory)
    out = tmp_path / "run"
    proc = run_cli("train", "--data", str(cache), "--out", str(out), "--stage", "bps", "--preset", "tiny",
                   "--max-steps", "1", "--batch-size", "4", "--device", "cpu", "--quiet")
    assert proc.returncode == 0, proc.stderr
    payload = torch.load(out / "model.pt", map_location="cpu", weights_only=False)
    assert payload["model_config"]["feature_norm"] is True
    stats = ClipDataset(cache, "train", clip=ClipConfig()).feature_stats()
    for key in ("mfcc", "chroma"):
        mean, std = (torch.as_tensor(a, dtype=torch.float32) for a in stats[key])
        torch.testing.assert_close(payload["state_dict"][f"bps.{key}_enc.mean"], mean)
        torch.testing.assert_close(payload["state_dict"][f"bps.{key}_enc.std"], std.clamp_min(1e-3))
