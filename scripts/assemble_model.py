"""Write a model file from the best checkpoints of stages taken from one or several run folders.

Used to look at a run while it trains (a snapshot of its current ``best.pt`` files) and to give
the ablation runs of ``docs/results.md`` the trajectory predictor of the main run (the
trajectory does not touch the body-motion metrics, which are root-zeroed), so they need not
train it again.

Usage::

    .venv/bin/python scripts/assemble_model.py --data runs/dwm_cache --out runs/snap \\
        bps=runs/dance rps=runs/dance traj=runs/dance [--ablation no-rtc] [--recipe paper]
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from danceanyway.config import ClipConfig, ModelConfig
from danceanyway.training import TrainConfig
from danceanyway.training.trainer import write_model_file


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", required=True, help="the cache the runs trained on (seed bank)")
    parser.add_argument("--out", required=True, help="folder for <stage>/best.pt and model.pt")
    parser.add_argument("--preset", default="paper")
    parser.add_argument("--ablation", default="none")
    parser.add_argument("--recipe", default="dance")
    parser.add_argument("--which", default="best.pt", choices=["best.pt", "last.pt"],
                        help="which checkpoint of each stage (last.pt: the latest epoch)")
    parser.add_argument("stages", nargs="+", metavar="STAGE=RUN[:best.pt|last.pt]")
    args = parser.parse_args()
    out = Path(args.out)
    for item in args.stages:
        stage, _, run = item.partition("=")
        run, _, which = run.partition(":")
        (out / stage).mkdir(parents=True, exist_ok=True)
        shutil.copyfile(Path(run) / stage / (which or args.which), out / stage / "best.pt")
    train_config = TrainConfig(ablation=args.ablation, recipe=args.recipe)
    path = write_model_file(out, cache_dir=args.data,
                            model_config=train_config.recipe_model_config(ModelConfig.preset(args.preset)),
                            train_config=train_config, clip_config=ClipConfig())
    print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
