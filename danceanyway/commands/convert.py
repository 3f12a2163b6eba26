"""``danceanyway convert MOTION... -o OUTDIR``: any motion the package reads -> the export formats.

Sources: a Dance-with-Melody sequence folder, an AIST++ motion ``.pkl``, this package's ``.npz``
or a ``.bvh``. Outputs are ``OUTDIR/<name>.<ext>``, written as ``generate`` writes them: all of
a motion's files appear together or not at all, and nothing is replaced without
``--overwrite``. With several motions a bad one is reported in one line and the others go on.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import ConfigError, DanceAnyWayError
from .generate import _strip_path, _write_outputs, check_targets, parse_formats

DEFAULT_FORMATS = "npz,bvh,pkl"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("motions", nargs="+", metavar="MOTION",
                        help="DWM sequence folder, AIST++ .pkl, danceanyway .npz or .bvh")
    parser.add_argument("-o", "--out-dir", required=True, metavar="OUTDIR", help="folder for the outputs")
    parser.add_argument("--format", default=DEFAULT_FORMATS, metavar="FMT[,FMT...]",
                        help=f"comma-separated formats from npz,bvh,pkl,mp4 (default: {DEFAULT_FORMATS}); "
                             f"mp4 plays the song of a Dance-with-Melody folder")
    parser.add_argument("--fps", type=int, choices=(10, 30, 60), default=30,
                        help="output frame rate (default: 30); .pkl is always 60 fps")
    parser.add_argument("--overwrite", action="store_true", help="replace existing output files")
    parser.add_argument("--quiet", action="store_true", help="print only errors")


def convert_files(motions: list[str], *, out_dir: str, formats: list[str], fps: int,
                  overwrite: bool, quiet: bool, prog: str = "danceanyway convert") -> int:
    """Convert every motion; returns the exit status (1 if any failed)."""
    from ..pipeline import dance_from_source

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"-o {out}: exists and is not a folder")
    # 1. plan: names must not collide and outputs must not exist, before any work
    plans: list[tuple[str, dict[str, Path]]] = []
    failures: list[tuple[str, str]] = []
    claimed: dict[Path, str] = {}
    for item in motions:
        name = Path(item).name if Path(item).is_dir() else Path(item).stem
        outputs = {ext: out / f"{name}.{ext}" for ext in formats}
        try:
            check_targets(item, outputs, claimed, overwrite=overwrite)
        except DanceAnyWayError as exc:
            failures.append((item, str(exc)))
            continue
        claimed.update({target: item for target in outputs.values()})
        plans.append((item, outputs))
    # 2. convert and write each
    for item, outputs in plans:
        try:
            dance = dance_from_source(item, fps=fps)
            out.mkdir(parents=True, exist_ok=True)
            _write_outputs(dance, outputs, overwrite=overwrite)
        except DanceAnyWayError as exc:
            failures.append((item, str(exc)))
            continue
        if not quiet:
            print(f"{item} -> {', '.join(str(p) for p in outputs.values())} "
                  f"({dance.joints.shape[0]} frames at {fps} fps)")
    # 3. report
    if len(motions) == 1 and failures:
        raise DanceAnyWayError(failures[0][1])
    for item, reason in failures:
        print(f"{prog}: error: {reason}", file=sys.stderr)
    if len(motions) > 1 and failures:
        reasons = "; ".join(f"{Path(n).name} ({_strip_path(r, n)})" for n, r in failures)
        print(f"{len(motions) - len(failures)} of {len(motions)} motions converted; failed: {reasons}",
              file=sys.stderr)
    return 1 if failures else 0


def run(args: argparse.Namespace) -> int:
    return convert_files(args.motions, out_dir=args.out_dir, formats=parse_formats(args.format),
                         fps=args.fps, overwrite=args.overwrite, quiet=args.quiet)
