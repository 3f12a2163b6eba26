"""``danceanyway generate MUSIC [MUSIC ...]``: music file(s) -> dance files.

Outputs are ``OUTDIR/<music stem>.<ext>`` for each requested format, all of a song's files
together or none (:mod:`danceanyway.batch`). With several songs a bad one is reported in one
line and the others still dance.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any, Sequence

from ..batch import run_batch
from ..floor import TRAVEL_SOURCES
from ..genres import CODES, GENRES
from ..io import check_out_folder
from ..motion import describe_sources
from .shared import add_device_argument, add_write_arguments, parse_formats, print_error, report, warnings_as_lines

DEFAULT_FORMATS = "npz,bvh,mp4"


def add_output_arguments(parser: argparse.ArgumentParser) -> None:
    """Options shared with ``danceanyway demo``."""
    add_write_arguments(parser, formats=DEFAULT_FORMATS)
    parser.add_argument("--seed", type=int, default=0, metavar="K",
                        help="random seed; the same song and seed give the same dance (default: 0)")
    parser.add_argument("--genre", default=None, metavar="NAME",
                        help=f"the genre to dance: {' '.join(GENRES)} (or a code: {' '.join(CODES)}; "
                             f"any case). Default: the music decides (metadata genre 'auto')")
    add_device_argument(parser, help="where the networks run")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("music", nargs="+", metavar="MUSIC", help="audio file(s): wav, flac, ogg, mp3")
    parser.add_argument("--checkpoint", default=None, metavar="CKPT",
                        help="model file (default: the bundled demo model)")
    seed = parser.add_mutually_exclusive_group()
    seed.add_argument("--seed-motion", default=None, metavar="FILE",
                      help=f"start from this motion: {describe_sources()}")
    seed.add_argument("--seed-pose", choices=("idle",), default=None,
                      help="start from a neutral standing pose")
    parser.add_argument("--start", type=float, default=None, metavar="SEC",
                        help="dance from this time in the song (seconds)")
    parser.add_argument("--end", type=float, default=None, metavar="SEC",
                        help="dance until this time in the song (seconds)")
    parser.add_argument("--travel", choices=TRAVEL_SOURCES, default="feet",
                        help="what moves the dancer over the floor: its stance foot (default) or the "
                             "paper's trajectory predictor alone")
    add_output_arguments(parser)


def dance_files(music: Sequence[str | os.PathLike], *, out_dir: str | os.PathLike,
                formats: Sequence[str], checkpoint: str | os.PathLike | None,
                seed_motion: str | os.PathLike | None, start: float | None, end: float | None,
                fps: int, seed: int, device: str, overwrite: bool, quiet: bool,
                travel: str = "feet", figure: str = "sticks", genre: str | None = None,
                prog: str = "danceanyway generate") -> int:
    """Dance to every file in ``music``; returns the exit status (1 if any song failed).

    Errors that concern every song (checkpoint, seed motion, options) raise; errors of one
    song are printed as one line and the other songs continue.
    """
    from ..song import FeaturesAhead  # no torch: the worker forks before torch is imported

    out = check_out_folder(out_dir, flag="-o")
    with FeaturesAhead([Path(m) for m in music], start=start, end=end) as ahead:
        from ..dancer import Dancer, take_options
        from ..inputs import check_music

        options = take_options(seed=seed, genre=genre, start=start, end=end, fps=fps, seed_motion=seed_motion,
                               travel=travel)  # before the model loads
        dancer = Dancer(checkpoint, device)
        with warnings_as_lines(prog):  # a bad seed fails every song: read once, before any song
            take = dancer.take_of(options)

        def make(path: Path) -> Any:
            with warnings_as_lines(prog):
                return take.dance_checked(path, progress=not quiet, ahead=ahead)

        result = run_batch(music, out_dir=out, formats=formats, overwrite=overwrite, name_of=lambda p: p.stem,
                           check=check_music, make=make, on_error=print_error(prog, len(music)),
                           on_done=None if quiet else _print_done, write_options={"figure": figure})
    return report(result, inputs=music, noun="songs", verb="danced", quiet=quiet)


def _print_done(item: str, outputs: list[Path], dance: Any, seconds: float) -> None:
    names = ", ".join(str(p) for p in outputs)
    print(f"{item} -> {names} ({dance.duration:.1f} s of dance in {seconds:.1f} s)")


def run(args: argparse.Namespace) -> int:
    formats = parse_formats(args.format)
    seed_motion = args.seed_motion if args.seed_motion is not None else args.seed_pose
    return dance_files(args.music, out_dir=args.out_dir, formats=formats,
                       checkpoint=args.checkpoint, seed_motion=seed_motion, start=args.start,
                       end=args.end, fps=args.fps, seed=args.seed, device=args.device,
                       overwrite=args.overwrite, quiet=args.quiet, travel=args.travel, figure=args.figure,
                       genre=args.genre)
