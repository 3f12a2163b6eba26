"""``danceanyway demo``: dance to the bundled example song with the bundled model."""

from __future__ import annotations

import argparse

from ..errors import AudioError, CheckpointError
from .generate import add_output_arguments, dance_files
from .shared import parse_formats


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_output_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from ..model_file import BUNDLED_CHECKPOINT, BUNDLED_SONG

    formats = parse_formats(args.format)
    if not BUNDLED_CHECKPOINT.is_file():
        raise CheckpointError(
            f"{BUNDLED_CHECKPOINT}: the bundled model is missing from this installation "
            f"(reinstall danceanyway, or use `danceanyway generate --checkpoint MODEL.pt SONG`)"
        )
    if not BUNDLED_SONG.is_file():
        raise AudioError(
            f"{BUNDLED_SONG}: the bundled example song is missing from this installation "
            f"(reinstall danceanyway, or use `danceanyway generate SONG`)"
        )
    return dance_files([BUNDLED_SONG], out_dir=args.out_dir, formats=formats,
                       checkpoint=BUNDLED_CHECKPOINT, seed_motion=None, start=None, end=None,
                       fps=args.fps, seed=args.seed, device=args.device,
                       overwrite=args.overwrite, quiet=args.quiet, figure=args.figure, genre=args.genre,
                       prog="danceanyway demo")
