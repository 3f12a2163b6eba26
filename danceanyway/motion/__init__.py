"""The motion layer: one :class:`Motion` type, and one reader and one writer for every format.

- :func:`read_motion` takes any source the package reads (a file by its suffix, or a
  Dance-with-Melody sequence folder) and gives a :class:`Motion` at the source's own rate;
- :func:`write_motion` writes a dance in the format its suffix names;
- :func:`motion_bones` gives a motion's rigid bones and pelvis path at any rate.

The formats are the modules of :mod:`danceanyway.motion.formats`, one each, listed by its
registry (every list of formats in the package comes from it); a new one is one new module there. This layer imports numpy, scipy and matplotlib only, never torch,
so ``danceanyway.metrics`` stays torch-free.
"""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..errors import ConfigError, MotionFormatError
from ..io import as_path, atomic_files, check_writable
from ..skeleton import joints_to_bones
from ..upsample import resample_motion
from ..skeleton import SMPL_FPS
from .core import (
    Exportable, Motion, check_array, check_fps, check_joints, check_positive, check_rotations,
    resample_joints, up_axis,
)
from .formats import MotionFormat, registry
from .safe_pickle import read_pickle

__all__ = [
    "SMPL_FPS", "Exportable", "Motion", "MotionFormat", "check_array", "check_fps", "check_joints", "check_positive",
    "check_rotations", "describe_sources", "format_for", "motion_bones", "motion_name", "read_motion", "read_pickle",
    "readable_formats", "readable_suffixes", "resample_joints", "up_axis", "writable_formats", "write_motion", "write_motions",
]


def readable_suffixes() -> tuple[str, ...]:
    """File suffixes :func:`read_motion` reads, from the format registry."""
    return tuple(s for f in registry().values() if f.read is not None for s in f.suffixes)


def readable_formats() -> tuple[str, ...]:
    """Format names :func:`read_motion` reads, from the format registry."""
    return tuple(f.name for f in registry().values() if f.read is not None)


def writable_formats() -> tuple[str, ...]:
    """Format names :func:`write_motion` writes, from the format registry."""
    return tuple(f.name for f in registry().values() if f.write is not None)


def describe_sources() -> str:
    """"a Dance-with-Melody sequence folder, an AIST++ motion .pkl, ..." for messages."""
    phrases = [f.describe for f in registry().values() if f.read is not None]
    return ", ".join(phrases[:-1]) + " or " + phrases[-1] if len(phrases) > 1 else phrases[0]


def format_for(path: str | os.PathLike, *, reading: bool) -> MotionFormat:
    """The format that reads (or writes) ``path``; MotionFormatError naming it if none does."""
    path = Path(path)
    for fmt in registry().values():
        if (fmt.read if reading else fmt.write) is None:
            continue
        if reading and path.is_dir():
            if fmt.folder is not None and fmt.folder(path):
                return fmt
        elif any(path.name.lower().endswith(suffix) for suffix in fmt.suffixes):
            return fmt
    if reading and path.is_dir():
        raise MotionFormatError(f"{path}: a folder, but not a motion source (expected {describe_sources()})")
    if reading:
        raise MotionFormatError(f"{path}: unknown motion format {path.suffix!r}; expected {describe_sources()}")
    raise ConfigError(f"{path}: unknown output format {path.suffix!r}; expected one of "
                      f"{', '.join('.' + n for n in writable_formats())}")


def motion_name(path: str | os.PathLike) -> str:
    """A source's name without its format's suffix (``clip`` for ``clip.t2.json``), a folder's own name."""
    path = Path(path)
    if path.is_dir():
        return path.name
    lower = path.name.lower()
    for fmt in registry().values():
        for suffix in fmt.suffixes:
            if lower.endswith(suffix) and len(suffix) > len(path.suffix):
                return path.name[: -len(suffix)]
    return path.stem


def read_motion(path: str | os.PathLike, *, fps: float | None = None, min_frames: int = 1) -> Motion:
    """Read any motion source as 24 SMPL joints in metres, y up, at the source's own rate.

    Parameters
    ----------
    path : str or PathLike
        Any source of :func:`describe_sources` (a file by its suffix, or a Dance-with-Melody
        sequence folder).
    fps : float, optional
        Frame rate of files that do not state their own (an npz without ``fps``, EDGE and
        Bailando pickles); without it such a file is refused. Formats with a rate keep theirs.
    min_frames : int
        The fewest frames the caller can work with.

    Raises
    ------
    MotionFormatError
        One line naming the path: missing, of an unknown kind, malformed, or too short.
    """
    path = as_path(path, what="a motion file")
    if fps is not None:
        fps = check_fps(fps)
    if not path.exists():
        raise MotionFormatError(f"{path}: motion not found (expected {describe_sources()})")
    fmt = format_for(path, reading=True)
    motion = dataclasses.replace(fmt.read(path, fps), kind=fmt.name)
    check_joints(motion.joints, name=str(path), min_frames=min_frames)
    check_fps(motion.fps, name=f"{path}: frame rate")
    return motion


def write_motion(path: str | os.PathLike, dance: Exportable, *, overwrite: bool = False, **options: Any) -> Path:
    """Write ``dance`` in the format of ``path``'s suffix, atomically (:func:`write_motions`)."""
    return write_motions(dance, [path], overwrite=overwrite, **options)[0]


def write_motions(dance: Exportable, paths: Sequence[str | os.PathLike], *,
                  overwrite: bool = False, **options: Any) -> list[Path]:
    """Write ``dance`` once per path, each in the format of its suffix: all files or none.

    ``options`` are writer options (``figure="mannequin"`` for ``.html``); each format is given
    the ones it declares (``MotionFormat.options``), and an option no format knows is refused.

    Every file is written to a temporary name beside it and the names are put in place at the
    end (``io.atomic_files``); if any format fails, nothing of this call is left.

    Raises
    ------
    ConfigError
        For a suffix no format writes (before anything is written).
    OutputExistsError
        If a path exists and ``overwrite`` is false (also one that appears while writing).
    """
    finals = [as_path(p, what="an output file") for p in paths]
    formats = [format_for(p, reading=False) for p in finals]
    known = {name for fmt in registry().values() for name in fmt.options}
    unknown = sorted(set(options) - known)
    if unknown:
        raise ConfigError(f"write_motions: unknown writer option(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
    for final in finals:
        check_writable(final, overwrite=overwrite)
    with atomic_files(finals, overwrite=overwrite) as temps:
        for fmt, tmp in zip(formats, temps):
            fmt.write(tmp, dance, **{k: v for k, v in options.items() if k in fmt.options})
    return finals


def motion_bones(motion: Motion, *, fps: int, floor: str = "feet") -> tuple[np.ndarray, np.ndarray]:
    """Unit bone directions and pelvis path at ``fps``: ``floor(n * fps / motion.fps)`` frames.

    A format with its own skeleton rules (Dance with Melody: its floor rule ``floor``,
    ``"feet"``, ``"constant"`` or ``"track"``) gives them; other sources keep their heights.
    """
    fmt = registry().get(motion.kind)
    if fmt is not None and fmt.bones is not None:
        return fmt.bones(motion, fps=fps, floor=floor)
    bones, root = joints_to_bones(motion.joints)
    frames = max(1, int(math.floor(motion.joints.shape[0] * fps / motion.fps + 1e-9)))
    return resample_motion(bones, root, src_fps=motion.fps, dst_fps=fps, frames=frames)
