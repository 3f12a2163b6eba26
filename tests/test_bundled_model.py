"""The bundled demo model and song: what `danceanyway demo` and a plain `generate` rely on."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from danceanyway.checkpoint import NO_GENRE_NETWORKS, load_checkpoint
from danceanyway.genres import GENRES
from danceanyway.model_file import BUNDLED_CHECKPOINT, BUNDLED_SONG
from danceanyway.dancer import generate

MAX_BYTES = 25 * 1024 * 1024


def test_bundled_model_is_a_complete_paper_preset_model_file():
    assert BUNDLED_CHECKPOINT.is_file() and BUNDLED_SONG.is_file()
    assert BUNDLED_CHECKPOINT.stat().st_size <= MAX_BYTES
    # plain tensors and dicts only: loadable without unpickling arbitrary objects
    payload = torch.load(BUNDLED_CHECKPOINT, map_location="cpu", weights_only=True)
    assert payload["kind"] == "model"
    assert list(payload["stages"]) == ["bps", "rps", "traj"]
    assert payload.get("ablation", "none") == "none"
    from danceanyway.config import ModelConfig
    from danceanyway.training import TrainConfig

    # The paper's sizes, with the input settings the dance recipe adds and the genre input
    # (docs/design/training.md, docs/design/genres.md).
    assert ModelConfig.from_dict(payload["model_config"]) == \
        TrainConfig(recipe="dance", genres=True).recipe_model_config(ModelConfig.preset("paper"))
    # ... and the networks that dance without --genre: the genre at their inputs only
    no_genre = payload[NO_GENRE_NETWORKS]
    assert ModelConfig.from_dict(no_genre["model_config"]) == TrainConfig(
        recipe="dance", genres=True, genre_film=False).recipe_model_config(ModelConfig.preset("paper"))
    assert list(no_genre["stages"]) == ["bps", "rps", "traj"]
    bank = payload["seed_bank"]
    assert bank["bones"].ndim == 4 and bank["bones"].shape[1:] == (20, 23, 3)
    # every genre has seed windows of its own
    assert sorted(set(bank["genre"].tolist())) == list(range(len(GENRES)))
    load_checkpoint(BUNDLED_CHECKPOINT, require=("state_dict", "seed_bank"))


def test_bundled_model_dances_to_the_bundled_song():
    dance = generate(BUNDLED_SONG, end=8.0, fps=30, seed=0)
    joints = dance.joints
    assert joints.shape == (240, 24, 3) and np.isfinite(joints).all()
    # on the floor and upright: feet never below it, head above the pelvis, a human height
    assert joints[..., 1].min() >= -1e-4
    head, pelvis = joints[:, 15, 1], joints[:, 0, 1]
    assert (head > pelvis).mean() > 0.95
    assert 1.2 < np.median(head - joints[..., 1].min(axis=1)) < 1.9
    # it dances: the body moves, and stays near where it started
    speed = np.linalg.norm(np.diff(joints, axis=0), axis=-1).mean(axis=1) * dance.fps
    assert speed.mean() > 0.1  # m/s, averaged over joints
    # ... and not only travels: the limbs move about the pelvis at a dancer's speed (the real
    # ballroom dancers it was trained on: 0.4-0.6 m/s; the old mean-pose model: 0.10 m/s).
    body = np.linalg.norm(np.diff(joints - joints[:, :1], axis=0), axis=-1).mean() * dance.fps
    assert body > 0.25
    assert np.abs(joints[:, 0, [0, 2]] - joints[0, 0, [0, 2]]).max() < 3.0
    assert dance.beat_times.size >= 8  # the example song is 110 BPM: ~14 beats in 8 s


def test_bundled_model_dances_a_genre_asked_for():
    krump = generate(BUNDLED_SONG, end=8.0, fps=30, seed=0, genre="krump")
    waltz = generate(BUNDLED_SONG, end=8.0, fps=30, seed=0, genre="waltz")
    assert krump.metadata["genre"] == "krump" and waltz.metadata["genre"] == "waltz"
    assert krump.metadata["genre_seen"] in GENRES
    # a different dance, not the same one relabelled
    rel = [d.joints - d.joints[:, :1] for d in (krump, waltz)]
    assert np.linalg.norm(rel[0] - rel[1], axis=-1).mean() > 0.03

