"""Data-parallel training under ``torchrun``: process group from env vars, DDP wrapping, rank 0 I/O.

``torchrun --nproc-per-node N -m danceanyway train ...`` sets ``RANK``, ``WORLD_SIZE``,
``LOCAL_RANK``, ``MASTER_ADDR`` and ``MASTER_PORT``; without them training is single-process and
nothing here touches ``torch.distributed``. The backend is NCCL on CUDA and gloo on CPU.
Only rank 0 writes checkpoints, logs and the model file; every rank holds the same weights
because DDP broadcasts rank 0's parameters at wrap time and averages gradients every step.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass

import torch
import torch.distributed as dist
from torch.nn.parallel import DistributedDataParallel

from ..devices import resolve_device

#: When set to 1, every rank writes ``RUN/<stage>/rank<k>.sha`` (a hash of its trained weights)
#: at the end of a stage, so tests can check that the ranks agree.
RANK_SHA_ENV = "DANCEANYWAY_RANK_SHA"


@dataclass(frozen=True)
class DistInfo:
    """Where this process sits in the job."""

    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    device: torch.device = torch.device("cpu")

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    @property
    def distributed(self) -> bool:
        return self.world_size > 1


def setup_distributed(device: str = "auto") -> DistInfo:
    """Join the ``torchrun`` process group if the env vars say so; else a single process."""
    world_size = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    local_rank = int(os.environ.get("LOCAL_RANK", "0"))
    dev = resolve_device(device, local_rank=local_rank)
    if world_size <= 1:
        return DistInfo(device=dev)
    if not dist.is_initialized():
        backend = "nccl" if dev.type == "cuda" else "gloo"
        if dev.type == "cuda":
            torch.cuda.set_device(dev)
        dist.init_process_group(backend=backend, rank=rank, world_size=world_size)
    return DistInfo(rank=rank, world_size=world_size, local_rank=local_rank, device=dev)


def wrap(module: torch.nn.Module, info: DistInfo) -> torch.nn.Module:
    """DDP-wrap ``module`` when running distributed; the module itself otherwise."""
    if not info.distributed:
        return module

    ids = [info.device.index] if info.device.type == "cuda" else None
    return DistributedDataParallel(module, device_ids=ids)


def unwrap(module: torch.nn.Module) -> torch.nn.Module:
    """The bare module inside a DDP wrapper."""
    return module.module if hasattr(module, "module") else module


def barrier(info: DistInfo) -> None:
    if info.distributed and dist.is_initialized():
        dist.barrier()


def all_reduce_mean(value: float, info: DistInfo) -> float:
    """Mean of a Python number over ranks (validation losses, so every rank agrees on "best")."""
    if not info.distributed:
        return float(value)
    t = torch.tensor([float(value)], dtype=torch.float64, device=info.device)
    dist.all_reduce(t)
    return float(t.item()) / info.world_size


def cleanup(info: DistInfo) -> None:
    """Wait for every rank, then leave the process group."""
    if info.distributed and dist.is_initialized():
        dist.barrier()
        dist.destroy_process_group()


def weights_sha(module: torch.nn.Module) -> str:
    """SHA-256 over the parameters and buffers of ``module`` in key order."""
    h = hashlib.sha256()
    for key, value in sorted(unwrap(module).state_dict().items()):
        h.update(key.encode())
        h.update(value.detach().cpu().contiguous().reshape(-1).view(torch.uint8).numpy().tobytes())
    return h.hexdigest()
