"""Command-line interface: a thin layer over the package.

Each subcommand lives in ``danceanyway/commands/<name>.py`` and defines
``add_arguments(parser)`` and ``run(args) -> int``. Modules are imported only when their
command runs, so ``danceanyway --help`` stays fast and needs no torch.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from . import __version__
from .errors import DanceAnyWayError

# name -> (module, one-line help). Order is the order shown in --help.
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("demo", "dance to the bundled example song with the bundled model"),
    "generate": ("generate", "music file(s) -> dance (npz, bvh, pkl, mp4)"),
    "synth-data": ("synth_data", "write a procedural music+dance dataset in the AIST++ layout"),
    "prepare": ("prepare", "preprocess AIST++ and/or Dance-with-Melody into a training cache"),
    "convert": ("convert", "any motion (DWM folder, AIST++ pkl, npz, bvh) -> npz, bvh, pkl, mp4"),
    "train": ("train", "train BPS, RPS and the trajectory predictor"),
    "summary": ("summary", "parameter counts of every network for a preset"),
    "metrics": ("metrics", "FID_k, FID_g, diversity, BAS and PFC for folders of motions"),
    "evaluate": ("evaluate", "the paper's Table 1 protocol: generate for a split and score it"),
}


class _Parser(argparse.ArgumentParser):
    """Usage mistakes get one line (like every other user error), not a usage dump."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    parser = _Parser(
        prog="danceanyway",
        description="Turn any piece of music into a beat-aligned 3D dance (DanceAnyWay, AAAI'24).",
    )
    parser.add_argument("--version", action="version", version=f"danceanyway {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if only is None or name == only:
            try:
                mod = importlib.import_module(f"danceanyway.commands.{module}")
            except ModuleNotFoundError as exc:
                if exc.name != f"danceanyway.commands.{module}":
                    raise
                continue
            mod.add_arguments(p)
            p.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(only=command if command in COMMANDS else None)
    args = parser.parse_args(argv)
    if getattr(args, "_run", None) is None:
        parser.print_help()
        return 0 if args.command is None else 2
    try:
        return int(args._run(args) or 0)
    except DanceAnyWayError as exc:
        print(f"danceanyway {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"danceanyway {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
