"""``danceanyway generate MUSIC [MUSIC ...]``: music file(s) -> dance files.

Outputs are ``OUTDIR/<music stem>.<ext>`` for each requested format. Nothing is written unless
every format of a song succeeded: each file is first written under a temporary name and all of
a song's files are renamed into place at the end (and removed if any format failed). With
several songs a bad one is reported in one line and the others still dance.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any, Sequence

from ..errors import AudioError, ConfigError, DanceAnyWayError, OutputExistsError

FORMAT_CHOICES = ("npz", "bvh", "pkl", "mp4")
DEFAULT_FORMATS = "npz,bvh,mp4"


def add_output_arguments(parser: argparse.ArgumentParser) -> None:
    """Options shared with ``danceanyway demo``."""
    parser.add_argument("-o", "--out-dir", default=".", metavar="OUTDIR",
                        help="folder for the outputs (default: the current folder)")
    parser.add_argument("--format", default=DEFAULT_FORMATS, metavar="FMT[,FMT...]",
                        help=f"comma-separated output formats from {','.join(FORMAT_CHOICES)} "
                             f"(default: {DEFAULT_FORMATS})")
    parser.add_argument("--fps", type=int, choices=(10, 30, 60), default=30,
                        help="output frame rate (default: 30)")
    parser.add_argument("--seed", type=int, default=0, metavar="K",
                        help="random seed; the same seed gives the same dance (default: 0)")
    parser.add_argument("--device", default="auto", choices=("auto", "cpu", "cuda"),
                        help="where the networks run (default: auto = cuda if available)")
    parser.add_argument("--overwrite", action="store_true", help="replace existing output files")
    parser.add_argument("--quiet", action="store_true", help="print only errors and warnings")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("music", nargs="+", metavar="MUSIC", help="audio file(s): wav, flac, ogg, mp3")
    parser.add_argument("--checkpoint", default=None, metavar="CKPT",
                        help="model file (default: the bundled demo model)")
    seed = parser.add_mutually_exclusive_group()
    seed.add_argument("--seed-motion", default=None, metavar="FILE",
                      help="start from this motion (AIST++ .pkl, danceanyway .npz or .bvh)")
    seed.add_argument("--seed-pose", choices=("idle",), default=None,
                      help="start from a neutral standing pose")
    parser.add_argument("--start", type=float, default=None, metavar="SEC",
                        help="dance from this time in the song (seconds)")
    parser.add_argument("--end", type=float, default=None, metavar="SEC",
                        help="dance until this time in the song (seconds)")
    add_output_arguments(parser)


def parse_formats(text: str) -> list[str]:
    """``"npz, bvh"`` -> ``["npz", "bvh"]``; :class:`ConfigError` for unknown or no formats."""
    formats: list[str] = []
    for item in text.split(","):
        item = item.strip().lower().lstrip(".")
        if item and item not in formats:
            formats.append(item)
    unknown = [f for f in formats if f not in FORMAT_CHOICES]
    if unknown or not formats:
        raise ConfigError(
            f"--format {text!r}: expected a comma-separated list from {','.join(FORMAT_CHOICES)}"
            + (f" (unknown: {','.join(unknown)})" if unknown else "")
        )
    return formats


def _warn(prog: str, message: Any) -> None:
    print(f"{prog}: warning: {message}", file=sys.stderr)


def _write_outputs(dance: Any, outputs: dict[str, Path], *, overwrite: bool) -> None:
    """Write every format to a temporary file, then rename all; on any failure, remove all."""
    temps: dict[str, Path] = {}
    placed: list[Path] = []
    existed = {final for final in outputs.values() if final.exists()}
    try:
        for ext, final in outputs.items():
            fd, tmp = tempfile.mkstemp(prefix=f".{final.stem}.", suffix=f".{ext}", dir=final.parent)
            os.close(fd)
            temps[ext] = Path(tmp)
            dance.save(temps[ext], overwrite=True)
        for ext, final in outputs.items():
            if final.exists() and not overwrite:  # appeared while we were generating
                raise OutputExistsError(f"{final}: already exists (pass --overwrite to replace it)")
        for ext, final in outputs.items():
            os.replace(temps[ext], final)
            placed.append(final)
    except BaseException:
        for path in placed:  # a song's files appear together or not at all
            if path not in existed:
                path.unlink(missing_ok=True)
        raise
    finally:
        for tmp in temps.values():
            tmp.unlink(missing_ok=True)


def check_targets(source: Any, outputs: dict[str, Path], claimed: dict[Path, Any], *,
                  overwrite: bool) -> None:
    """One input's outputs are free: no other input of this run writes them, and none exists
    (unless ``overwrite``)."""
    for target in outputs.values():
        if target in claimed:
            raise ConfigError(f"{source}: its output {target} is also the output of {claimed[target]}")
        if target.exists() and not overwrite:
            raise OutputExistsError(f"{target}: already exists (pass --overwrite to replace it)")


def dance_files(music: Sequence[str | os.PathLike], *, out_dir: str | os.PathLike,
                formats: Sequence[str], checkpoint: str | os.PathLike | None,
                seed_motion: str | os.PathLike | None, start: float | None, end: float | None,
                fps: int, seed: int, device: str, overwrite: bool, quiet: bool,
                prog: str = "danceanyway generate") -> int:
    """Dance to every file in ``music``; returns the exit status (1 if any song failed).

    Errors that concern every song (checkpoint, seed motion, options) raise; errors of one
    song are printed as one line and the other songs continue.
    """
    import torch

    from ..pipeline import check_options, load_model

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"-o {out}: exists and is not a folder")
    check_options(checkpoint=checkpoint, seed_motion=seed_motion, start=start, end=end,
                  fps=fps, seed=seed, device=device, model=None)
    loaded = load_model(checkpoint, device=device)
    threads = torch.get_num_threads()
    if loaded.device.type == "cpu":
        # Batch-1 calls on 70-frame windows are too small for intra-op threads to pay off:
        # on a busy 2-core machine 2 threads made BPS 60x slower than 1 (oversubscription).
        torch.set_num_threads(1)
    try:
        return _dance_all(music, loaded=loaded, out=out, formats=formats, seed_motion=seed_motion,
                          start=start, end=end, fps=fps, seed=seed, overwrite=overwrite,
                          quiet=quiet, prog=prog)
    finally:
        torch.set_num_threads(threads)


def _dance_all(music: Sequence[str | os.PathLike], *, loaded: Any, out: Path, formats: Sequence[str],
               seed_motion: str | os.PathLike | None, start: float | None, end: float | None,
               fps: int, seed: int, overwrite: bool, quiet: bool, prog: str) -> int:
    from ..seeds import load_seed

    load_seed(seed_motion, seed_frames=loaded.clip_config.seed_frames,
              model_fps=loaded.audio_config.fps, seed_bank=loaded.seed_bank, seed=seed)

    failures: list[tuple[str, str]] = []
    plans: list[tuple[Path, dict[str, Path]]] = []
    claimed: dict[Path, Path] = {}
    for item in music:
        path = Path(item)
        outputs = {ext: out / f"{path.stem}.{ext}" for ext in formats}
        try:
            if not path.is_file():
                raise AudioError(f"{path}: music file not found")
            check_targets(path, outputs, claimed, overwrite=overwrite)
        except DanceAnyWayError as exc:
            failures.append((str(path), str(exc)))
            if len(music) > 1:
                print(f"{prog}: error: {exc}", file=sys.stderr)
            continue
        claimed.update({target: path for target in outputs.values()})
        plans.append((path, outputs))

    for path, outputs in plans:
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                dance = load_and_generate(path, loaded=loaded, seed_motion=seed_motion, start=start,
                                          end=end, fps=fps, seed=seed, progress=not quiet)
            for w in caught:
                _warn(prog, w.message)
            out.mkdir(parents=True, exist_ok=True)
            _write_outputs(dance, outputs, overwrite=overwrite)
        except DanceAnyWayError as exc:
            failures.append((str(path), str(exc)))
            if len(music) > 1:
                print(f"{prog}: error: {exc}", file=sys.stderr)
            continue
        if not quiet:
            names = ", ".join(str(p) for p in outputs.values())
            print(f"{path} -> {names} ({dance.duration:.1f} s of dance in {time.perf_counter() - t0:.1f} s)")

    if len(music) == 1 and failures:
        raise DanceAnyWayError(failures[0][1])
    if len(music) > 1 and (failures or not quiet):
        summary = f"{len(music) - len(failures)} of {len(music)} songs danced"
        if failures:
            order = {str(Path(m)): i for i, m in enumerate(music)}
            failures.sort(key=lambda item: order.get(item[0], len(order)))
            reasons = "; ".join(f"{Path(name).name} ({_strip_path(reason, name)})" for name, reason in failures)
            summary += f"; failed: {reasons}"
        print(summary, file=sys.stderr if failures else sys.stdout)
    return 1 if failures else 0


def _strip_path(reason: str, name: str) -> str:
    """The summary names the song already; drop a leading ``<path>: `` from its error."""
    prefix = f"{name}: "
    return reason[len(prefix):] if reason.startswith(prefix) else reason


def load_and_generate(path: Path, *, loaded: Any, **kwargs: Any) -> Any:
    from ..pipeline import generate

    return generate(path, model=loaded, device=loaded.device, **kwargs)


def run(args: argparse.Namespace) -> int:
    formats = parse_formats(args.format)
    seed_motion = args.seed_motion if args.seed_motion is not None else args.seed_pose
    return dance_files(args.music, out_dir=args.out_dir, formats=formats,
                       checkpoint=args.checkpoint, seed_motion=seed_motion, start=args.start,
                       end=args.end, fps=args.fps, seed=args.seed, device=args.device,
                       overwrite=args.overwrite, quiet=args.quiet)
