"""Command-line interface: a thin layer over the package.

Each subcommand lives in ``danceanyway/commands/<name>.py`` and defines
``add_arguments(parser)`` and ``run(args) -> int``. Modules are imported only when their
command runs, so ``danceanyway --help`` stays fast and needs no torch.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import signal
import sys
import traceback
from typing import Any

from .version import __version__
from .errors import DanceAnyWayError, describe_error, printable

DEBUG_ENV = "DANCEANYWAY_DEBUG"


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the command is, so it unwinds (and cleans up) as Ctrl-C does."""


def _terminate(signum: int, frame: Any) -> None:
    raise Terminated()

#: The commands that dance songs: their features worker is forked as they start (danceanyway.song).
DANCING = ("demo", "generate")

# name -> (module, one-line help). Order is the order shown in --help. {reads} and {writes} are
# the format registry's names (danceanyway.motion.formats).
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("demo", "dance to the bundled example song with the bundled model"),
    "generate": ("generate", "music file(s) -> dance ({writes})"),
    "synth-data": ("synth_data", "write a procedural music+dance dataset in the AIST++ layout"),
    "prepare": ("prepare", "preprocess AIST++ and/or Dance-with-Melody into a training cache"),
    "convert": ("convert", "any motion ({reads}) -> {writes}"),
    "retarget": ("retarget", "put a dance on your own rigged character (.glb / .vrm): it dances"),
    "view": ("view", "dances side by side in the browser: one self-contained HTML page"),
    "train": ("train", "train BPS, RPS and the trajectory predictor"),
    "summary": ("summary", "parameter counts of every network for a preset"),
    "metrics": ("metrics", "FID_k, FID_g, diversity, BAS and PFC for folders of motions"),
    "evaluate": ("evaluate", "the paper's Table 1 protocol: generate for a split and score it"),
    "study": ("study", "the paper's perceptual study as a web app: create, serve, results"),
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
    parser.add_argument("--debug", action="store_true",
                        help=f"show the traceback of an error (also {DEBUG_ENV}=1); anywhere on the line")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    formats = _format_names()
    for name, (module, help_text) in COMMANDS.items():
        help_text = help_text.format(**formats)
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


def _format_names() -> dict[str, str]:
    from .motion import readable_formats, writable_formats

    return {"reads": ", ".join(readable_formats()), "writes": ", ".join(writable_formats())}


def main(argv: list[str] | None = None) -> int:
    """Run one command; every failure is one line on stderr and an exit status.

    1: an error (this package's, or an OS error naming the path and the cause); 2: a usage
    mistake; 130: Ctrl-C; 143: SIGTERM. Only ``--debug`` (or ``DANCEANYWAY_DEBUG=1``) shows a
    traceback.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    debug = "--debug" in argv or os.environ.get(DEBUG_ENV, "") not in ("", "0")
    argv = [a for a in argv if a != "--debug"]
    command = next((a for a in argv if not a.startswith("-")), None)
    prog = f"danceanyway {command}" if command in COMMANDS else "danceanyway"
    # matplotlib logs cache-folder and font-cache notes through `logging`: not the user's business
    logging.getLogger("matplotlib").setLevel(logging.ERROR)
    if command in DANCING and not {"-h", "--help"} & set(argv):
        from .song import start_worker  # light: forks before the parser imports the command

        start_worker()  # before the SIGTERM handler: the worker keeps the default one
    previous = _on_sigterm(_terminate)
    try:
        parser = build_parser(only=command if command in COMMANDS else None)  # imports the command
        args = parser.parse_args(argv)
        if getattr(args, "_run", None) is None:
            parser.print_help()
            return 0 if args.command is None else 2
        return int(args._run(args) or 0)
    except Terminated:
        print(f"{prog}: terminated", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except (DanceAnyWayError, OSError) as exc:
        _show(prog, f"error: {describe_error(exc)}", debug)
        return 1
    except Exception as exc:  # a bug: one line, the traceback on request
        _show(prog, f"internal error: {type(exc).__name__}: {exc} (rerun with --debug for the traceback)", debug)
        return 1
    finally:
        if command in DANCING:
            from .song import stop_worker

            stop_worker()  # one no dance took (a usage mistake, a bad option)
        _on_sigterm(previous)


def _on_sigterm(handler: Any) -> Any:
    """Install ``handler`` for SIGTERM (main thread only); returns the previous one."""
    if handler is None:
        return None
    try:
        return signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread (an embedding application): leave it alone
        return None


def _show(prog: str, line: str, debug: bool) -> None:
    if debug:
        traceback.print_exc()
    print(f"{prog}: {printable(line)}", file=sys.stderr)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
