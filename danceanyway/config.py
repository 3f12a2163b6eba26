"""Frozen configuration dataclasses, the single source of truth for sizes and timing.

Every config round-trips through JSON (``to_dict`` / ``from_dict``) and rejects unknown keys, so
a checkpoint can carry its config as a plain dict and rebuild the model exactly.

The model runs at ``AudioConfig.fps`` (10 fps, the paper's). Audio is resampled to
``sample_rate = fps * hop_length`` so that one audio frame is one motion frame by construction.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field, fields
from typing import Any, TypeVar

from .errors import ConfigError

T = TypeVar("T", bound="_Config")


class _Config:
    """Mixin: dict/JSON round-trip with unknown-key rejection and light validation."""

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)  # type: ignore[arg-type]

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)

    @classmethod
    def from_dict(cls: type[T], data: dict[str, Any]) -> T:
        if not isinstance(data, dict):
            raise ConfigError(f"{cls.__name__}: expected a dict, got {type(data).__name__}")
        known = {f.name: f for f in fields(cls)}  # type: ignore[arg-type]
        unknown = sorted(set(data) - set(known))
        if unknown:
            raise ConfigError(f"{cls.__name__}: unknown keys {unknown}; known keys are {sorted(known)}")
        kwargs = {}
        for name, value in data.items():
            if isinstance(value, list):
                value = tuple(value)
            kwargs[name] = value
        try:
            return cls(**kwargs)  # type: ignore[call-arg]
        except TypeError as exc:
            raise ConfigError(f"{cls.__name__}: {exc}") from None

    @classmethod
    def from_json(cls: type[T], text: str) -> T:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ConfigError(f"{cls.__name__}: invalid JSON ({exc})") from None
        return cls.from_dict(data)

    def replace(self: T, **changes: Any) -> T:
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]


def _positive(cfg: object, *names: str) -> None:
    for name in names:
        value = getattr(cfg, name)
        if not (isinstance(value, (int, float)) and value > 0):
            raise ConfigError(f"{type(cfg).__name__}.{name} must be > 0, got {value!r}")


@dataclass(frozen=True)
class AudioConfig(_Config):
    """Audio feature extraction, aligned to the motion frame rate.

    ``sample_rate = fps * hop_length``: 10 fps x 1536 = 15360 Hz. 1536 = 3 * 2**9 keeps the
    constant-Q transform behind Chroma CENS valid (hop must be a multiple of 2**(octaves-1)).
    Beats are tracked on a finer hop (``beat_hop_length``) and rounded to motion frames.
    """

    fps: int = 10
    hop_length: int = 1536
    n_mfcc: int = 20  # MFCC + delta + delta-delta -> 3 * n_mfcc channels
    n_chroma: int = 12
    beat_hop_length: int = 512
    delta_width: int = 9

    def __post_init__(self) -> None:
        _positive(self, "fps", "hop_length", "n_mfcc", "n_chroma", "beat_hop_length", "delta_width")
        if self.delta_width < 3 or self.delta_width % 2 == 0:
            raise ConfigError(f"AudioConfig.delta_width must be odd and >= 3, got {self.delta_width}")

    @property
    def sample_rate(self) -> int:
        return self.fps * self.hop_length

    @property
    def mfcc_channels(self) -> int:
        return 3 * self.n_mfcc


@dataclass(frozen=True)
class ClipConfig(_Config):
    """Training clips: 7 s windows at 10 fps (T = 70), 2 s seed (T_S = 20), 0.5 s stride."""

    clip_frames: int = 70
    seed_frames: int = 20
    stride_frames: int = 5
    max_beats: int = 20  # |B|
    seed_beats: int = 3  # |B_S|

    def __post_init__(self) -> None:
        _positive(self, "clip_frames", "seed_frames", "stride_frames", "max_beats", "seed_beats")
        if self.seed_frames >= self.clip_frames:
            raise ConfigError(
                f"ClipConfig.seed_frames ({self.seed_frames}) must be < clip_frames ({self.clip_frames})"
            )
        if self.seed_beats >= self.max_beats:
            raise ConfigError(
                f"ClipConfig.seed_beats ({self.seed_beats}) must be < max_beats ({self.max_beats})"
            )
