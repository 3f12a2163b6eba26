"""ModelConfig (danceanyway/config.py): the paper's sizes, presets, JSON round trip, rejections."""

from __future__ import annotations

import pytest

from danceanyway.config import ModelConfig
from danceanyway.errors import ConfigError

TINY = ModelConfig.preset("tiny")


def test_paper_preset_has_the_paper_sizes():
    cfg = ModelConfig.preset("paper")
    assert cfg == ModelConfig()
    assert (cfg.d_mfcc, cfg.d_chroma_bps, cfg.d_chroma_rps, cfg.d_pose) == (32, 4, 6, 16)
    assert (cfg.bps_heads, cfg.bps_blocks, cfg.rps_heads, cfg.rps_blocks) == (4, 6, 8, 6)
    assert (cfg.z_heads, cfg.z_blocks, cfg.u_heads, cfg.u_blocks) == (3, 8, 3, 4)
    assert (cfg.traj_enc_heads, cfg.traj_enc_blocks, cfg.traj_dec_heads, cfg.traj_dec_blocks) == (4, 6, 1, 8)
    assert (cfg.bps_width, cfg.rps_width, cfg.d_z) == (52, 64, 48)
    assert (cfg.mfcc_channels, cfg.chroma_channels, cfg.max_beats) == (60, 12, 20)


def test_config_json_round_trip_and_rejections():
    for name in ("paper", "tiny"):
        cfg = ModelConfig.preset(name)
        assert ModelConfig.from_json(cfg.to_json()) == cfg
    with pytest.raises(ConfigError, match="unknown keys \\['width'\\]"):
        ModelConfig.from_dict({**TINY.to_dict(), "width": 3})
    with pytest.raises(ConfigError, match="bps_width = 52 is not divisible by bps_heads = 5"):
        ModelConfig(bps_heads=5)
    with pytest.raises(ConfigError, match="d_pose must be a positive int, got 0"):
        ModelConfig(d_pose=0)
    with pytest.raises(ConfigError, match="dropout must be in \\[0, 1\\), got 1.5"):
        ModelConfig(dropout=1.5)
    with pytest.raises(ConfigError, match="audio_kernel must be odd"):
        ModelConfig(audio_kernel=4)
    with pytest.raises(ConfigError, match="need clip_frames <= max_frames"):
        ModelConfig(clip_frames=600)
    with pytest.raises(ConfigError, match="seed_beats \\(20\\) must be < max_beats"):
        ModelConfig(seed_beats=20)
    with pytest.raises(ConfigError, match="unknown model preset 'huge'"):
        ModelConfig.preset("huge")
