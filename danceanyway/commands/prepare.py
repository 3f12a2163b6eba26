"""``danceanyway prepare``: dataset folders (AIST++, Dance with Melody, MotionMind: the data
registry's) -> one training cache."""

from __future__ import annotations

import argparse

from ..config import ClipConfig
from .shared import add_dataset_arguments, dataset_values


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_dataset_arguments(parser)
    parser.add_argument("--out", required=True, metavar="CACHE",
                        help="cache folder to create or resume")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from ..data.cache import prepare_cache
    from ..data.dataset import count_clips, split_sequences

    report = prepare_cache(args.out, dataset_values(args), progress=not args.quiet)
    index = report.index
    fps = index["audio_config"]["fps"]
    clip = ClipConfig()
    parts = []
    for split in ("train", "val", "test"):
        names = split_sequences(index, split)
        frames = [index["sequences"][n]["frames"] for n in names]
        clips = sum(count_clips(f, clip=clip) for f in frames)
        parts.append(f"{split} {len(names)} seqs {sum(frames) / fps:.1f} s {clips} clips")
    print(f"prepared {report.cache_dir}: " + ", ".join(parts)
          + f" ({len(report.written)} written, {len(report.skipped)} already cached)")
    return 0
