"""The door of :func:`danceanyway.generate`: every argument checked once, before any work.

After these checks the steps trust their inputs: :mod:`danceanyway.pipeline` does not check
them again, and a command with many songs (``generate A.wav B.wav``) checks the options once
and each song's file as it comes (:mod:`danceanyway.batch`).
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
from .upsample import OUTPUT_FPS


def check_inputs(music: Any, *, checkpoint: Any, seed_motion: Any, start: Any, end: Any,
                 fps: Any, seed: Any, device: Any, model: Any, travel: Any = "feet") -> torch.device:
    """Validate every argument of :func:`~danceanyway.pipeline.generate` before any work; errors
    name the argument. Returns the resolved device."""
    if not isinstance(music, (str, os.PathLike)):
        raise AudioError(f"music={music!r}: expected a path to an audio file")
    if not Path(music).is_file():
        raise AudioError(f"{music}: music file not found")
    return check_options(checkpoint=checkpoint, seed_motion=seed_motion, start=start, end=end,
                         fps=fps, seed=seed, device=device, model=model, travel=travel)


def check_options(*, checkpoint: Any, seed_motion: Any, start: Any, end: Any, fps: Any,
                  seed: Any, device: Any, model: Any, travel: Any = "feet") -> torch.device:
    """The checks of :func:`check_inputs` that do not depend on the music file (a command
    with many songs makes them once). Returns the resolved device."""
    if model is not None and not isinstance(model, (LoadedModel, DanceAnyWayModel)):
        raise ConfigError(f"model: got a {type(model).__name__}, expected a LoadedModel "
                          f"(danceanyway.model_file.load_model) or a DanceAnyWayModel")
    if travel not in TRAVEL_SOURCES:
        raise ConfigError(f"travel={travel!r}: expected one of {', '.join(TRAVEL_SOURCES)}")
    if checkpoint is not None:
        if model is not None:
            raise ConfigError("checkpoint and model: pass one of them, not both")
        if not isinstance(checkpoint, (str, os.PathLike)):
            raise CheckpointError(f"checkpoint={checkpoint!r}: expected a path to a model file")
        if not Path(checkpoint).is_file():
            raise CheckpointError(f"{checkpoint}: checkpoint not found")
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
    return resolve_device(device)


def check_genre(genre: Any) -> str | None:
    """The genre asked for, as its name (``danceanyway.genres``: names and codes, any case);
    None for none. One line listing the valid names otherwise."""
    return None if genre is None else parse_genre(genre)


def check_genre_input(loaded: LoadedModel, genre: str | None) -> None:
    """A genre needs a model trained with one (``train --genres``)."""
    if genre is not None and loaded.model.cfg.genres == 0:
        raise ConfigError(f"{loaded.checkpoint or 'model'}: has no genre input (trained without "
                          f"--genres), so it cannot dance {genre!r}; leave out the genre")
