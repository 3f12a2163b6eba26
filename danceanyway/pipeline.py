"""Music file -> dance, for songs of any length. Inference only.

Shape legend: n song frames at the model rate (10 fps), m = n * factor frames at the output
rate, W windows, T = 70 window frames, s = T_S = 20 seed frames, B = 20 beat slots,
k = 23 bones, j = 24 joints.

Long form. The networks see 7 s windows (T frames) whose first 2 s (s frames) are the seed.
Window ``w`` starts at frame ``w * (T - s)`` and is seeded with the last ``s`` frames of the
dance so far, so each window adds ``T - s`` = 50 new frames. The audio is padded with silence
up to the end of the last window and the dance is cropped back to the song. The first window's
seed (a seed-bank motion, a file or the idle pose) is the first 2 s of the dance.

Steps of :func:`generate`, each a function of its own: check inputs, load the model,
:func:`song_features` (audio, features, beats), the first seed, :func:`dance_windows` (per window
the model's ``window_step``: BPS gives the beat poses, RPS every pose), :func:`window_trajectory`
(all windows at once), then rigidify, floor and upsample into the :class:`Dance`.
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import numbers
import os
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Mapping

import numpy as np
import torch
from tqdm import tqdm

from . import __version__
from .config import NO_ABLATION, NO_BPS, STAGES, Ablation, AudioConfig, ClipConfig, ModelConfig
from .errors import AudioError, CheckpointError, ConfigError, DanceAnyWayError, MotionFormatError
from .checkpoint import load_checkpoint
from .models import DanceAnyWayModel
from .audio import clip_beats, extract_features, grid_beats, load_audio
from .motion import motion_bones, read_motion, write_motion
from .seeds import SeedMotion, load_seed
from .skeleton import bones_to_joints, bones_to_rotations, rigidify, rotation_between, slerp_directions
from .floor import TRAVEL_SOURCES, dancer_path
from .upsample import OUTPUT_FPS, lift_above_floor, output_motion, upsample_factor

ASSETS = Path(__file__).resolve().parent / "assets"
BUNDLED_CHECKPOINT = ASSETS / "demo.pt"
BUNDLED_SONG = ASSETS / "example.wav"
FALLBACK_BPM = 120.0
# New frames after a window boundary over which the window is bent onto the previous one:
# 0.5 s, about one beat at typical dance tempi, short enough to keep the new window's motion.
BLEND_FRAMES = 5


# --------------------------------------------------------------------------------------------
# The result


@dataclass
class Dance:
    """A generated dance.

    Attributes
    ----------
    joints : np.ndarray [shape=(m, 24, 3)] joint positions at ``fps``, metres, y-up.
    fps : int
        Output frame rate.
    bones : np.ndarray [shape=(n, 23, 3)] rigid unit bone directions at ``model_fps``.
    root : np.ndarray [shape=(n, 3)] pelvis positions at ``model_fps``.
    model_fps : int
    beat_times : np.ndarray [shape=(nb,)] music beats in seconds from the dance's start.
    rotations : np.ndarray [shape=(m, 24, 3)] local axis-angle rotations at ``fps``;
        ``forward_kinematics(rotations, joints[:, 0]) == joints``.
    metadata : dict
        JSON-able provenance: fps, model_fps, duration, checkpoint(+sha256), seed, seed_motion,
        package_version, music, start, end, beats ("detected" or "grid"), windows.
    timings : dict
        Seconds spent per stage (not saved; for benchmarks).
    """

    joints: np.ndarray
    fps: int
    bones: np.ndarray
    root: np.ndarray
    model_fps: int
    beat_times: np.ndarray
    rotations: np.ndarray
    metadata: dict[str, Any]
    timings: dict[str, float] = field(default_factory=dict, repr=False)

    @property
    def duration(self) -> float:
        """Seconds of dance."""
        return self.bones.shape[0] / self.model_fps

    def save(self, path: str | os.PathLike, *, overwrite: bool = False) -> Path:
        """Write the dance; the format follows the suffix (.npz, .bvh, .pkl, .mp4).

        Every writer goes through a temporary file and a rename, so ``path`` is never left
        half-written. Raises :class:`OutputExistsError` if it exists and ``overwrite`` is false.
        """
        return write_motion(path, self, overwrite=overwrite)


# --------------------------------------------------------------------------------------------
# The model


@dataclass
class LoadedModel:
    """A model file, loaded once and reusable across songs (``generate(..., model=loaded)``)."""

    model: Any  # DanceAnyWayModel, in eval mode on ``device``
    audio_config: AudioConfig
    clip_config: ClipConfig
    seed_bank: Mapping[str, Any] | None
    device: Any  # torch.device
    checkpoint: str | None = None
    checkpoint_sha256: str | None = None
    ablation: Ablation = NO_ABLATION  # NO_BPS: trained without BPS (the paper's -BPS row)


def resolve_device(device: Any = "auto") -> Any:
    """``"auto"`` -> CUDA if available else CPU; a request for absent CUDA is a ConfigError."""
    if isinstance(device, torch.device):
        name = str(device)
    elif isinstance(device, str):
        name = device.strip().lower()
    else:
        raise ConfigError(f"device={device!r}: expected 'auto', 'cpu' or 'cuda[:N]'")
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cpu":
        return torch.device("cpu")
    if name == "cuda" or (name.startswith("cuda:") and name[5:].isdigit()):
        if not torch.cuda.is_available():
            raise ConfigError(f"device={device!r}: CUDA is not available on this machine (use 'cpu' or 'auto')")
        index = int(name[5:]) if ":" in name else 0
        if index >= torch.cuda.device_count():
            raise ConfigError(f"device={device!r}: only {torch.cuda.device_count()} CUDA device(s) present")
        return torch.device(name)
    raise ConfigError(f"device={device!r}: expected 'auto', 'cpu' or 'cuda[:N]'")


def file_sha256(path: str | os.PathLike) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def load_model(checkpoint: str | os.PathLike | None = None, *, device: Any = "auto") -> LoadedModel:
    """Load a model file (``kind="model"``); ``None`` is the bundled ``assets/demo.pt``.

    Raises
    ------
    CheckpointError
        Naming the file if it is missing, unreadable, a training checkpoint, or its weights do
        not fit its config.
    """
    dev = resolve_device(device)
    if checkpoint is None:
        if not BUNDLED_CHECKPOINT.is_file():
            raise CheckpointError(
                f"{BUNDLED_CHECKPOINT}: the bundled model is missing from this installation; "
                f"pass --checkpoint with a model file"
            )
        checkpoint = BUNDLED_CHECKPOINT
    path = Path(checkpoint)
    payload = load_checkpoint(path, require=("model_config", "state_dict"))
    if payload.get("kind") != "model":
        raise CheckpointError(
            f"{path}: kind={payload.get('kind')!r}, expected a model file (kind='model'); "
            f"training checkpoints are exported to model files by `danceanyway train`"
        )
    try:
        audio_config = AudioConfig.from_dict(dict(payload.get("audio_config", {})))
        clip_config = ClipConfig.from_dict(dict(payload.get("clip_config", {})))
        model = DanceAnyWayModel.from_payload(payload)
    except DanceAnyWayError as exc:
        raise CheckpointError(f"{path}: {exc}") from None
    except (RuntimeError, KeyError, TypeError, ValueError) as exc:
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise CheckpointError(f"{path}: weights do not match the model config ({reason[:200]})") from None
    _check_trained(payload, path)
    model.to(dev).eval()
    bank = payload.get("seed_bank")
    return LoadedModel(model=model, audio_config=audio_config, clip_config=clip_config,
                       seed_bank=bank, device=dev, checkpoint=str(path),
                       checkpoint_sha256=file_sha256(path),
                       ablation=str(payload.get("ablation", "none")))


def _check_trained(payload: dict[str, Any], path: Path) -> None:
    """Refuse a model file whose networks were not all trained, or whose weights are not finite.

    ``RUN/model.pt`` is written after every stage, so after an interrupted run it may hold only
    BPS: its untrained RPS and trajectory would dance (badly, with metres of jitter) without a
    word. Finish the run with ``danceanyway train --resume``.
    """
    ablation = str(payload.get("ablation", NO_ABLATION))
    needed = [s for s in STAGES if not (s == "bps" and ablation == NO_BPS)]
    stages = payload.get("stages")
    missing = [s for s in needed if s not in (stages or [])] if stages is not None else []
    if missing:
        raise CheckpointError(f"{path}: stage(s) {', '.join(missing)} not trained (the file has "
                              f"{', '.join(stages) or 'none'}); finish it with `danceanyway train --resume`")
    for name, tensor in payload["state_dict"].items():
        if torch.is_tensor(tensor) and tensor.is_floating_point() and not torch.isfinite(tensor).all():
            raise CheckpointError(f"{path}: weights {name} contain NaN or infinite values")


def _as_loaded(model: Any, device: Any) -> LoadedModel:
    """Wrap a bare DanceAnyWayModel: clip geometry from its config, default audio, no seed bank."""
    if isinstance(model, LoadedModel):
        return model
    dev = resolve_device(device)
    cfg = getattr(model, "cfg", None)
    clip_config = cfg.clip_config() if isinstance(cfg, ModelConfig) else ClipConfig()
    model.to(dev).eval()
    return LoadedModel(model=model, audio_config=AudioConfig(), clip_config=clip_config,
                       seed_bank=None, device=dev)


# --------------------------------------------------------------------------------------------
# 1. Inputs


def check_inputs(music: Any, *, checkpoint: Any, seed_motion: Any, start: Any, end: Any,
                 fps: Any, seed: Any, device: Any, model: Any, travel: Any = "feet") -> None:
    """Validate every argument of :func:`generate` before any work; errors name the argument."""
    if not isinstance(music, (str, os.PathLike)):
        raise AudioError(f"music={music!r}: expected a path to an audio file")
    if not Path(music).is_file():
        raise AudioError(f"{music}: music file not found")
    check_options(checkpoint=checkpoint, seed_motion=seed_motion, start=start, end=end,
                  fps=fps, seed=seed, device=device, model=model, travel=travel)


def check_options(*, checkpoint: Any, seed_motion: Any, start: Any, end: Any, fps: Any,
                  seed: Any, device: Any, model: Any, travel: Any = "feet") -> None:
    """The checks of :func:`check_inputs` that do not depend on the music file."""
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
    if isinstance(fps, bool) or not isinstance(fps, numbers.Integral) or fps <= 0:
        raise ConfigError(f"fps={fps!r}: expected a positive integer frame rate (10, 30 or 60)")
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or not 0 <= seed < 2**63:
        raise ConfigError(f"seed={seed!r}: expected an integer in [0, 2**63)")
    resolve_device(device)


def _song_span(n_samples: int, sample_rate: int, *, start: float | None, end: float | None,
               music: Any) -> tuple[int, int]:
    duration = n_samples / sample_rate
    lo = 0.0 if start is None else float(start)
    hi = duration if end is None else float(end)
    if not (0.0 <= lo < hi <= duration + 1e-9):
        raise ConfigError(
            f"{music}: start={lo:g} s, end={hi:g} s do not select a part of the song; "
            f"expected 0 <= start < end <= {duration:.3f} s (the song's duration)"
        )
    return int(round(lo * sample_rate)), min(n_samples, int(round(hi * sample_rate)))


# --------------------------------------------------------------------------------------------
# Window helpers


def window_starts(n_frames: int, *, clip: ClipConfig) -> np.ndarray:
    """Start frame of every window covering ``n_frames`` (at least one window)."""
    step = clip.clip_frames - clip.seed_frames
    if n_frames <= clip.clip_frames:
        return np.zeros(1, dtype=np.int64)
    count = 1 + math.ceil((n_frames - clip.clip_frames) / step)
    return np.arange(count, dtype=np.int64) * step


def _fade(count: int) -> np.ndarray:
    """Weights from ~1 down to ~0 over ``count`` frames (raised cosine, never exactly 0 or 1)."""
    x = np.arange(1, count + 1) / (count + 1)
    return 0.5 * (1.0 + np.cos(np.pi * x))


def blend_onto_seed(new: np.ndarray, *, seed: np.ndarray, frames: int = BLEND_FRAMES) -> np.ndarray:
    """Bend the first new frames of a window so they continue the seed's motion.

    The network's first new frame need not follow the seed it was given (exactly so with
    untrained weights, approximately with trained ones). The frame the seed's own last step
    predicts (that step repeated, per bone) is taken as the target of the first new frame; the
    per-bone rotation from the network's frame to it is applied there in full and faded out
    over ``frames`` frames. The boundary step is thus the seed's last step, and any gap to the
    network's motion is spread over ``frames`` frames instead of one.

    Parameters
    ----------
    new : np.ndarray [shape=(t, 23, 3)] the window's new frames (after its seed).
    seed : np.ndarray [shape=(s, 23, 3)] the seed the window was given, s >= 1.

    Returns
    -------
    np.ndarray [shape=(t, 23, 3)]
    """

    out = np.array(new, dtype=np.float64)
    count = min(frames, out.shape[0])
    if count == 0:
        return out
    last = np.asarray(seed[-1], dtype=np.float64)
    if len(seed) >= 2:
        step = rotation_between(np.asarray(seed[-2], dtype=np.float64), last)
        expected = np.einsum("kij,kj->ki", step, last)
    else:
        expected = last
    rot = rotation_between(out[0], expected)  # (23, 3, 3)
    target = np.einsum("kij,tkj->tki", rot, out[:count])
    weights = np.concatenate([[1.0], _fade(count - 1)]) if count > 1 else np.ones(1)
    weights = np.broadcast_to(weights[:, None], (count, out.shape[1]))
    out[:count] = slerp_directions(out[:count], target, np.ascontiguousarray(weights))
    return out


def standing_height(bones: np.ndarray) -> np.ndarray:
    """Pelvis height that puts the lowest joint on the floor, per frame.

    ``bones`` [shape=(..., 23, 3)] -> [shape=(...)].
    """
    joints = bones_to_joints(bones, np.zeros(bones.shape[:-2] + (3,)))
    return -joints[..., 1].min(axis=-1)


def chain_trajectories(local: np.ndarray, *, starts: np.ndarray, clip: ClipConfig,
                       total: int) -> np.ndarray:
    """Join window-local root trajectories into one global trajectory.

    Window 0 is global as is (its seed starts at x = z = 0). Window ``w`` is shifted in x and z
    so its root at its last seed frame coincides with the dance so far at that frame (the
    frames are the same song frames); the height difference there is faded out over
    :data:`BLEND_FRAMES` frames, since heights are absolute and only the seed's guess differs.

    Parameters
    ----------
    local : np.ndarray [shape=(W, T, 3)] window-local roots.
    starts : np.ndarray [shape=(W,)] window start frames.
    total : int
        Frames covered, ``starts[-1] + T``.

    Returns
    -------
    np.ndarray [shape=(total, 3)]
    """
    T, s = clip.clip_frames, clip.seed_frames
    out = np.zeros((total, 3))
    out[:T] = local[0]
    fade = np.zeros(T - s)
    count = min(BLEND_FRAMES, T - s)
    fade[:count] = _fade(count)
    for w in range(1, len(starts)):
        a = int(starts[w])
        anchor = out[a + s - 1]
        offset = anchor - local[w, s - 1]
        shifted = local[w, s:] + np.array([offset[0], 0.0, offset[2]])
        shifted[:, 1] += offset[1] * fade
        out[a + s:a + T] = shifted
    return out


# --------------------------------------------------------------------------------------------
# Generation


def dance_from_source(source: str | os.PathLike, *, fps: int = 30) -> Dance:
    """Any motion source (:func:`danceanyway.motion.read_motion`) as a :class:`Dance` at ``fps``, for export.

    The motion is resampled from its own rate (``floor(n * fps / rate)`` frames), made rigid
    on the SMPL rest skeleton and given its rotations, so every export format reproduces the
    same joints. ``bones``/``root`` are kept at ``fps`` (``model_fps = fps``). A
    Dance-with-Melody folder brings its song (``metadata["music"]``, ``"start"``), so the mp4
    plays it.
    """
    if not isinstance(fps, int) or isinstance(fps, bool) or fps not in OUTPUT_FPS:
        raise ConfigError(f"fps={fps!r}: expected one of {', '.join(map(str, OUTPUT_FPS))}")
    motion = read_motion(source)
    bones, root = motion_bones(motion, fps=fps)
    bones = rigidify(bones)
    joints = bones_to_joints(bones, root)
    metadata: dict[str, Any] = {
        "fps": fps, "model_fps": fps, "duration": bones.shape[0] / fps, "checkpoint_sha256": None,
        "seed": None, "package_version": __version__, "source": str(source),
        "source_fps": motion.fps, "frames": int(bones.shape[0]),
        "music": None if motion.music is None else str(motion.music),
        "start": motion.music_start if motion.music is not None else None,
    }
    return Dance(joints=joints, fps=fps, bones=bones, root=root, model_fps=fps,
                 beat_times=np.zeros(0), rotations=bones_to_rotations(bones), metadata=metadata)


def generate(music: str | os.PathLike, *, checkpoint: str | os.PathLike | None = None,
             seed_motion: str | os.PathLike | None = None, start: float | None = None,
             end: float | None = None, fps: int = 30, seed: int = 0, device: Any = "auto",
             model: Any = None, travel: str = "feet", progress: bool = False) -> Dance:
    """Generate a beat-aligned dance for a music file of any length.

    Parameters
    ----------
    music : path
        Audio file (wav, flac, ogg, mp3; any rate, mono or stereo).
    checkpoint : path, optional
        Model file (``kind="model"``); default the bundled ``assets/demo.pt``.
    seed_motion : None, "idle" or path
        The first 2 s of the dance: ``None`` draws from the model file's seed bank (the idle
        pose if it has none), ``"idle"`` a neutral standing pose, or an AIST++ motion ``.pkl``,
        a danceanyway ``.npz`` or a ``.bvh`` file.
    start, end : float, optional
        Seconds: dance to ``[start, end)`` of the song only (``0 <= start < end <= duration``).
    fps : int
        Output frame rate, a multiple of the model's 10 fps (10, 30, 60).
    seed : int
        Seeds the noise and the seed-bank draw; the same seed gives the same dance.
    device : "auto", "cpu", "cuda[:N]" or torch.device
    model : LoadedModel or DanceAnyWayModel, optional
        An already loaded model (reused across songs); exclusive with ``checkpoint``.
    travel : {"feet", "predictor"}
        Where the pelvis' travel over the floor comes from: the stance foot (default; the
        dancer moves as its steps carry it) or the paper's trajectory predictor alone.
    progress : bool
        Show a progress bar over windows.

    Returns
    -------
    Dance

    Raises
    ------
    AudioError, CheckpointError, MotionFormatError, ConfigError
        Each naming the argument or file and the value received.
    """
    clock = StageClock()
    check_inputs(music, checkpoint=checkpoint, seed_motion=seed_motion, start=start, end=end,
                 fps=fps, seed=seed, device=device, model=model, travel=travel)
    with clock("load"):
        loaded = _as_loaded(model, device) if model is not None else load_model(checkpoint, device=device)
        factor = upsample_factor(model_fps=loaded.audio_config.fps, fps=int(fps))
    song = song_features(music, loaded, start=start, end=end, clock=clock)
    with clock("windows"), one_cpu_thread(loaded.device):
        seed_src = _first_seed(seed_motion, loaded, seed=int(seed))
        bones = dance_windows(loaded, song, seed_src, seed=int(seed), progress=progress, clock=clock)
    with clock("trajectory"), one_cpu_thread(loaded.device):
        root = window_trajectory(loaded, bones, song.starts, seed_root=seed_src.root, total=song.total)
    with clock("upsample"):
        bones = rigidify(bones[:song.n])
        root = lift_above_floor(bones, dancer_path(bones, root[:song.n], travel=travel))
        joints, rotations = output_motion(bones, root, factor=factor)
    metadata = _dance_metadata(loaded, song, fps=int(fps), seed=int(seed), seed_src=seed_src,
                               frames=int(joints.shape[0]))
    metadata["travel"] = travel
    return Dance(joints=joints.astype(np.float32), fps=int(fps), bones=bones.astype(np.float32),
                 root=root.astype(np.float32), model_fps=int(loaded.audio_config.fps),
                 beat_times=song.beats.astype(np.float64) / loaded.audio_config.fps,
                 rotations=rotations.astype(np.float32), metadata=metadata, timings=clock.timings)


@contextlib.contextmanager
def one_cpu_thread(device: Any) -> Iterator[None]:
    """Run torch on one CPU thread for the block (the previous count is restored).

    Batch-1 calls on 70-frame windows are too small for intra-op threads to pay off: on a busy
    2-core machine 2 threads made BPS 60x slower than 1 (oversubscription). On CUDA: no change.
    """
    if torch.device(device).type != "cpu":
        yield
        return
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


class StageClock:
    """Seconds per named stage, summed over repeats: ``with clock("rps"): ...``.

    ``Dance.timings`` for the benchmarks. A stage timed inside another is subtracted from the
    outer one, so the stages add up to the whole.
    """

    def __init__(self) -> None:
        self.timings: dict[str, float] = {}
        self._inner: list[float] = []

    @contextlib.contextmanager
    def __call__(self, name: str) -> Iterator[None]:
        start = time.perf_counter()
        self._inner.append(0.0)
        try:
            yield
        finally:
            spent = time.perf_counter() - start
            inner = self._inner.pop()
            self.timings[name] = self.timings.get(name, 0.0) + spent - inner
            if self._inner:
                self._inner[-1] += spent


@dataclass
class SongFeatures:
    """The selected span of a song, padded with silence to whole windows, and its beats.

    ``i0`` is the excerpt's first sample and ``first`` its first model frame in the whole song;
    ``n`` model frames of song, ``total`` frames covered by the windows starting at ``starts``;
    ``beats`` are model frames inside the song (a tempo grid if none were detected).
    """

    music: str | os.PathLike
    i0: int
    first: int
    n: int
    starts: np.ndarray
    total: int
    feats: Any
    beats: np.ndarray
    beat_source: str


def song_features(music: str | os.PathLike, loaded: LoadedModel, *, start: float | None,
                  end: float | None, clock: StageClock) -> SongFeatures:
    """Load the audio, cut ``[start, end)``, pad to whole windows, extract features and beats."""
    acfg, ccfg = loaded.audio_config, loaded.clip_config
    with clock("audio"):
        y = load_audio(music, sample_rate=acfg.sample_rate)
    with clock("features"):
        i0, i1 = _song_span(len(y), acfg.sample_rate, start=start, end=end, music=music)
        y = y[i0:i1]
        n = len(y) // acfg.hop_length
        if n < 1:
            raise AudioError(f"{music}: the selected audio lasts {len(y) / acfg.sample_rate:.3f} s, shorter "
                             f"than one motion frame ({1 / acfg.fps:.3f} s)")
        starts = window_starts(n, clip=ccfg)
        total = int(starts[-1]) + ccfg.clip_frames
        padded = np.zeros(total * acfg.hop_length, dtype=np.float32)
        padded[: n * acfg.hop_length] = y[: n * acfg.hop_length]
        feats = extract_features(padded, config=acfg)
        if feats.n_frames != total:
            raise AudioError(f"{music}: features have {feats.n_frames} frames, expected {total}")
    beats, beat_source = _song_beats(feats, n, fps=acfg.fps, music=music)
    return SongFeatures(music=music, i0=i0, first=int(round(i0 / acfg.hop_length)), n=n, starts=starts,
                        total=total, feats=feats, beats=beats, beat_source=beat_source)


def _song_beats(feats: Any, n: int, *, fps: int, music: Any) -> tuple[np.ndarray, str]:
    """Beats of the song (not of the padding); beatless audio dances on a tempo grid."""
    beats = np.asarray(feats.beats, dtype=np.int64)
    beats = beats[beats < n]
    if len(beats) >= 2:
        return beats, "detected"
    warnings.warn(f"{music}: no beats detected (silent or beatless audio); dancing on a "
                  f"{FALLBACK_BPM:g} BPM grid", UserWarning, stacklevel=3)
    return np.asarray(grid_beats(n, fps=fps, bpm=FALLBACK_BPM), dtype=np.int64), "grid"


def _first_seed(seed_motion: Any, loaded: LoadedModel, *, seed: int) -> SeedMotion:
    seed_src = load_seed(seed_motion, seed_frames=loaded.clip_config.seed_frames,
                         model_fps=loaded.audio_config.fps, seed_bank=loaded.seed_bank, seed=seed)
    if seed_motion is None and loaded.seed_bank is None:
        warnings.warn("the model has no seed bank; starting from the idle pose", UserWarning, stacklevel=3)
    return seed_src


def dance_windows(loaded: LoadedModel, song: SongFeatures, seed_src: SeedMotion, *, seed: int,
                  progress: bool, clock: StageClock) -> np.ndarray:
    """Every window's poses, each seeded with the last 2 s of the dance so far.

    Returns
    -------
    np.ndarray [shape=(total, 23, 3)] unit bone directions (window 0's seed first).
    """
    ccfg, dev = loaded.clip_config, loaded.device
    T, S = ccfg.clip_frames, ccfg.seed_frames
    noise = song_noise(seed, first=song.first, frames=song.total, dim=loaded.model.cfg.rps_noise_dim)
    phase = seed_phase(seed, period=loaded.model.cfg.position_period)
    mfcc = torch.as_tensor(np.asarray(song.feats.mfcc, dtype=np.float32), device=dev)
    chroma = torch.as_tensor(np.asarray(song.feats.chroma, dtype=np.float32), device=dev)
    bones = np.zeros((song.total, 23, 3), dtype=np.float64)
    bones[:S] = seed_src.bones
    starts = tqdm(song.starts, desc=Path(song.music).name, unit="window", leave=False, disable=not progress)
    with torch.inference_mode():
        for a in (int(x) for x in starts):
            seed_bones = bones[a:a + S]
            slots = clip_beats(song.beats, start=a, clip=ccfg)
            frames = np.asarray(slots["beat_frames"], dtype=np.int64)
            seed_mask = np.asarray(slots["seed_beat_mask"], dtype=bool)
            seed_beats = np.zeros((len(frames), 23, 3))
            seed_beats[seed_mask] = seed_bones[frames[seed_mask]]
            tensors = {k: torch.as_tensor(v, device=dev)[None] for k, v in (
                ("beat_frames", frames), ("beat_mask", np.asarray(slots["beat_mask"], dtype=bool)),
                ("seed_beat_mask", seed_mask))}
            with clock("networks"):
                out, _ = loaded.model.window_step(
                    mfcc=mfcc[a:a + T][None], chroma=chroma[a:a + T][None], **tensors,
                    seed_bones=torch.as_tensor(seed_bones, dtype=torch.float32, device=dev)[None],
                    seed_beat_bones=torch.as_tensor(seed_beats, dtype=torch.float32, device=dev)[None],
                    ablation=loaded.ablation,
                    noise=torch.as_tensor(noise[a:a + T], dtype=torch.float32, device=dev)[None],
                    frame_offset=torch.tensor([song.first + a + phase], device=dev))
            bones[a + S:a + T] = blend_onto_seed(out[0].double().cpu().numpy()[S:], seed=seed_bones)
    return bones / np.maximum(np.linalg.norm(bones, axis=-1, keepdims=True), 1e-12)


#: Frames of song noise drawn per block of :func:`song_noise`.
NOISE_BLOCK = 100


def song_noise(seed: int, *, first: int, frames: int, dim: int) -> np.ndarray:
    """RPS's noise for song frames ``first .. first + frames``: a fixed field over the song's time.

    Frame ``t`` of the song always gets the same standard-normal vector for a given ``seed``,
    whatever the window it falls in and wherever the excerpt starts (``--start``): the seed
    picks a take of the whole song, and a window's noise is set by the music's time, not by
    the window's place. Drawn in blocks of :data:`NOISE_BLOCK` frames, each from its own
    ``numpy`` generator seeded with ``(seed, block)``.

    Returns
    -------
    np.ndarray [shape=(frames, dim)] float32
    """
    lo, hi = first // NOISE_BLOCK, (first + frames - 1) // NOISE_BLOCK
    blocks = [np.random.default_rng([seed, block]).standard_normal((NOISE_BLOCK, dim), dtype=np.float32)
              for block in range(lo, hi + 1)]
    field = np.concatenate(blocks)
    offset = first - lo * NOISE_BLOCK
    return field[offset:offset + frames]


#: Key of the seed's song-position phase in :func:`seed_phase` (the noise blocks use 0, 1, ...).
PHASE_KEY = 2**40


def seed_phase(seed: int, *, period: int) -> int:
    """Where a take starts on RPS's song-position clock (``ModelConfig.position_period``).

    A model trained with song positions saw every clip at a uniformly random place on a clock of
    ``period`` frames, so it treats the clock's phase as a free choice, like its noise. The seed
    picks that phase: each seed is its own take of the song, and within a take the clock follows
    the song's time. 0 for a model with window positions (``period`` 0, the paper's).
    """
    if period <= 0:
        return 0
    return int(np.random.default_rng([seed, PHASE_KEY]).integers(period))


def window_trajectory(loaded: LoadedModel, bones: np.ndarray, starts: np.ndarray, *,
                      seed_root: np.ndarray, total: int) -> np.ndarray:
    """The predictor's pelvis path: every window's trajectory in one batch, chained into one path.

    Windows after the first get a standing seed root (their true root is only known once the
    previous window is chained); window 0 starts from the seed motion's root.
    (:func:`~danceanyway.floor.dancer_path` then gives it its travel and keeps it on the floor.)

    Returns
    -------
    np.ndarray [shape=(total, 3)]
    """
    T, S = loaded.clip_config.clip_frames, loaded.clip_config.seed_frames
    win_bones = np.stack([bones[int(a):int(a) + T] for a in starts])
    seed_roots = np.zeros((len(starts), S, 3))
    seed_roots[:, :, 1] = standing_height(win_bones[:, :S])
    seed_roots[0] = seed_root
    with torch.inference_mode():
        local = loaded.model.traj.generate(
            bones=torch.as_tensor(win_bones, dtype=torch.float32, device=loaded.device),
            seed_root=torch.as_tensor(seed_roots, dtype=torch.float32, device=loaded.device),
        ).double().cpu().numpy()
    local[:, :S] = seed_roots
    return chain_trajectories(local, starts=starts, clip=loaded.clip_config, total=total)


def _dance_metadata(loaded: LoadedModel, song: SongFeatures, *, fps: int, seed: int,
                    seed_src: SeedMotion, frames: int) -> dict[str, Any]:
    acfg = loaded.audio_config
    return {
        "fps": fps, "model_fps": int(acfg.fps), "duration": song.n / acfg.fps,
        "frames": frames, "model_frames": int(song.n),
        "checkpoint": loaded.checkpoint, "checkpoint_sha256": loaded.checkpoint_sha256,
        "seed": seed, "seed_motion": seed_src.source, "package_version": __version__,
        "music": str(Path(song.music).resolve()), "start": song.i0 / acfg.sample_rate,
        "end": (song.i0 + song.n * acfg.hop_length) / acfg.sample_rate, "beats": song.beat_source,
        "tempo": float(getattr(song.feats, "tempo", 0.0) or 0.0), "windows": int(len(song.starts)),
        "ablation": loaded.ablation,
    }
