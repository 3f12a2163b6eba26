"""The loop every training stage shares: epochs, validation, best/last checkpoints, logging,
resume, SIGINT/SIGTERM, DDP.

Reproducibility: data order, dropout, RPS noise and the RTC reference segment all come from
RNGs re-seeded from ``(seed, stage, epoch, rank)`` at the start of every epoch, so a run resumed
from an epoch-boundary checkpoint is bit-identical to one that never stopped (on CPU).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import random
import signal
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import torch
from torch import nn
from torch.utils.data import DataLoader
from torch.utils.data.distributed import DistributedSampler
from tqdm.auto import tqdm

from ..checkpoint import load_checkpoint
from ..data import ClipDataset, read_cache_index
from ..config import AudioConfig, ClipConfig, ModelConfig
from ..errors import CheckpointError, ConfigError, DatasetError, OutputExistsError
from ..genres import AUTO
from ..io import atomic_write_text
from . import distributed as ddp
from .config import GENRE_DROPOUT, GENRE_LR_SCALE, TrainConfig
from .state import check_model_config, load_train_state, restore_nets, restore_optimizers, save_train_state

#: The nets each stage trains; names are the attributes of ``DanceAnyWayModel``.
STAGE_NETS: dict[str, tuple[str, ...]] = {"bps": ("bps",), "rps": ("rps", "disc"), "traj": ("traj",)}
LAST, BEST, LOG = "last.pt", "best.pt", "log.jsonl"


def derive_seed(seed: int, *parts: object) -> int:
    """A 63-bit seed from ``seed`` and any labels, stable across Python runs (no ``hash()``)."""
    digest = hashlib.sha256(repr((int(seed),) + parts).encode()).digest()
    return int.from_bytes(digest[:8], "little") & (2**63 - 1)


def resolve_clip_config(model_config: Any, clip_config: ClipConfig | None) -> ClipConfig:
    """The clip geometry of ``model_config`` (T, T_S, |B|, |B_S|), checked against ``clip_config``.

    The networks are built for one window size, so the training clips must have it; only the
    stride between clips is free.
    """
    geometry = {k: getattr(model_config, k) for k in ("clip_frames", "seed_frames", "max_beats", "seed_beats")
                if hasattr(model_config, k)}
    if clip_config is None:
        return ClipConfig(**geometry)
    clash = {k: (getattr(clip_config, k), v) for k, v in geometry.items() if getattr(clip_config, k) != v}
    if clash:
        raise ConfigError("clip_config does not match the model config: "
                          + ", ".join(f"{k} {a} != {b}" for k, (a, b) in clash.items()))
    return clip_config


@dataclass
class StageResult:
    """What one call of :meth:`StageTrainer.fit` did."""

    stage: str
    epochs_done: int
    steps: int
    best_val: float
    best_epoch: int
    skipped: bool = False  # already finished, nothing trained
    interrupted: bool = False
    signum: int = 0  # the signal that interrupted it (SIGINT 2, SIGTERM 15)


@dataclass
class _RunState:
    """Where a stage's loop stands: finished epochs, optimiser steps, the best validation."""

    epochs_done: int = 0
    step: int = 0
    best_val: float = math.inf
    best_epoch: int = 0
    epoch: int = 0  # the epoch being trained (0-based)
    epoch_start: float = 0.0
    skipped: bool = False
    signum: int = 0


