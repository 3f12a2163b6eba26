#!/usr/bin/env python
"""Training throughput (clips/s) of each stage at a preset, on this machine.

Builds a small synthetic cache (or uses --data), then times ``--steps`` optimiser steps of BPS,
RPS (one D and one G update per batch, BPS frozen) and the trajectory predictor (BPS and RPS
frozen) after ``--warmup`` untimed steps. Prints a table and the machine it ran on.

    python benchmarks/bench_train.py                 # paper preset, CPU
    python benchmarks/bench_train.py --preset tiny --steps 10
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

from _machine import cpu_name  # benchmarks/_machine.py


def machine() -> str:
    import torch

    if torch.cuda.is_available():
        dev = f"CUDA {torch.cuda.get_device_name(0)}"
    else:
        dev = f"CPU {cpu_name()}, {os.cpu_count()} cores, " \
              f"torch threads {torch.get_num_threads()}"
    return f"{dev}; torch {torch.__version__}; Python {platform.python_version()}; {platform.system()}"


def build_cache(root: Path, *, sequences: int, seconds: float) -> Path:
    from danceanyway.data import prepare_cache
    from danceanyway.data.synth import write_synthetic_dataset

    summary = write_synthetic_dataset(root / "aist", sequences=sequences, seconds=seconds, seed=0,
                                      progress=False)
    return prepare_cache(root / "cache", {"aist": summary.root, "music": summary.root / "wav"}, progress=False).cache_dir


def bench(args: argparse.Namespace) -> tuple[list[tuple[str, int, float, float]], int]:
    import torch

    from danceanyway.config import ModelConfig
    from danceanyway.training import TrainConfig
    from danceanyway.training.distributed import DistInfo, resolve_device
    from danceanyway.training.loop import BEST
    from danceanyway.training.stages import TRAINERS
    from danceanyway.training.state import save_train_state

    cfg = ModelConfig.preset(args.preset)
    tcfg = TrainConfig().with_overrides(batch_size=args.batch_size)
    info = DistInfo(device=resolve_device(args.device))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        cache = Path(args.data) if args.data else build_cache(tmp, sequences=args.sequences, seconds=30)
        run = tmp / "run"
        for stage in ("bps", "rps", "traj"):
            trainer = TRAINERS[stage](cache_dir=cache, run_dir=run, model_config=cfg, train_config=tcfg,
                                      dist=info, quiet=True)
            loader, sampler = trainer._loader(trainer.train_set, shuffle=True)
            trainer.train_mode()
            done, clips, elapsed, epoch = 0, 0, 0.0, 0
            while done < args.warmup + args.steps:
                sampler.set_epoch(epoch)
                epoch += 1
                for batch in loader:
                    batch = {k: v.to(info.device) if torch.is_tensor(v) else v for k, v in batch.items()}
                    if info.device.type == "cuda":
                        torch.cuda.synchronize()
                    t0 = time.perf_counter()
                    trainer.train_step(batch)
                    if info.device.type == "cuda":
                        torch.cuda.synchronize()
                    if done >= args.warmup:
                        elapsed += time.perf_counter() - t0
                        clips += batch["bones"].shape[0]
                    done += 1
                    if done >= args.warmup + args.steps:
                        break
            params = sum(p.numel() for net in trainer.bare.values() for p in net.parameters())
            rows.append((stage, params, clips / elapsed, 1000 * elapsed / args.steps))
            # The next stage trains on this one's outputs: hand it these (barely trained) weights.
            save_train_state(run / stage / BEST, stage=stage, configs=trainer._configs(),
                             nets=trainer.bare, optimizers=trainer.optimizers, epoch=1, step=done,
                             best_val=0.0, best_epoch=1, finished=True)
            epoch_clips = len(trainer.train_set)
    return rows, epoch_clips


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="paper", choices=["paper", "tiny"])
    parser.add_argument("--data", default=None, help="an existing cache (default: synthesize one)")
    parser.add_argument("--sequences", type=int, default=6, help="synthetic sequences of 30 s")
    parser.add_argument("--batch-size", type=int, default=8)
    parser.add_argument("--steps", type=int, default=24)
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--device", default="auto", choices=["auto", "cpu", "cuda"])
    parser.add_argument("--epoch-clips", type=int, default=None,
                        help="clips per epoch for the s/epoch column (default: this cache's; the "
                             "demo recipe's 60 x 30 s dataset has about 2200)")
    args = parser.parse_args(argv)
    rows, epoch_clips = bench(args)
    epoch_clips = args.epoch_clips or epoch_clips
    print(f"\nmachine: {machine()}")
    print(f"preset {args.preset}, batch {args.batch_size}, {args.steps} timed steps after {args.warmup} warm-up")
    print(f"{'stage':<6} {'trained params':>15} {'clips/s':>9} {'ms/step':>9} {'s/epoch*':>9}")
    for stage, params, rate, ms in rows:
        print(f"{stage:<6} {params:>15,} {rate:>9.1f} {ms:>9.1f} {epoch_clips / rate:>9.1f}")
    print(f"* an epoch of {epoch_clips} training clips")
    return 0


if __name__ == "__main__":
    sys.exit(main())
