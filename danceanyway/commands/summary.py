"""``danceanyway summary``: parameter counts (and forward FLOPs) of every network for a preset."""

from __future__ import annotations

import argparse
import json

from ..config import PRESETS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", choices=PRESETS, default="paper",
                        help="model size preset (default: paper)")
    parser.add_argument("--json", action="store_true",
                        help='print {"bps", "rps", "disc", "traj"} parameter counts as JSON')


def run(args: argparse.Namespace) -> int:
    from ..config import ModelConfig
    from ..models import forward_flops, model_summary

    cfg = ModelConfig.preset(args.preset)
    counts = model_summary(cfg)
    if args.json:
        print(json.dumps(counts))
        return 0
    flops = forward_flops(cfg, batch=1)
    print(f"preset {args.preset}: one {cfg.clip_frames}-frame clip, batch 1")
    print(f"{'network':<16}{'parameters':>12}{'forward MFLOPs':>16}")
    for name, n in counts.items():
        print(f"{name:<16}{n:>12,}{flops[name] / 1e6:>16.2f}")
    print(f"{'total':<16}{sum(counts.values()):>12,}{sum(flops.values()) / 1e6:>16.2f}")
    return 0
