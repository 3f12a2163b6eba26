"""Three-stage training end to end: BPS, then RPS (generator + discriminator, with RTC), then the
trajectory, then the model file.

:func:`train` runs the stages of :mod:`danceanyway.training.stages` in order on the loop of
:mod:`danceanyway.training.loop`, and :func:`write_model_file` puts their best weights, the
configs and a seed bank into ``RUN/model.pt``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch

from ..checkpoint import save_checkpoint
from ..data import ClipDataset, read_cache_index
from ..models import DanceAnyWayModel
from ..config import NO_BPS, AudioConfig, ClipConfig
from ..errors import ConfigError
from . import distributed as ddp
from .config import STAGES, TrainConfig
from .state import load_train_state, restore_nets

from .loop import BEST, STAGE_NETS, StageResult, derive_seed, resolve_clip_config
from .stages import TRAINERS, local_root

MODEL_FILE = "model.pt"


def build_seed_bank(dataset: Any, *, size: int, seed: int, seed_frames: int,
                    per_genre: bool = False) -> dict[str, torch.Tensor]:
    """Up to ``size`` seed windows from ``dataset`` (the training split), window-local root;
    ``per_genre``: up to ``max(size // genres, 8)`` windows of each genre of the dataset, their
    genres (``generate --genre`` starts from one of its genre) and whether each was danced to
    its own song (the clips the "no genre" slot learnt on: a dance without ``--genre`` starts
    from one of those).

    Returns
    -------
    dict
        ``bones (S, T_S, 23, 3) f32``, ``root (S, T_S, 3) f32`` with ``root[:, 0, [0, 2]] == 0``;
        with ``per_genre`` also ``genre (S,) int64`` (``danceanyway.genres`` indices) and
        ``own_music (S,) bool``.
    """
    g = torch.Generator().manual_seed(derive_seed(seed, "seed-bank"))
    shuffled = torch.randperm(len(dataset), generator=g).tolist()
    if per_genre:
        by_genre: dict[int, list[int]] = {}
        for i in shuffled:
            by_genre.setdefault(dataset.genre_of(i), []).append(i)
        each = max(size // max(len(by_genre), 1), 8)
        order = [i for genre in sorted(by_genre) for i in by_genre[genre][:each]]
    else:
        order = shuffled[:size]
    bones, roots, labels, own = [], [], [], []
    for i in sorted(order):
        item = dataset[i]
        bones.append(torch.as_tensor(item["bones"][:seed_frames], dtype=torch.float32))
        roots.append(torch.as_tensor(item["root"][:seed_frames], dtype=torch.float32))
        labels.append(int(item["genre"]))
        own.append(bool(item["own_music"]))
    root = local_root(torch.stack(roots))
    bank = {"bones": torch.stack(bones), "root": root}
    if per_genre:
        bank["genre"] = torch.tensor(labels, dtype=torch.int64)
        bank["own_music"] = torch.tensor(own, dtype=torch.bool)
    return bank


def write_model_file(run_dir: str | os.PathLike, *, cache_dir: str | os.PathLike, model_config: Any,
                     train_config: TrainConfig, clip_config: ClipConfig,
                     stages: tuple[str, ...] = STAGES) -> Path:
    """Write ``RUN/model.pt`` (``kind="model"``) from the best checkpoint of every trained stage.

    Only stages in ``stages`` whose ``best.pt`` exists are included; their names are listed in
    the file's ``stages``.
    """

    run_dir = Path(run_dir)
    model = DanceAnyWayModel(model_config)
    trained = []
    for stage in STAGES:
        path = run_dir / stage / BEST
        if stage not in stages or not path.is_file():
            continue
        payload = load_train_state(path, stage=stage, model_config=model_config.to_dict())
        restore_nets(payload, {name: getattr(model, name) for name in STAGE_NETS[stage]}, path=path)
        trained.append(stage)
    index = read_cache_index(cache_dir)
    bank = build_seed_bank(ClipDataset(cache_dir, "train", clip=clip_config),
                           size=train_config.seed_bank_size, seed=train_config.seed,
                           seed_frames=clip_config.seed_frames, per_genre=model_config.genres > 0)
    payload = model.model_payload(audio_config=AudioConfig.from_dict(index["audio_config"]),
                                  clip_config=clip_config, stages=trained, seed_bank=bank)
    # Tells the pipeline (and a reader) that an ablated run made this file.
    payload["ablation"] = train_config.ablation
    return save_checkpoint(run_dir / MODEL_FILE, payload)


def stages_to_run(stage: str, ablation: str) -> tuple[str, ...]:
    """``"all"`` → bps, rps, traj (rps, traj under ablation no-bps); else just ``stage``."""
    if stage == "all":
        return tuple(s for s in STAGES if not (s == "bps" and ablation == NO_BPS))
    if stage not in STAGES:
        raise ConfigError(f"--stage must be one of {list(STAGES) + ['all']}, got {stage!r}")
    if stage == "bps" and ablation == NO_BPS:
        raise ConfigError("--stage bps with --ablation no-bps: the -BPS ablation trains no BPS")
    return (stage,)


def train(*, cache_dir: str | os.PathLike, run_dir: str | os.PathLike, stage: str, model_config: Any,
          train_config: TrainConfig, clip_config: ClipConfig | None = None,
          device: str = "auto", resume: bool = False, overwrite: bool = False,
          max_steps: int | None = None, quiet: bool = False,
          init: str | os.PathLike | None = None) -> list[StageResult]:
    """Train one stage or all three in order, then write ``RUN/model.pt`` after each.

    ``init``: a model file whose networks each stage starts from (fine-tuning; the genre input
    of ``train_config.genres`` may be new), instead of the seed's initial weights.

    Joins the ``torchrun`` process group when launched by it (see :mod:`.distributed`).
    Returns one :class:`StageResult` per stage that ran; stops after an interrupted stage.
    """

    read_cache_index(cache_dir)  # a missing or foreign cache fails before any process group
    model_config = train_config.recipe_model_config(model_config)
    clip_config = resolve_clip_config(model_config, clip_config)
    todo = stages_to_run(stage, train_config.ablation)
    info = ddp.setup_distributed(device)
    results: list[StageResult] = []
    try:
        for name in todo:
            trainer = TRAINERS[name](cache_dir=cache_dir, run_dir=run_dir, model_config=model_config,
                                     train_config=train_config, clip_config=clip_config, dist=info,
                                     max_steps=max_steps, quiet=quiet, init=init)
            result = trainer.fit(resume=resume, overwrite=overwrite)
            results.append(result)
            if result.interrupted:
                break
            if info.is_main:
                allowed = tuple(s for s in STAGES if not (s == "bps" and train_config.ablation == NO_BPS))
                write_model_file(run_dir, cache_dir=cache_dir, model_config=model_config,
                                 train_config=train_config, clip_config=clip_config, stages=allowed)
            ddp.barrier(info)
    finally:
        ddp.cleanup(info)
    return results
