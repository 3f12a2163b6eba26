"""Training checkpoints (``kind="train"``): everything needed to continue a stage bit for bit.

A training checkpoint holds, as plain dicts and tensors (``torch.load(weights_only=True)``
reads it): the configs, the weights of the nets the stage trains, their optimiser states, the
number of finished epochs, the optimiser step, the best validation loss so far and the RNG
states of torch (CPU and CUDA), numpy and Python. RNG states are stored as tensors because
pickled tuples would break ``weights_only`` loading.

Files of one stage live in ``RUN/<stage>/``: ``last.pt`` (written at every epoch boundary) and
``best.pt`` (the epoch with the lowest validation loss).
"""

from __future__ import annotations

import os
import random
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import torch

from ..checkpoint import load_checkpoint, save_checkpoint
from ..config import ModelConfig
from ..errors import CheckpointError, ConfigError

TRAIN_KIND = "train"
_REQUIRED = ("kind", "stage", "model_config", "train_config", "nets", "optimizers",
             "epoch", "step", "best_val", "rng")


def rng_state() -> dict[str, Any]:
    """The global RNG states of torch, numpy and Python, as tensors and plain numbers."""
    np_state = np.random.get_state()
    py_version, py_internal, py_gauss = random.getstate()
    state: dict[str, Any] = {
        "torch": torch.get_rng_state(),
        "numpy": {
            "keys": torch.from_numpy(np.asarray(np_state[1], dtype=np.int64)),
            "pos": int(np_state[2]),
            "has_gauss": int(np_state[3]),
            "cached_gaussian": float(np_state[4]),
        },
        "python": {
            "version": int(py_version),
            "internal": torch.tensor(py_internal, dtype=torch.int64),
            "gauss_next": py_gauss,
        },
    }
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        state["cuda"] = list(torch.cuda.get_rng_state_all())
    return state


def set_rng_state(state: Mapping[str, Any]) -> None:
    """Restore the global RNG states saved by :func:`rng_state`."""
    torch.set_rng_state(state["torch"].to(torch.uint8).cpu())
    npst = state["numpy"]
    np.random.set_state(("MT19937", npst["keys"].numpy().astype(np.uint32), int(npst["pos"]),
                         int(npst["has_gauss"]), float(npst["cached_gaussian"])))
    py = state["python"]
    random.setstate((int(py["version"]), tuple(int(v) for v in py["internal"].tolist()),
                     py["gauss_next"]))
    if "cuda" in state and torch.cuda.is_available():
        cuda_states = [s.to(torch.uint8).cpu() for s in state["cuda"]]
        if len(cuda_states) == torch.cuda.device_count():
            torch.cuda.set_rng_state_all(cuda_states)


def _unwrap(module: torch.nn.Module) -> torch.nn.Module:
    return module.module if hasattr(module, "module") else module


def _cpu_state_dict(module: torch.nn.Module) -> dict[str, torch.Tensor]:
    return {k: v.detach().cpu().clone() for k, v in _unwrap(module).state_dict().items()}


def save_train_state(path: str | os.PathLike, *, stage: str, configs: Mapping[str, dict],
                     nets: Mapping[str, torch.nn.Module],
                     optimizers: Mapping[str, torch.optim.Optimizer], epoch: int, step: int,
                     best_val: float, best_epoch: int, finished: bool,
                     extra: Mapping[str, Any] | None = None) -> Path:
    """Write a training checkpoint atomically.

    Parameters
    ----------
    path : path-like
        Destination (``RUN/<stage>/last.pt`` or ``best.pt``).
    stage : str
        ``"bps"``, ``"rps"`` or ``"traj"``.
    configs : mapping
        ``{"model_config": dict, "train_config": dict, "clip_config": dict, "audio_config": dict}``.
    nets, optimizers : mapping
        The nets the stage trains (DDP-wrapped or not) and their optimisers, by name.
    epoch : int
        Number of finished epochs; training resumes at this epoch index.
    step : int
        Optimiser steps taken so far in this stage.
    best_val, best_epoch : float, int
        Lowest validation loss so far and the epoch (1-based) that reached it.
    finished : bool
        Whether the stage ran to its planned end.
    """
    payload: dict[str, Any] = {
        "kind": TRAIN_KIND,
        "stage": stage,
        **{k: dict(v) for k, v in configs.items()},
        "nets": {name: _cpu_state_dict(net) for name, net in nets.items()},
        "optimizers": {name: opt.state_dict() for name, opt in optimizers.items()},
        "epoch": int(epoch),
        "step": int(step),
        "best_val": float(best_val),
        "best_epoch": int(best_epoch),
        "finished": bool(finished),
        "rng": rng_state(),
    }
    if extra:
        payload.update(extra)
    return save_checkpoint(path, payload)


def load_train_state(path: str | os.PathLike, *, stage: str,
                     model_config: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Read and check a training checkpoint of ``stage``.

    Raises
    ------
    CheckpointError
        If the file is missing, corrupt, not a training checkpoint, of another stage, or (when
        ``model_config`` is given) was trained with different network sizes.
    """
    payload = load_checkpoint(path, require=_REQUIRED)
    if payload["kind"] != TRAIN_KIND:
        raise CheckpointError(f"{path}: kind is {payload['kind']!r}, expected a training checkpoint ({TRAIN_KIND!r})")
    if payload["stage"] != stage:
        raise CheckpointError(f"{path}: checkpoint of stage {payload['stage']!r}, expected {stage!r}")
    if model_config is not None:
        check_model_config(payload, model_config, path=path)
    return payload


def check_model_config(payload: Mapping[str, Any], model_config: Mapping[str, Any], *,
                       path: str | os.PathLike) -> None:
    """CheckpointError unless the checkpoint was trained with ``model_config``'s network sizes
    (a key the checkpoint predates counts as its default)."""
    try:
        trained = ModelConfig.from_dict(dict(payload["model_config"])).to_dict()
    except ConfigError as exc:
        raise CheckpointError(f"{path}: {exc}") from None
    if trained != dict(model_config):
        diff = sorted(k for k in set(trained) | set(model_config)
                      if trained.get(k) != model_config.get(k))
        raise CheckpointError(
            f"{path}: trained with a different model config (keys {diff[:6]} differ); "
            f"use the same --preset or start a new run")


def restore_nets(payload: Mapping[str, Any], nets: Mapping[str, torch.nn.Module], *,
                 path: str | os.PathLike) -> None:
    """Load the weights of ``payload["nets"]`` into ``nets``; CheckpointError if they do not fit."""
    for name, net in nets.items():
        if name not in payload["nets"]:
            raise CheckpointError(f"{path}: holds no weights for {name!r} (has {sorted(payload['nets'])})")
        try:
            _unwrap(net).load_state_dict(payload["nets"][name])
        except RuntimeError as exc:
            first = str(exc).strip().splitlines()[0]
            raise CheckpointError(f"{path}: weights of {name!r} do not fit the model ({first[:160]})") from None


def restore_optimizers(payload: Mapping[str, Any], optimizers: Mapping[str, torch.optim.Optimizer],
                       *, path: str | os.PathLike) -> None:
    """Load optimiser states; CheckpointError if they do not match the parameters."""
    for name, opt in optimizers.items():
        if name not in payload["optimizers"]:
            raise CheckpointError(f"{path}: holds no optimiser state for {name!r}")
        try:
            opt.load_state_dict(payload["optimizers"][name])
        except (ValueError, KeyError, RuntimeError) as exc:
            raise CheckpointError(f"{path}: optimiser state of {name!r} does not fit ({exc})") from None
