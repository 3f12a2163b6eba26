"""One exception family for everything a user can get wrong, and how its messages are shown.

The CLI turns any :class:`DanceAnyWayError` into a single line on stderr and a non-zero exit;
anything else is a bug and keeps its traceback. What a message echoes from a file or an
argument goes through :func:`shown` (a value: its repr, cut) and every line the CLI prints
through :func:`printable` (control characters escaped, cut), so a crafted file's ANSI escapes
or newlines never reach the terminal as such.
"""

from __future__ import annotations

from typing import Any

#: The longest line the CLI prints (a message quoting a 100 KB argument is cut to this).
MAX_LINE_CHARS = 2000


def shown(value: Any, limit: int = 40) -> str:
    """A value as a message echoes it: its repr (control characters escaped), cut to ``limit``."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def printable(text: str, *, limit: int = MAX_LINE_CHARS) -> str:
    """``text`` as one line a terminal shows as written: every character that is not printable
    (ANSI escapes, newlines, carriage returns, bidi overrides) as its Python escape, and the
    line cut to ``limit`` characters, saying how many more there were."""
    out = "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)
    if len(out) <= limit:
        return out
    keep = limit - 40
    return f"{out[:keep]}... ({len(out) - keep} more characters)"


class DanceAnyWayError(Exception):
    """Base class of every error this package raises for bad input or bad state."""


class AudioError(DanceAnyWayError):
    """An audio file is missing, unreadable, empty, non-finite or too short."""


class MotionFormatError(DanceAnyWayError):
    """A motion file (AIST++ pkl, npz, BVH) is missing, malformed or of the wrong kind."""


class DatasetError(DanceAnyWayError):
    """A dataset folder or cache is inconsistent (missing splits, music, sequences)."""


class ConfigError(DanceAnyWayError):
    """A configuration has unknown keys or invalid values."""


class CheckpointError(DanceAnyWayError):
    """A checkpoint is missing, corrupt or incompatible with this version."""


class OutputExistsError(DanceAnyWayError):
    """An output file exists and overwriting was not allowed."""


def describe_error(exc: BaseException) -> str:
    """One line for a user: this package's message, or an OS error's path and cause."""
    if isinstance(exc, OSError) and not isinstance(exc, DanceAnyWayError):
        where = exc.filename if exc.filename is not None else "output"
        return f"{where}: {exc.strerror or exc}"
    return str(exc)