class _GracefulInterrupt:
    """First Ctrl-C asks the loop to stop after the current step; a second one aborts at once.

    Only installed in the main thread of a single-process run: under torchrun every rank would
    see the signal at a different step and deadlock in the next all-reduce.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled and threading.current_thread() is threading.main_thread()
        self.requested = False
        self.signum = 0  # the signal that asked to stop
        self._previous: dict[int, Any] = {}

    def _handler(self, signum: int, frame: Any) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested, self.signum = True, signum
        print("\ninterrupt: stopping after this step; last.pt keeps the last finished epoch "
              "(continue with --resume; Ctrl-C again to abort now)", file=sys.stderr)

    def __enter__(self) -> "_GracefulInterrupt":
        if self.enabled:
            self._previous = {s: signal.signal(s, self._handler) for s in self.SIGNALS}
        return self

    def __exit__(self, *exc: Any) -> None:
        if self.enabled:
            for s, handler in self._previous.items():
                signal.signal(s, handler)


class _Log:
    """``log.jsonl`` (one JSON object a line) plus TensorBoard when it is installed; rank 0 only."""

    def __init__(self, stage_dir: Path, *, enabled: bool, keep_until_step: int | None) -> None:
        self.enabled = enabled
        self.path = stage_dir / LOG
        self.tb = None
        if not enabled:
            return
        stage_dir.mkdir(parents=True, exist_ok=True)
        kept: list[str] = []
        if keep_until_step is not None and self.path.is_file():
            # Resuming: drop records written after the checkpoint, they are about to be redone.
            for line in self.path.read_text(encoding="utf-8").splitlines():
                try:
                    rec = json.loads(line)
                except json.JSONDecodeError:
                    continue  # a line cut short by a kill
                if rec.get("step", 0) <= keep_until_step:
                    kept.append(line)
        atomic_write_text(self.path, "".join(f"{line}\n" for line in kept))
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError:  # tensorboard is optional
            SummaryWriter = None  # type: ignore[assignment]
        if SummaryWriter is not None:
            self.tb = SummaryWriter(str(stage_dir / "tb"))

    def write(self, record: dict[str, Any]) -> None:
        if not self.enabled:
            return
        with open(self.path, "a", encoding="utf-8") as fh:
            fh.write(json.dumps(record, sort_keys=True) + "\n")
        if self.tb is not None:
            step = record.get("step", 0)
            for key, value in record.items():
                if isinstance(value, (int, float)) and key not in ("step", "epoch"):
                    self.tb.add_scalar(f"{record.get('type', 'x')}/{key}", value, step)

    def close(self) -> None:
        if self.tb is not None:
            self.tb.close()


def _to_device(batch: Mapping[str, Any], device: torch.device) -> dict[str, Any]:
    return {k: v.to(device, non_blocking=True) if torch.is_tensor(v) else v for k, v in batch.items()}


class StageTrainer:
    """The loop shared by the three stages.

    Subclasses set :attr:`stage`, build their nets in :meth:`build` and implement
    :meth:`train_step` (one optimiser update on a batch, returns float losses) and
    :meth:`val_loss` (a scalar tensor on a batch, nets in eval mode, no grad).

    Parameters
    ----------
    cache_dir : path-like
        A cache written by ``danceanyway prepare`` (never re-extracts audio).
    run_dir : path-like
        The run folder; this stage writes ``run_dir/<stage>/``.
    model_config : ModelConfig
    train_config : TrainConfig
    clip_config : ClipConfig, optional
    dist : DistInfo, optional
        From :func:`danceanyway.training.distributed.setup_distributed`; single CPU process if None.
    max_steps : int, optional
        Stop the stage after this many optimiser steps (tests, benchmarks).
    quiet : bool
        No progress bar.
    """

    stage = ""

    def __init__(self, *, cache_dir: str | os.PathLike, run_dir: str | os.PathLike, model_config: Any,
                 train_config: TrainConfig, clip_config: ClipConfig | None = None,
                 dist: ddp.DistInfo | None = None, max_steps: int | None = None,
                 quiet: bool = False, init: str | os.PathLike | None = None) -> None:

        if max_steps is not None and (not isinstance(max_steps, int) or max_steps <= 0):
            raise ConfigError(f"max_steps must be a positive integer, got {max_steps!r}")
        self.cache_dir = Path(cache_dir)
        self.run_dir = Path(run_dir)
        self.stage_dir = self.run_dir / self.stage
        self.model_config = model_config
        self.train_config = train_config
        self.clip_config = resolve_clip_config(model_config, clip_config)
        self.dist = dist or ddp.DistInfo()
        self.device = self.dist.device
        self.max_steps = max_steps
        self.quiet = quiet
        self.hyper = train_config.stage(self.stage)
        index = read_cache_index(self.cache_dir)
        self.audio_config = AudioConfig.from_dict(index["audio_config"])

        self.train_set = ClipDataset(self.cache_dir, "train", clip=self.clip_config,
                                     balance_genres=model_config.genres > 0)
        if len(self.train_set) == 0:
            raise DatasetError(f"{self.cache_dir}: the train split has no clips of "
                               f"{self.clip_config.clip_frames} frames")
        self.val_set = ClipDataset(self.cache_dir, "val", clip=self.clip_config)

        # Initial weights depend only on the seed and the stage, never on what ran before.
        torch.manual_seed(derive_seed(train_config.seed, self.stage, "init"))
        self.nets: dict[str, nn.Module] = {}
        self.build()
        self.set_feature_stats()
        if init is not None:
            self.init_from(init)
        for net in self.nets.values():
            net.to(self.device)
        self.bare = dict(self.nets)  # unwrapped, for eval and checkpoints
        self.nets = {name: ddp.wrap(net, self.dist) for name, net in self.nets.items()}
        self.optimizers = self.build_optimizers()
        # Per-epoch RNGs for noise and the RTC reference; devices follow the data.
        self.noise_gen = torch.Generator(device=self.device)
        self.cpu_gen = torch.Generator()

    # -- to override ---------------------------------------------------------------------------
    def build(self) -> None:
        raise NotImplementedError

    def build_optimizers(self) -> dict[str, torch.optim.Optimizer]:
        name = STAGE_NETS[self.stage][0]
        return {name: torch.optim.Adam(self.param_groups(self.nets[name], self.hyper.lr), betas=self.hyper.betas)}

    def train_step(self, batch: dict[str, Any]) -> dict[str, float]:
        raise NotImplementedError

    def val_loss(self, batch: dict[str, Any]) -> torch.Tensor:
        raise NotImplementedError

    # -- helpers -------------------------------------------------------------------------------
    def autocast(self) -> contextlib.AbstractContextManager:
        """bf16 autocast on CUDA (where supported); a no-op on CPU."""
        if self.device.type == "cuda" and torch.cuda.is_bf16_supported():
            return torch.autocast(device_type="cuda", dtype=torch.bfloat16)
        return contextlib.nullcontext()

    def load_frozen(self, stage: str, net: nn.Module) -> nn.Module:
        """Load ``net`` from the best checkpoint of an earlier stage, in eval mode, no grad."""
        path = self.run_dir / stage / BEST
        if not path.is_file():
            raise CheckpointError(
                f"{path}: not found; stage {self.stage!r} trains on the outputs of stage "
                f"{stage!r}: train it first (--stage {stage}) or use --stage all")
        payload = load_train_state(path, stage=stage, model_config=self.model_config.to_dict())
        restore_nets(payload, {STAGE_NETS[stage][0]: net}, path=path)
        net.to(self.device).eval().requires_grad_(False)
        return net

    def _configs(self) -> dict[str, dict]:
        return {"model_config": self.model_config.to_dict(), "train_config": self.train_config.to_dict(),
                "clip_config": self.clip_config.to_dict(), "audio_config": self.audio_config.to_dict()}

    def _seed_epoch(self, epoch: int) -> None:
        base = derive_seed(self.train_config.seed, self.stage, epoch, self.dist.rank)
        torch.manual_seed(base)
        np.random.seed(base % 2**32)
        random.seed(base)
        self.noise_gen.manual_seed(derive_seed(base, "noise"))
        self.cpu_gen.manual_seed(derive_seed(base, "cpu"))

    def _loader(self, dataset: Any, *, shuffle: bool) -> tuple[torch.utils.data.DataLoader, Any]:
        # One sampler class for 1 and N processes: the shuffle order is a function of
        # (seed, epoch) only, which is what makes resuming bit-exact.
        sampler = DistributedSampler(dataset, num_replicas=self.dist.world_size, rank=self.dist.rank,
                                     shuffle=shuffle, seed=derive_seed(self.train_config.seed, self.stage) % 2**31)
        loader = DataLoader(dataset, batch_size=self.hyper.batch_size, sampler=sampler,
                            num_workers=self.train_config.num_workers,
                            pin_memory=self.device.type == "cuda", drop_last=False)
        return loader, sampler

    def set_feature_stats(self) -> None:
        """Give the audio encoders of the nets this stage trains the training set's feature
        statistics (``ModelConfig.feature_norm``); frozen upstream nets bring their own."""
        if not self.model_config.feature_norm:
            return
        stats = self.train_set.feature_stats()
        for net in self.nets.values():
            for key in ("mfcc", "chroma"):
                encoder = getattr(net, f"{key}_enc", None)
                if encoder is not None:
                    encoder.set_stats(*(torch.from_numpy(a) for a in stats[key]))

    def init_from(self, path: str | os.PathLike) -> None:
        """Start this stage's networks from a model file's (``--init``): the same networks, or
        the same without a genre input, whose genre vectors then start at zero. The file's
        feature statistics come with its weights."""
        payload = load_checkpoint(path)
        if payload.get("kind") != "model" or not {"model_config", "state_dict"} <= set(payload):
            raise CheckpointError(f"{path}: kind={payload.get('kind')!r}; --init takes a model file "
                                  f"(kind='model', RUN/model.pt)")
        try:
            theirs = ModelConfig.from_dict(dict(payload["model_config"]))
        except ConfigError as exc:
            raise CheckpointError(f"{path}: {exc}") from None
        ours = self.model_config
        relaxed = ("genres", "genre_film", "dropout")
        if theirs.replace(**{k: getattr(ours, k) for k in relaxed}) != ours:
            mine = ours.to_dict()
            diff = [k for k, v in theirs.to_dict().items() if k not in relaxed and v != mine[k]]
            raise CheckpointError(f"{path}: --init needs a model of the same networks; {', '.join(diff[:6])} differ")
        for name in STAGE_NETS[self.stage]:
            prefix = f"{name}."
            state = {k[len(prefix):]: v for k, v in payload["state_dict"].items() if k.startswith(prefix)}
            result = self.nets[name].load_state_dict(state, strict=False)
            missing = [k for k in result.missing_keys if not k.startswith("genre")]
            if missing or result.unexpected_keys:
                raise CheckpointError(f"{path}: weights of {name!r} do not fit "
                                      f"({(missing + list(result.unexpected_keys))[:3]})")
        self._say(f"{self.stage}: starting from {path}")

    def genre_input(self, batch: dict[str, Any]) -> torch.Tensor | None:
        """The clips' genres for a model with a genre input (None without one); while training
        a :data:`GENRE_DROPOUT` share of the clips danced to their own song is hidden (the "no
        genre" slot: there the music says the genre)."""
        if self.model_config.genres == 0:
            return None
        genre = batch["genre"]
        if any(net.training for net in self.bare.values()):
            hide = torch.rand(genre.shape, generator=self.noise_gen, device=self.noise_gen.device)
            hide = (hide < GENRE_DROPOUT).to(genre.device) & batch["own_music"].to(genre.device)
            genre = torch.where(hide, torch.full_like(genre, AUTO), genre)
        return genre

    def param_groups(self, net: nn.Module, lr: float) -> list[dict[str, Any]]:
        """``net``'s parameters for Adam: the genre vectors (new in a fine-tuning, starting at
        zero) at :data:`GENRE_LR_SCALE` times ``lr``, the rest at ``lr``."""
        genre = [p for n, p in net.named_parameters() if ".genre" in f".{n}"]
        rest = [p for n, p in net.named_parameters() if ".genre" not in f".{n}"]
        return [{"params": rest, "lr": lr}] + ([{"params": genre, "lr": lr * GENRE_LR_SCALE}] if genre else [])

    def train_mode(self) -> None:
        for net in self.nets.values():
            net.train()

    @property
    def keeps_last(self) -> bool:
        """True for a stage whose model is its latest epoch (``best.pt`` follows ``last.pt``)."""
        return False

    def validate(self) -> float:
        """Mean validation loss over the val split (train split if val is empty), all ranks."""
        dataset = self.val_set if len(self.val_set) else self.train_set
        loader, _ = self._loader(dataset, shuffle=False)
        for net in self.bare.values():
            net.eval()
        # Fixed noise so that epochs are compared on the same draws.
        self.noise_gen.manual_seed(derive_seed(self.train_config.seed, self.stage, "val"))
        self.cpu_gen.manual_seed(derive_seed(self.train_config.seed, self.stage, "val-cpu"))
        total, count = 0.0, 0
        with torch.no_grad():  # every stage's val_loss; no graph is built for it
            for batch in loader:
                batch = _to_device(batch, self.device)
                n = batch["bones"].shape[0]
                total += float(self.val_loss(batch)) * n
                count += n
        mean = total / max(count, 1)
        return ddp.all_reduce_mean(mean, self.dist)

    # -- the loop ------------------------------------------------------------------------------
    def fit(self, *, resume: bool = False, overwrite: bool = False) -> StageResult:
        """Train this stage to ``epochs`` (or ``max_steps``), writing last/best checkpoints.

        Raises
        ------
        OutputExistsError
            If ``RUN/<stage>/last.pt`` exists and neither ``resume`` nor ``overwrite`` is set.
        CheckpointError
            If the checkpoint to resume is corrupt or from another configuration.
        """
        run = self._start(resume=resume, overwrite=overwrite)
        if run.skipped:
            return StageResult(self.stage, run.epochs_done, run.step, run.best_val, run.best_epoch, skipped=True)
        log = _Log(self.stage_dir, enabled=self.dist.is_main,
                   keep_until_step=run.step if run.epochs_done > 0 else None)
        train_loader, sampler = self._loader(self.train_set, shuffle=True)
        interrupted = False
        try:
            with _GracefulInterrupt(enabled=not self.dist.distributed) as stop:
                for epoch in range(run.epochs_done, self.hyper.epochs):
                    run.epoch = epoch
                    interrupted = stop.requested  # arrived during the last validation or save
                    if not interrupted:
                        sums = self._train_epoch(epoch, train_loader, sampler, run, log, stop)
                        interrupted = stop.requested
                    if interrupted or self._end_epoch(epoch, run, sums, log):
                        break
                run.signum = stop.signum
        finally:
            log.close()
        return self._finish(run, interrupted)

    def _start(self, *, resume: bool, overwrite: bool) -> "_RunState":
        """Where this stage starts: from scratch, or from ``last.pt`` (or already finished)."""
        last_path, epochs = self.stage_dir / LAST, self.hyper.epochs
        run = _RunState()
        if last_path.exists() and resume:
            payload = load_train_state(last_path, stage=self.stage)
            self._check_same_settings(payload["train_config"], last_path)  # names the flag
            check_model_config(payload, self.model_config.to_dict(), path=last_path)
            restore_nets(payload, self.bare, path=last_path)
            restore_optimizers(payload, self.optimizers, path=last_path)
            run.epochs_done, run.step = int(payload["epoch"]), int(payload["step"])
            run.best_val, run.best_epoch = float(payload["best_val"]), int(payload.get("best_epoch", 0))
            run.skipped = run.epochs_done >= epochs or self._steps_done(run.step)
            self._say(f"{self.stage}: already trained ({run.epochs_done} epochs, {run.step} steps); skipping"
                      if run.skipped else f"{self.stage}: resuming {last_path} at epoch {run.epochs_done + 1}/{epochs}")
        elif last_path.exists() and not overwrite:
            raise OutputExistsError(
                f"{last_path}: stage {self.stage!r} of this run was already started; pass --resume "
                f"to continue it or --overwrite to train it again from scratch")
        elif resume:
            self._say(f"{self.stage}: nothing to resume in {self.stage_dir}; starting from scratch")
        return run

    def _check_same_settings(self, previous: dict[str, Any], last_path: Path) -> None:
        """Refuse to resume a stage under settings that change what it learns: the ablation, the
        recipe, the seed and the stage's learning rates, betas and batch size (more epochs are
        allowed: that is what resuming is for)."""
        now = self.train_config.to_dict()
        keys = [("ablation", "--ablation"), ("recipe", "--recipe"), ("seed", "--seed"),
                (f"{self.stage}_lr", "--lr"), (f"{self.stage}_batch_size", "--batch-size"),
                (f"{self.stage}_betas", f"{self.stage}_betas")]
        if self.stage == "rps":
            keys.append(("rps_disc_lr", "--lr"))
        for key, flag in keys:
            if key not in previous:  # a checkpoint from before the setting existed
                continue
            was, is_ = previous[key], now[key]
            if isinstance(was, (list, tuple)):
                was, is_ = list(was), list(is_)
            if was != is_:
                label = key.removeprefix(f"{self.stage}_").replace("_", " ")
                raise CheckpointError(
                    f"{last_path}: trained with {label} {was!r}, resuming with {is_!r}; pass the same "
                    f"{flag}, or --overwrite to train the stage again")

    def _steps_done(self, step: int) -> bool:
        return self.max_steps is not None and step >= self.max_steps

    def _train_epoch(self, epoch: int, loader: Any, sampler: Any, run: "_RunState", log: "_Log",
                     stop: "_GracefulInterrupt") -> dict[str, float]:
        """One pass over the training clips; returns the summed losses (``"_batches"``: count)."""
        self._seed_epoch(epoch)
        sampler.set_epoch(epoch)
        self.train_mode()
        run.epoch_start = time.perf_counter()
        sums: dict[str, float] = {"_batches": 0.0}
        bar = self._progress(loader, desc=f"{self.stage} {epoch + 1}/{self.hyper.epochs}")
        for batch in bar:
            losses = self.train_step(_to_device(batch, self.device))
            run.step += 1
            sums["_batches"] += 1
            for k, v in losses.items():
                sums[k] = sums.get(k, 0.0) + v
            if hasattr(bar, "set_postfix"):
                bar.set_postfix({k: f"{v:.4f}" for k, v in losses.items()}, refresh=False)
            if run.step == 1 or run.step % self.train_config.log_every == 0:
                log.write({"type": "step", "stage": self.stage, "epoch": epoch + 1, "step": run.step, **losses})
            if stop.requested or self._steps_done(run.step):
                break
        return sums

    def _end_epoch(self, epoch: int, run: "_RunState", sums: dict[str, float], log: "_Log") -> bool:
        """Validate, log and checkpoint a finished epoch; True when the stage is done."""
        val = self.validate()
        is_best = val < run.best_val or self.keeps_last
        if is_best:
            run.best_val, run.best_epoch = val, epoch + 1
        done = epoch + 1 >= self.hyper.epochs or self._steps_done(run.step)
        n_batches = max(sums.pop("_batches"), 1)
        log.write({"type": "epoch", "stage": self.stage, "epoch": epoch + 1, "step": run.step,
                   "val": val, "best": is_best, "seconds": time.perf_counter() - run.epoch_start,
                   **{f"train_{k}": v / n_batches for k, v in sums.items()}})
        if self.dist.is_main:
            kwargs = dict(stage=self.stage, configs=self._configs(), nets=self.bare,
                          optimizers=self.optimizers, epoch=epoch + 1, step=run.step,
                          best_val=run.best_val, best_epoch=run.best_epoch, finished=done)
            # best first: a kill between the two writes never leaves last ahead of best.
            if is_best:
                save_train_state(self.stage_dir / BEST, **kwargs)
            save_train_state(self.stage_dir / LAST, **kwargs)
        run.epochs_done = epoch + 1
        return done

    def _finish(self, run: "_RunState", interrupted: bool) -> StageResult:
        if interrupted:
            self._say(f"{self.stage}: interrupted in epoch {run.epoch + 1}; {self.stage_dir / LAST} holds "
                      f"{run.epochs_done} finished epochs")
        if os.environ.get(ddp.RANK_SHA_ENV) == "1" and not interrupted:
            self.stage_dir.mkdir(parents=True, exist_ok=True)
            shas = {name: ddp.weights_sha(net) for name, net in sorted(self.bare.items())}
            atomic_write_text(self.stage_dir / f"rank{self.dist.rank}.sha", json.dumps(shas, sort_keys=True))
        ddp.barrier(self.dist)
        return StageResult(self.stage, run.epochs_done, run.step, run.best_val, run.best_epoch,
                           interrupted=interrupted, signum=run.signum if interrupted else 0)

    def _progress(self, loader: Any, *, desc: str) -> Any:
        if self.quiet or not self.dist.is_main:
            return loader

        return tqdm(loader, desc=desc, leave=False, dynamic_ncols=True)

    def _say(self, message: str) -> None:
        if self.dist.is_main and not self.quiet:
            print(message, file=sys.stderr)


