"""``danceanyway convert MOTION... -o OUTDIR``: any motion the package reads -> the export formats.

Sources: a Dance-with-Melody sequence folder, an AIST++ motion ``.pkl``, this package's ``.npz``
or a ``.bvh``. Outputs are ``OUTDIR/<name>.<ext>``, written as ``generate`` writes them: all of
a motion's files appear together or not at all, and nothing is replaced without
``--overwrite``. With several motions a bad one is reported in one line and the others go on.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ..batch import run_batch
from ..io import check_out_folder
from ..errors import MotionFormatError
from ..motion import describe_sources, motion_name
from .shared import add_write_arguments, parse_formats, print_error, report

DEFAULT_FORMATS = "npz,bvh,pkl"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("motions", nargs="+", metavar="MOTION", help=describe_sources())
    add_write_arguments(parser, formats=DEFAULT_FORMATS, out_required=True,
                        format_note="; mp4 plays the song of a Dance-with-Melody folder",
                        fps_note="; .pkl is always 60 fps")


def convert_files(motions: list[str], *, out_dir: str, formats: list[str], fps: int,
                  overwrite: bool, quiet: bool, figure: str = "sticks", prog: str = "danceanyway convert") -> int:
    """Convert every motion; returns the exit status (1 if any failed)."""
    from ..dance import dance_from_source

    def show_done(item: str, outputs: list[Path], dance: Any, seconds: float) -> None:
        print(f"{item} -> {', '.join(str(p) for p in outputs)} ({dance.joints.shape[0]} frames at {fps} fps)")

    result = run_batch(motions, out_dir=check_out_folder(out_dir, flag="-o"), formats=formats, overwrite=overwrite,
                       name_of=motion_name, check=_check_source,
                       make=lambda p: dance_from_source(p, fps=fps), on_error=print_error(prog, len(motions)),
                       on_done=None if quiet else show_done, write_options={"figure": figure})
    return report(result, inputs=motions, noun="motions", verb="converted", quiet=quiet)


def _check_source(path: Path) -> None:
    if not path.exists():
        raise MotionFormatError(f"{path}: motion not found (expected {describe_sources()})")


def run(args: argparse.Namespace) -> int:
    return convert_files(args.motions, out_dir=args.out_dir, formats=parse_formats(args.format),
                         fps=args.fps, overwrite=args.overwrite, quiet=args.quiet, figure=args.figure)
