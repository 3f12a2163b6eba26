"""``danceanyway train``: BPS → RPS → trajectory on a prepared cache, resumable, torchrun-ready.

Examples::

    danceanyway train --data cache --stage all --out runs/paper
    danceanyway train --data cache --stage rps --out runs/paper --resume
    torchrun --nproc-per-node 4 -m danceanyway train --data cache --stage all --out runs/ddp
"""

from __future__ import annotations

import argparse
import sys

from .shared import add_device_argument
from ..config import ABLATIONS, NO_ABLATION, PRESETS, RECIPES, STAGES


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--data", required=True, metavar="CACHE", help="cache folder from `danceanyway prepare`")
    parser.add_argument("--out", required=True, metavar="RUN",
                        help="run folder: RUN/<stage>/{last,best}.pt, log.jsonl, and RUN/model.pt")
    parser.add_argument("--stage", default="all", choices=[*STAGES, "all"],
                        help="which stage to train (default: all, in order)")
    parser.add_argument("--preset", default="paper", choices=PRESETS,
                        help="network sizes (default: paper)")
    parser.add_argument("--epochs", type=int, default=None,
                        help="epochs for every stage (default: the paper's 500 / 250 / 700)")
    parser.add_argument("--batch-size", type=int, default=None, help="batch size for every stage (default 8)")
    parser.add_argument("--lr", type=float, default=None,
                        help="learning rate for every net (default: 1e-4, trajectory 1e-5)")
    add_device_argument(parser, help="where training runs")
    parser.add_argument("--resume", action="store_true",
                        help="continue from RUN/<stage>/last.pt; finished stages are skipped")
    parser.add_argument("--overwrite", action="store_true",
                        help="retrain stages that already have checkpoints in RUN, from scratch")
    parser.add_argument("--ablation", default=NO_ABLATION, choices=ABLATIONS,
                        help="the paper's Table 1 ablations")
    parser.add_argument("--recipe", default=RECIPES[0], choices=RECIPES,
                        help="losses: 'dance' (default) adds motion statistics to BPS and RPS so "
                             "the model does not settle on the mean pose; 'paper' is exactly the "
                             "paper's recipe")
    parser.add_argument("--genres", action="store_true",
                        help="give BPS, RPS and the discriminator the sequences' genres (from the "
                             "cache), so `generate --genre` can choose one; dance recipe only")
    parser.add_argument("--genres-at-inputs", action="store_true",
                        help="with --genres: the genre only at the networks' inputs, without RPS's "
                             "per-block genre FiLM (the bundled model's no-genre networks)")
    parser.add_argument("--init", metavar="MODEL.pt", default=None,
                        help="start every stage from this model file's networks (fine-tuning, "
                             "e.g. a model without genres given --genres) instead of fresh weights")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--num-workers", type=int, default=0, help="DataLoader worker processes")
    parser.add_argument("--max-steps", type=int, default=None,
                        help="stop each stage after this many optimiser steps (tests, benchmarks)")
    parser.add_argument("--quiet", action="store_true", help="no progress bars or messages")


def run(args: argparse.Namespace) -> int:
    from ..config import ModelConfig
    from ..errors import ConfigError
    from ..training import TrainConfig, train

    if args.resume and args.overwrite:
        raise ConfigError("--resume and --overwrite exclude each other")
    for name in ("epochs", "batch_size", "max_steps"):
        value = getattr(args, name)
        if value is not None and value <= 0:
            raise ConfigError(f"--{name.replace('_', '-')} must be a positive integer, got {value}")
    if args.genres_at_inputs and not args.genres:
        raise ConfigError("--genres-at-inputs needs --genres")
    if args.lr is not None and not args.lr > 0:
        raise ConfigError(f"--lr must be > 0, got {args.lr}")
    config = TrainConfig(seed=args.seed, num_workers=args.num_workers, ablation=args.ablation,
                         recipe=args.recipe, genres=args.genres, genre_film=not args.genres_at_inputs)
    config = config.with_overrides(epochs=args.epochs, batch_size=args.batch_size, lr=args.lr)
    results = train(cache_dir=args.data, run_dir=args.out, stage=args.stage,
                    model_config=ModelConfig.preset(args.preset), train_config=config,
                    clip_config=None, device=args.device, resume=args.resume,
                    overwrite=args.overwrite, max_steps=args.max_steps, quiet=args.quiet,
                    init=args.init)
    stopped = [r for r in results if r.interrupted]
    if stopped:
        return 128 + (stopped[-1].signum or 2)  # 130 for Ctrl-C, 143 for SIGTERM
    if not args.quiet:
        for r in results:
            state = "already trained" if r.skipped else "trained"
            print(f"{r.stage}: {state}, {r.epochs_done} epochs, {r.steps} steps, "
                  f"best val {r.best_val:.5f} (epoch {r.best_epoch})", file=sys.stderr)
        print(f"model file: {args.out}/model.pt", file=sys.stderr)
    return 0
