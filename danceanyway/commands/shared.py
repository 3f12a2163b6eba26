"""What the commands share: the options of writing dances (and ``--device``), the parsing of
``--format``, and the printing of a batch (one line per failure, the summary, the exit status).

One home for them: ``generate``, ``demo``, ``convert``, ``train`` and ``evaluate``
import from here, never from each other.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import warnings
from typing import Any, Iterator, Sequence

from ..batch import BatchResult
from ..devices import DEVICE_CHOICES
from ..errors import ConfigError, DanceAnyWayError, printable
from ..motion import writable_formats
from ..config import OUTPUT_FPS
from ..viewer import FIGURES


def add_device_argument(parser: argparse.ArgumentParser, *, help: str) -> None:
    """``--device``, the same for every command; checked once, by ``resolve_device``."""
    parser.add_argument("--device", default="auto", metavar="DEVICE",
                        help=f"{help}: {DEVICE_CHOICES} (default: auto = cuda if available)")


def add_dataset_arguments(parser: argparse.ArgumentParser, *, evaluable: bool = False) -> None:
    """``--aist DIR``, ``--music DIR``, ``--dwm DIR``, ...: every dataset's options, from the
    data registry (only those the Table 1 protocol scores against with ``evaluable``)."""
    from ..data.registry import dataset_options

    for option, text in dataset_options(evaluable=evaluable).items():
        parser.add_argument(f"--{option}", metavar="DIR", help=text)


def dataset_values(args: argparse.Namespace) -> dict[str, Any]:
    """The datasets' options as the command line gave them (:func:`add_dataset_arguments`)."""
    from ..data.registry import dataset_options

    return {option: getattr(args, option, None) for option in dataset_options()}


def add_write_arguments(parser: argparse.ArgumentParser, *, formats: str, out_required: bool = False,
                        format_note: str = "", fps_note: str = "") -> None:
    """``-o``, ``--format`` (default ``formats``), ``--fps``, ``--figure``, ``--overwrite`` and
    ``--quiet``: how every command that writes dances writes them (:func:`parse_formats`)."""
    if out_required:
        parser.add_argument("-o", "--out-dir", required=True, metavar="OUTDIR", help="folder for the outputs")
    else:
        parser.add_argument("-o", "--out-dir", default=".", metavar="OUTDIR",
                            help="folder for the outputs (default: the current folder)")
    parser.add_argument("--format", default=formats, metavar="FMT[,FMT...]",
                        help=f"comma-separated output formats from {','.join(writable_formats())} "
                             f"(default: {formats}){format_note}")
    parser.add_argument("--fps", type=int, choices=OUTPUT_FPS, default=30,
                        help=f"output frame rate (default: 30){fps_note}")
    parser.add_argument("--figure", choices=FIGURES, default="sticks",
                        help="what an html page draws: joints and bones (sticks, the default) or the "
                             "skinned mannequin of the glb export")
    parser.add_argument("--overwrite", action="store_true", help="replace existing output files")
    parser.add_argument("--quiet", action="store_true", help="print only errors and warnings")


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


@contextlib.contextmanager
def warnings_as_lines(prog: str) -> Iterator[None]:
    """Print the block's warnings as ``<prog>: warning: ...`` lines on stderr."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            yield
        finally:
            for w in caught:
                print(printable(f"{prog}: warning: {w.message}"), file=sys.stderr)


def print_error(prog: str, count: int) -> Any:
    def show(item: str, reason: str) -> None:
        if count > 1:
            print(printable(f"{prog}: error: {reason}"), file=sys.stderr)
    return show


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


