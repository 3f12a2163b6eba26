"""The doors of :class:`danceanyway.Dancer`: every argument checked once, before any work.

:func:`check_model_options` when a dancer loads its model, :func:`check_take_options` and
:func:`check_genre` when it starts a take, :func:`check_music` for each song. After these
checks the steps trust their inputs: :mod:`danceanyway.pipeline` does not check them again,
and a command with many songs (``generate A.wav B.wav``) checks the options once and each
song's file as it comes (:mod:`danceanyway.batch`).
"""

from __future__ import annotations

import math
import numbers
import os
from pathlib import Path
from typing import Any

import torch

from .devices import resolve_device
from .errors import AudioError, CheckpointError, ConfigError, MotionFormatError
from .floor import TRAVEL_SOURCES
from .genres import parse_genre
from .model_file import LoadedModel
from .models import DanceAnyWayModel
from .config import OUTPUT_FPS


def check_music(music: Any) -> Path:
    """A music file's path, or one :class:`AudioError` line naming it."""
    if not isinstance(music, (str, os.PathLike)):
        raise AudioError(f"music={music!r}: expected a path to an audio file")
    if Path(music).is_dir():
        raise AudioError(f"{music}: is a folder, expected a music file")
    if not Path(music).is_file():
        raise AudioError(f"{music}: music file not found")
    return Path(music)


def check_model_options(*, checkpoint: Any, device: Any, model: Any) -> torch.device:
    """The arguments of :class:`~danceanyway.dancer.Dancer`: which model, on which device.
    Returns the resolved device."""
    if model is not None and not isinstance(model, (LoadedModel, DanceAnyWayModel)):
        raise ConfigError(f"model: got a {type(model).__name__}, expected a LoadedModel "
                          f"(danceanyway.model_file.load_model) or a DanceAnyWayModel")
    if checkpoint is not None:
        if model is not None:
            raise ConfigError("checkpoint and model: pass one of them, not both")
        if not isinstance(checkpoint, (str, os.PathLike)):
            raise CheckpointError(f"checkpoint={checkpoint!r}: expected a path to a model file")
        if not Path(checkpoint).is_file():
            raise CheckpointError(f"{checkpoint}: checkpoint not found")
    return resolve_device(device)


def check_take_options(*, seed_motion: Any, start: Any, end: Any, fps: Any, seed: Any, travel: Any = "feet") -> None:
    """The options of a take (:meth:`~danceanyway.dancer.Dancer.take`), one
    :class:`~danceanyway.errors.DanceAnyWayError` line naming the first that is wrong."""
    if travel not in TRAVEL_SOURCES:
        raise ConfigError(f"travel={travel!r}: expected one of {', '.join(TRAVEL_SOURCES)}")
    if seed_motion is not None and not (isinstance(seed_motion, str) and seed_motion == "idle"):
        if not isinstance(seed_motion, (str, os.PathLike)):
            raise MotionFormatError(f"seed_motion={seed_motion!r}: expected None, 'idle' or a motion file path")
        if not Path(seed_motion).exists():  # a file, or a Dance-with-Melody folder
            raise MotionFormatError(f"{seed_motion}: seed motion file not found")
    for name, value in (("start", start), ("end", end)):
        if value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
            raise ConfigError(f"{name}={value!r}: expected a number of seconds")
        if value < 0:
            raise ConfigError(f"{name}={value!r}: expected seconds >= 0")
    if start is not None and end is not None and not start < end:
        raise ConfigError(f"start={start!r}, end={end!r}: expected start < end")
    if isinstance(fps, bool) or not isinstance(fps, numbers.Integral) or int(fps) not in OUTPUT_FPS:
        raise ConfigError(f"fps={fps!r}: expected one of {', '.join(map(str, OUTPUT_FPS))}")
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or not 0 <= seed < 2**63:
        raise ConfigError(f"seed={seed!r}: expected an integer in [0, 2**63)")


def check_genre(genre: Any) -> str | None:
    """The genre asked for, as its name (``danceanyway.genres``: names and codes, any case);
    None for none. One line listing the valid names otherwise."""
    return None if genre is None else parse_genre(genre)


def check_genre_input(loaded: LoadedModel, genre: str | None) -> None:
    """A genre needs a model trained with one (``train --genres``)."""
    if genre is not None and loaded.model.cfg.genres == 0:
        raise ConfigError(f"{loaded.checkpoint or 'model'}: has no genre input (trained without "
                          f"--genres), so it cannot dance {genre!r}; leave out the genre")
