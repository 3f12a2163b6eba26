"""The motion formats: one module each, found by name, so a new format is one new module.

A format module defines ``FORMAT = MotionFormat(...)``: the suffixes it owns (or, for a folder
source, a ``folder`` test), a ``read(path, fps) -> Motion`` and, if it can be written, a
``write(path, dance)`` that writes a generated dance (:class:`~danceanyway.motion.core.Exportable`)
to ``path`` directly: :func:`danceanyway.motion.write_motions` gives it a temporary path and
makes the result atomic, all of a dance's files together. Every module in this package is imported by
:func:`registry` and must define one; nothing else needs to change to add a format.
"""

from __future__ import annotations

import pkgutil
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ...registry import collect


@dataclass(frozen=True)
class MotionFormat:
    """One format's entry in the registry.

    Attributes
    ----------
    name : str
        What ``--format`` calls it (``"npz"``, ``"bvh"``, ...).
    suffixes : tuple of str
        File suffixes it owns, lower case with the dot; empty for a folder source.
    read : callable or None
        ``read(path, fps) -> Motion``; ``fps`` is the rate for files that store none (``None``:
        the file must state it).
    write : callable or None
        ``write(path, dance)``: the dance's bytes into ``path`` (a temporary file).
    describe : str
        One phrase for messages: "a .bvh with the SMPL-24 joint names".
    folder : callable or None
        For folder sources: ``folder(path) -> bool``, whether a folder is one of its sources.
    bones : callable or None
        ``bones(motion, fps=, floor=) -> (bones, root)`` when the format has its own skeleton
        rules (Dance with Melody); others are resampled from their joints.
    options : tuple of str
        Writer options it takes as keywords (``"figure"`` for the viewer page); a writer is
        given only its own, so one ``write_motions`` call serves every format.
    """

    name: str
    suffixes: tuple[str, ...]
    read: Callable[..., Any] | None
    write: Callable[..., Any] | None
    describe: str
    folder: Callable[[Path], bool] | None = None
    bones: Callable[..., tuple[np.ndarray, np.ndarray]] | None = None
    options: tuple[str, ...] = ()


@lru_cache(maxsize=1)
def registry() -> dict[str, MotionFormat]:
    """Every format of this package, by name, in module-name order."""
    names = sorted(info.name for info in pkgutil.iter_modules(__path__))
    return collect((f"{__name__}.{name}" for name in names), attribute="FORMAT", entry=MotionFormat)
