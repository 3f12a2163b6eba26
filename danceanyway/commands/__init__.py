"""The ``danceanyway`` subcommands, one module each, and the arguments they share."""

from __future__ import annotations

import argparse

from ..devices import DEVICE_CHOICES


def add_device_argument(parser: argparse.ArgumentParser, *, help: str) -> None:
    """``--device``, the same for every command; checked once, by ``resolve_device``."""
    parser.add_argument("--device", default="auto", metavar="DEVICE",
                        help=f"{help}: {DEVICE_CHOICES} (default: auto = cuda if available)")
