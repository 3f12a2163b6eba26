"""``danceanyway generate MUSIC [MUSIC ...]``: music file(s) -> dance files.

Outputs are ``OUTDIR/<music stem>.<ext>`` for each requested format, all of a song's files
together or none (:mod:`danceanyway.batch`). With several songs a bad one is reported in one
line and the others still dance.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import warnings
from pathlib import Path
from typing import Any, Iterator, Sequence

from ..batch import BatchResult, run_batch
from . import add_device_argument
from ..io import check_out_folder
from ..floor import TRAVEL_SOURCES
from ..upsample import OUTPUT_FPS
from ..errors import AudioError, ConfigError, DanceAnyWayError, printable
from ..motion import writable_formats
from ..viewer import FIGURES
from ..genres import CODES, GENRES

DEFAULT_FORMATS = "npz,bvh,mp4"


def add_output_arguments(parser: argparse.ArgumentParser) -> None:
    """Options shared with ``danceanyway demo``."""
    parser.add_argument("-o", "--out-dir", default=".", metavar="OUTDIR",
                        help="folder for the outputs (default: the current folder)")
    parser.add_argument("--format", default=DEFAULT_FORMATS, metavar="FMT[,FMT...]",
                        help=f"comma-separated output formats from {','.join(writable_formats())} "
                             f"(default: {DEFAULT_FORMATS})")
    parser.add_argument("--fps", type=int, choices=OUTPUT_FPS, default=30,
                        help="output frame rate (default: 30)")
    parser.add_argument("--figure", choices=FIGURES, default="sticks",
                        help="what an html page draws: joints and bones (sticks, the default) or the "
                             "skinned mannequin of the glb export")
    parser.add_argument("--seed", type=int, default=0, metavar="K",
                        help="random seed; the same song and seed give the same dance (default: 0)")
    parser.add_argument("--genre", default=None, metavar="NAME",
                        help=f"the genre to dance: {' '.join(GENRES)} (or a code: {' '.join(CODES)}; "
                             f"any case). Default: the music decides (metadata genre 'auto')")
    add_device_argument(parser, help="where the networks run")
    parser.add_argument("--overwrite", action="store_true", help="replace existing output files")
    parser.add_argument("--quiet", action="store_true", help="print only errors and warnings")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("music", nargs="+", metavar="MUSIC", help="audio file(s): wav, flac, ogg, mp3")
    parser.add_argument("--checkpoint", default=None, metavar="CKPT",
                        help="model file (default: the bundled demo model)")
    seed = parser.add_mutually_exclusive_group()
    seed.add_argument("--seed-motion", default=None, metavar="FILE",
                      help="start from this motion (AIST++ .pkl, danceanyway .npz, .bvh or a "
                           "Dance-with-Melody folder)")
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


def parse_formats(text: str) -> list[str]:
    """``"npz, bvh"`` -> ``["npz", "bvh"]``; :class:`ConfigError` for unknown or no formats."""
    choices = writable_formats()
    formats: list[str] = []
    for item in text.split(","):
        item = item.strip().lower().lstrip(".")
        if item and item not in formats:
            formats.append(item)
    unknown = [f for f in formats if f not in choices]
    if unknown or not formats:
        raise ConfigError(
            f"--format {text!r}: expected a comma-separated list from {','.join(choices)}"
            + (f" (unknown: {','.join(unknown)})" if unknown else "")
        )
    return formats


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
    from ..dancer import Dancer, take_options
    from ..inputs import check_music

    out = check_out_folder(out_dir, flag="-o")
    options = take_options(seed=seed, genre=genre, start=start, end=end, fps=fps, seed_motion=seed_motion,
                           travel=travel)  # before the model loads
    dancer = Dancer(checkpoint, device)
    with _warnings_as_lines(prog):  # a bad seed fails every song: read once, before any song
        take = dancer.take_of(options)

    def make(path: Path) -> Any:
        with _warnings_as_lines(prog):
            return take.dance_checked(path, progress=not quiet)

    result = run_batch(music, out_dir=out, formats=formats, overwrite=overwrite, name_of=lambda p: p.stem,
                       check=check_music, make=make, on_error=_print_error(prog, len(music)),
                       on_done=None if quiet else _print_done, write_options={"figure": figure})
    return report(result, inputs=music, noun="songs", verb="danced", quiet=quiet)


@contextlib.contextmanager
def _warnings_as_lines(prog: str) -> Iterator[None]:
    """Print the block's warnings as ``<prog>: warning: ...`` lines on stderr."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            yield
        finally:
            for w in caught:
                print(printable(f"{prog}: warning: {w.message}"), file=sys.stderr)


def _print_error(prog: str, count: int) -> Any:
    def show(item: str, reason: str) -> None:
        if count > 1:
            print(printable(f"{prog}: error: {reason}"), file=sys.stderr)
    return show


def _print_done(item: str, outputs: list[Path], dance: Any, seconds: float) -> None:
    names = ", ".join(str(p) for p in outputs)
    print(f"{item} -> {names} ({dance.duration:.1f} s of dance in {seconds:.1f} s)")


def report(result: BatchResult, *, inputs: Sequence[Any], noun: str, verb: str, quiet: bool) -> int:
    """The exit status of a batch; one input's failure is its one-line error, several a summary."""
    if len(inputs) == 1 and result.failed:
        raise DanceAnyWayError(result.failed[0][1])
    if len(inputs) > 1 and (result.failed or not quiet):
        summary = f"{len(inputs) - len(result.failed)} of {len(inputs)} {noun} {verb}"
        if result.failed:
            # Each failure had its own line above; the summary names the inputs as given (two
            # inputs may share a file name) and stays short however many failed.
            shown = result.failed[:SUMMARY_REASONS]
            reasons = "; ".join(f"{name} ({_short(_strip_path(reason, name))})" for name, reason in shown)
            more = len(result.failed) - len(shown)
            summary += f"; failed: {reasons}" + (f"; and {more} more (each on its line above)" if more else "")
        print(printable(summary), file=sys.stderr if result.failed else sys.stdout)
    return 1 if result.failed else 0


#: How many failures the summary line of a batch spells out (each has its own line above).
SUMMARY_REASONS = 3
#: The longest reason the summary repeats.
SUMMARY_REASON_CHARS = 160


def _short(reason: str) -> str:
    return reason if len(reason) <= SUMMARY_REASON_CHARS else reason[:SUMMARY_REASON_CHARS - 1] + "…"


def _strip_path(reason: str, name: str) -> str:
    """The summary names the input already; drop a leading ``<path>: `` from its error."""
    prefix = f"{name}: "
    return reason[len(prefix):] if reason.startswith(prefix) else reason


def run(args: argparse.Namespace) -> int:
    formats = parse_formats(args.format)
    seed_motion = args.seed_motion if args.seed_motion is not None else args.seed_pose
    return dance_files(args.music, out_dir=args.out_dir, formats=formats,
                       checkpoint=args.checkpoint, seed_motion=seed_motion, start=args.start,
                       end=args.end, fps=args.fps, seed=args.seed, device=args.device,
                       overwrite=args.overwrite, quiet=args.quiet, travel=args.travel, figure=args.figure,
                       genre=args.genre)
