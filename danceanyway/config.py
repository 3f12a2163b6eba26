"""Frozen configuration dataclasses, the single source of truth for sizes and timing.

Every config round-trips through JSON (``to_dict`` / ``from_dict``) and rejects unknown keys, so
a checkpoint can carry its config as a plain dict and rebuild the model exactly.

The model runs at ``AudioConfig.fps`` (10 fps, the paper's). Audio is resampled to
``sample_rate = fps * hop_length`` so that one audio frame is one motion frame by construction.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, fields
from typing import Any, Literal, TypeVar

from .errors import ConfigError

#: Output rates: multiples of the model's 10 fps that divide the SMPL rate (60 fps, the AIST++ pkl
#: export). Here, not in ``upsample`` (scipy), so a command's parser names them without scipy.
OUTPUT_FPS: tuple[int, ...] = (10, 30, 60)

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


# No recording is sampled faster (fps x hop_length beyond it is a damaged config, not audio).
MAX_SAMPLE_RATE = 384_000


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
        if self.sample_rate > MAX_SAMPLE_RATE:
            raise ConfigError(f"AudioConfig: sample rate fps x hop_length = {self.sample_rate} Hz, more than "
                              f"{MAX_SAMPLE_RATE} Hz (hop_length {self.hop_length!r})")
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


PRESETS: tuple[str, ...] = ("paper", "tiny")

# The paper's Table 1 ablations, a property of how a model was trained that inference must know
# (a "-BPS" model's RPS was trained on the seed beats only). One name each, compared by name.
Ablation = Literal["none", "no-bps", "no-rtc", "fixed-ref"]
NO_ABLATION: Ablation = "none"
NO_BPS: Ablation = "no-bps"
NO_RTC: Ablation = "no-rtc"
FIXED_REF: Ablation = "fixed-ref"
ABLATIONS: tuple[Ablation, ...] = (NO_ABLATION, NO_BPS, NO_RTC, FIXED_REF)
# The three training stages, in order.
STAGES: tuple[str, ...] = ("bps", "rps", "traj")
# "dance": the paper's losses plus motion statistics (L_ms, weight 10) in BPS and RPS, which
# keeps the generator off the mean pose (docs/findings/paper-recipe-mean-pose.md, "Why the paper's recipe ends at the
# mean pose"). "paper": exactly the paper's losses.
RECIPES: tuple[str, ...] = ("dance", "paper")


@dataclass(frozen=True)
class ModelConfig(_Config):
    """Sizes of every network; the defaults are the paper's (§ Implementation Details).

    Transformer widths are the concatenated feature widths, so they must divide by the head
    counts: Θ_B 32 + 4 + 16 = 52 (4 heads), Θ_R 32 + 6 + 16 + ε 10 = 64 (8 heads),
    D_Z = 48 (Φ_Z and Φ_U, 3 heads), Θ_T / Φ_T on D_P = 16 (4 and 1 heads).
    docs/design/models-losses.md ("Sizes", "Models") gives the reason for each choice.
    """

    # inputs (AudioConfig: 3 * n_mfcc and n_chroma) and the clip geometry the networks are built
    # for: ClipConfig's, defined there once (``clip_config()``)
    mfcc_channels: int = 60
    chroma_channels: int = 12
    clip_frames: int = ClipConfig.clip_frames
    seed_frames: int = ClipConfig.seed_frames
    max_beats: int = ClipConfig.max_beats
    seed_beats: int = ClipConfig.seed_beats
    max_frames: int = 512  # longest window any forward accepts (inference may exceed T)
    # feature encoders
    d_mfcc: int = 32  # D_M
    d_chroma_bps: int = 4  # D_C_B
    d_chroma_rps: int = 6  # D_C_R
    d_pose: int = 16  # D_P
    audio_kernel: int = 5
    audio_layers: int = 2
    pose_hidden: int = 16  # channels per bone node (bone-graph stage)
    part_hidden: int = 16  # channels per body part (part-graph stage)
    pose_layers: int = 2  # graph-conv layers per stage
    pose_temporal_kernel: int = 3  # over frames; BPS uses 1 (beat slots are irregular in time)
    # BPS transformer encoder Θ_B
    bps_heads: int = 4
    bps_blocks: int = 6
    # RPS generator: Θ_R, Φ_Z, Φ_U
    rps_noise_dim: int = 10  # ε_RE channels
    rps_heads: int = 8
    rps_blocks: int = 6
    d_z: int = 48  # D_Z
    z_heads: int = 3
    z_blocks: int = 8
    u_heads: int = 3
    u_blocks: int = 4
    # discriminator
    disc_hidden: int = 32  # H_D of the BiGRU
    disc_fc: int = 32
    # trajectory predictor Θ_T, Φ_T
    traj_width: int = 16  # = D_P: Θ_T outputs the latent pose features Q_T
    traj_enc_heads: int = 4
    traj_enc_blocks: int = 6
    traj_dec_heads: int = 1
    traj_dec_blocks: int = 8
    # shared
    ff_mult: int = 4
    dropout: float = 0.1
    # Standardise the MFCC and chroma inputs of BPS and RPS per channel with the training set's
    # mean and std (buffers in the model file). Not in the paper: its raw MFCCs (c0 about -200)
    # drown the unit bone vectors, and the networks learn to ignore their seed (docs/findings/window-repetition.md).
    feature_norm: bool = False
    # RPS's frame encoding counts song frames modulo this period (0: the window's own frames
    # 0..T-1, the paper's). Not in the paper: with window-local positions RPS dances a template
    # set by the frame's place in its window, the same in every window (docs/findings/window-repetition.md).
    position_period: int = 0
    # BPS, RPS and the discriminator take a genre (danceanyway.genres: this many, plus the slot of
    # "no genre"). 0: no genre input, the paper's. Not in the paper (docs/design/genres.md).
    genres: int = 0
    # With a genre input: the genre also scales and shifts RPS's stream before every transformer
    # block (FiLM; zero-initialised). False: only at the inputs of Θ_R and Φ_Z. Not in the paper.
    genre_film: bool = False

    def __post_init__(self) -> None:
        ints = [f.name for f in fields(self) if f.name not in ("dropout", "feature_norm", "position_period", "genres",
                                                                "genre_film")]
        for name in ints:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
                raise ConfigError(f"ModelConfig.{name} must be a positive int, got {value!r}")
        if not (isinstance(self.dropout, (int, float)) and 0.0 <= self.dropout < 1.0):
            raise ConfigError(f"ModelConfig.dropout must be in [0, 1), got {self.dropout!r}")
        if isinstance(self.position_period, bool) or not isinstance(self.position_period, int) \
                or self.position_period < 0:
            raise ConfigError(f"ModelConfig.position_period must be an integer >= 0, got {self.position_period!r}")
        if isinstance(self.genres, bool) or not isinstance(self.genres, int) or self.genres < 0:
            raise ConfigError(f"ModelConfig.genres must be an integer >= 0, got {self.genres!r}")
        for name in ("feature_norm", "genre_film"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"ModelConfig.{name} must be true or false, got {getattr(self, name)!r}")
        self.clip_config()  # the clip geometry, checked where it is defined
        if self.clip_frames > self.max_frames:
            raise ConfigError(f"ModelConfig: need clip_frames <= max_frames, got {self.clip_frames}, "
                              f"{self.max_frames}")
        for name in ("audio_kernel", "pose_temporal_kernel"):
            if getattr(self, name) % 2 == 0:
                raise ConfigError(f"ModelConfig.{name} must be odd ('same' padding), got {getattr(self, name)}")
        for width, heads in (("bps_width", "bps_heads"), ("rps_width", "rps_heads"),
                             ("d_z", "z_heads"), ("d_z", "u_heads"),
                             ("traj_width", "traj_enc_heads"), ("traj_width", "traj_dec_heads")):
            w, h = getattr(self, width), getattr(self, heads)
            if w % h:
                raise ConfigError(f"ModelConfig: {width} = {w} is not divisible by {heads} = {h}")

    def clip_config(self, **overrides: int) -> ClipConfig:
        """The :class:`ClipConfig` of these networks (T, T_S, |B|, |B_S|; ``overrides`` e.g. the stride)."""
        return ClipConfig(clip_frames=self.clip_frames, seed_frames=self.seed_frames,
                          max_beats=self.max_beats, seed_beats=self.seed_beats, **overrides)

    @property
    def bps_width(self) -> int:
        """Width of Θ_B: D_M + D_C_B + D_P."""
        return self.d_mfcc + self.d_chroma_bps + self.d_pose

    @property
    def rps_width(self) -> int:
        """Width of Θ_R: D_M + D_C_R + D_P + noise channels."""
        return self.d_mfcc + self.d_chroma_rps + self.d_pose + self.rps_noise_dim

    @classmethod
    def preset(cls, name: str) -> "ModelConfig":
        """``"paper"`` (the paper's sizes, the defaults) or ``"tiny"`` (for tests and demos)."""
        if name == "paper":
            return cls()
        if name == "tiny":
            return cls(
                d_mfcc=8, d_chroma_bps=2, d_chroma_rps=2, d_pose=6, pose_hidden=4, part_hidden=4,
                pose_layers=1, audio_layers=1, bps_heads=2, bps_blocks=1, rps_noise_dim=4,
                rps_heads=2, rps_blocks=1, d_z=8, z_heads=2, z_blocks=1, u_heads=2, u_blocks=1,
                disc_hidden=8, disc_fc=8, traj_width=8, traj_enc_heads=2, traj_enc_blocks=1,
                traj_dec_heads=1, traj_dec_blocks=2, ff_mult=2, dropout=0.0,
            )
        raise ConfigError(f"unknown model preset {name!r}; expected one of {list(PRESETS)}")
