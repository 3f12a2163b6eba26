"""``danceanyway prepare``: AIST++, Dance-with-Melody and/or MotionMind folders -> one training cache."""

from __future__ import annotations

import argparse

from ..config import ClipConfig


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--aist", metavar="DIR",
                        help="AIST++ folder with motions/, splits/ and ignore_list.txt")
    parser.add_argument("--music", metavar="DIR",
                        help="folder of the AIST Dance DB songs (<music id>.wav); with --aist")
    parser.add_argument("--dwm", metavar="DIR",
                        help="Dance-with-Melody folder of DANCE_<G>_<N>/ sequences (audio.mp3, "
                             "config.json, skeletons.json); split stratified by genre")
    parser.add_argument("--motionmind", metavar="DIR",
                        help="folder of AIST++ street-dance clips as MotionMind exported them "
                             "(<AIST++ name>.t2.json); split stratified by genre; each clip's music is "
                             "synthesised at its piece's tempo and its motion's beat phase")
    parser.add_argument("--out", required=True, metavar="CACHE",
                        help="cache folder to create or resume")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from ..data.cache import prepare_cache
    from ..data.dataset import count_clips, split_sequences

    report = prepare_cache(args.aist, args.music, args.out, dwm_dir=args.dwm, motionmind_dir=args.motionmind,
                           progress=not args.quiet)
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
