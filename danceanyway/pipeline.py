"""Music file -> dance, for songs of any length: the steps of a :class:`~danceanyway.dancer.Dancer`'s
dance. Inference only.

Shape legend: n song frames at the model rate (10 fps), m = n * factor frames at the output
rate, W windows, T = 70 window frames, s = T_S = 20 seed frames, B = 20 beat slots,
k = 23 bones, j = 24 joints.

Long form. The networks see 7 s windows (T frames) whose first 2 s (s frames) are the seed;
window ``w`` is seeded with the last ``s`` frames of the dance so far
(:mod:`danceanyway.windows`). The audio is padded with silence up to the end of the last window
and the dance is cropped back to the song. The first window's seed (a seed-bank motion, a file
or the idle pose) is the first 2 s of the dance.

The steps of a dance (:class:`danceanyway.Dancer` checks every argument and loads the
model and the first seed before them):

1. :func:`song_features` (audio, features, beats);
2. :func:`window_poses` (per window the model's ``window_step``: BPS gives the beat poses, RPS
   every pose);
3. :func:`window_trajectory` (the windows in :func:`trajectory_batches`, chained);
4. :func:`finish_motion`: the wrist limit, rigidify, the turns and travel over the floor,
   lift, upsample and ground, into the :class:`~danceanyway.dance.Dance`.

:func:`dance_song` runs them over the whole song; :func:`stream_song` runs 1 and 2 as they
go and 3 and 4 after each trajectory batch, yielding the frames no later window can change
(docs/design/pipeline.md#streaming).
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Iterable, Iterator

import numpy as np
import torch
from tqdm import tqdm

from .version import __version__
from .audio import clip_beats, grid_beats
from .clock import StageClock
from .dance import Dance
from .devices import one_cpu_thread
from .errors import AudioError, ConfigError
from .floor import dancer_motion, take_turns
from .genres import AUTO_NAME, genre_index
from .io import file_sha256
from .model_file import LoadedModel
from .seeds import SeedMotion
from .skeleton import rigidify
from .song import FeaturesAhead, SongAudio, song_audio
from .upsample import lift_above_floor, output_motion, upsample_factor
from .windows import (TURN_KEY, blend_onto_seed, chain_trajectories, limit_pose_speed, seed_phase, song_noise,
                      standing_height, take_key)

__all__ = ["dance_song", "join_pieces", "stream_song"]

FALLBACK_BPM = 120.0


def dance_song(music: str | os.PathLike, loaded: LoadedModel, seed_src: SeedMotion, *,
               start: float | None, end: float | None, fps: int, seed: int, travel: str,
               key: int | None, genre: str | None = None, progress: bool = False,
               clock: StageClock | None = None, ahead: FeaturesAhead | None = None) -> Dance:
    """The steps of :func:`generate` after its door, for inputs already checked.

    A command with many songs checks its options, loads the model and the first seed once, and
    calls this for each song. ``key`` is the song's :func:`song_key`, as :func:`generate` passes:
    the take's noise and clock phase are drawn from the seed and the song. ``None`` draws them
    from the seed alone (the protocol's take, whose seeds differ per sequence already); it is
    not ``generate``'s dance of the song. ``ahead`` may hold the song's features, made beside
    the model's loading (:class:`~danceanyway.song.FeaturesAhead`).
    """
    clock = StageClock() if clock is None else clock
    loaded = loaded.networks_for(genre)
    song = song_features(music, loaded, start=start, end=end, clock=clock, ahead=ahead)
    with clock("windows"):
        bones = dance_windows(loaded, song, seed_src, seed=seed, genre=genre, progress=progress, clock=clock,
                              key=key)
    with clock("trajectory"):
        root = window_trajectory(loaded, bones, song.starts, seed_root=seed_src.root, total=song.total)
    turns = take_turns_of(loaded, seed=seed, key=key, frames=song.n)
    motion = finish_motion(loaded, bones[:song.n], root[:song.n], turns=turns, fps=fps, travel=travel, clock=clock)
    metadata = song_metadata(loaded, song, fps=fps, seed=seed, seed_src=seed_src, travel=travel, genre=genre)
    dance = motion_dance(loaded, song, motion, fps=fps, metadata=metadata, span=(0, song.n), clock=clock)
    with clock("genre"):
        dance.metadata["genre_seen"] = genre_seen(dance.joints, fps=fps)
    return dance


#: Model frames after a frame that :func:`finish_motion` may look at: the wrist limit (12
#: rounds of a 1-frame Gaussian, 60), the travel's smoothing (45), the upsampling (1) and the
#: grounding (44), added up. Measured on songs and genres: at most 60.
STREAM_MARGIN = 150


def stream_song(music: str | os.PathLike, loaded: LoadedModel, seed_src: SeedMotion, *,
                start: float | None, end: float | None, fps: int, seed: int, travel: str,
                key: int | None, genre: str | None = None, progress: bool = False) -> Iterator[Dance]:
    """:func:`dance_song` piece by piece, as its windows are made: after each batch of the
    trajectory predictor (:func:`trajectory_batches`) the frames no later window can change
    (all but the last :data:`STREAM_MARGIN`) are finished and yielded as a :class:`Dance` of
    their span; the last piece ends the song. :func:`join_pieces` of the pieces is the dance
    :func:`dance_song` returns, bit for bit.

    A piece's ``metadata`` has the song's keys, with ``start``/``end`` (seconds in the song),
    ``duration`` and ``frames`` of its own span and ``piece`` (its index and its first model
    frame); ``beat_times`` are from the piece's start. Only the joined dance has ``genre_seen``.
    """
    clock = StageClock()
    loaded = loaded.networks_for(genre)
    song = song_features(music, loaded, start=start, end=end, clock=clock)
    T = loaded.clip_config.clip_frames
    turns = take_turns_of(loaded, seed=seed, key=key, frames=song.n)
    metadata = song_metadata(loaded, song, fps=fps, seed=seed, seed_src=seed_src, travel=travel, genre=genre)
    batch_ends = {batch[-1]: batch for batch in trajectory_batches(len(song.starts))}
    local = np.zeros((len(song.starts), T, 3))
    done = pieces = 0
    for w, bones in window_poses(loaded, song, seed_src, seed=seed, key=key, progress=progress, clock=clock,
                                 genre=genre):
        if w not in batch_ends:
            continue
        batch = batch_ends[w]
        local[batch.start:w + 1] = local_trajectories(loaded, unit_bones(bones), song.starts[batch],
                                                      seed_root=seed_src.root if batch.start == 0 else None)
        made = min(int(song.starts[w]) + T, song.n)
        ready = song.n if w == len(song.starts) - 1 else made - STREAM_MARGIN
        if ready <= done:
            continue
        root = chain_trajectories(local[:w + 1], starts=song.starts[:w + 1], clip=loaded.clip_config,
                                  total=int(song.starts[w]) + T)
        motion = finish_motion(loaded, unit_bones(bones[:made]), root[:made], turns=turns, fps=fps, travel=travel,
                               clock=clock)
        yield motion_dance(loaded, song, motion, fps=fps, metadata=metadata, span=(done, ready), clock=clock,
                           piece=pieces)
        done, pieces = ready, pieces + 1


def join_pieces(pieces: Iterable[Dance]) -> Dance:
    """The pieces of :func:`stream_song`, in order, as one dance (with its ``genre_seen``)."""
    pieces = list(pieces)
    if not pieces:
        raise ConfigError("join_pieces: no pieces")
    first, last = pieces[0], pieces[-1]
    fps, model_fps = first.fps, first.model_fps
    metadata = {k: v for k, v in first.metadata.items() if k != "piece"}
    frames = sum(p.bones.shape[0] for p in pieces)
    joints = np.concatenate([p.joints for p in pieces])
    metadata.update(duration=frames / model_fps, frames=int(joints.shape[0]), model_frames=frames,
                    end=last.metadata["end"])
    metadata["genre_seen"] = genre_seen(joints, fps=fps)
    return Dance(joints=joints, fps=fps, bones=np.concatenate([p.bones for p in pieces]),
                 root=np.concatenate([p.root for p in pieces]), model_fps=model_fps,
                 beat_times=np.concatenate([(np.round(p.beat_times * model_fps) + p.metadata["piece"]["first"])
                                            / model_fps for p in pieces]),
                 rotations=np.concatenate([p.rotations for p in pieces]), metadata=metadata)


def motion_dance(loaded: LoadedModel, song: SongFeatures, motion: tuple[np.ndarray, ...], *, fps: int,
                 metadata: dict[str, Any], span: tuple[int, int], clock: StageClock,
                 piece: int | None = None) -> Dance:
    """The :class:`Dance` of the model frames ``span`` of a finished motion (:func:`finish_motion`),
    the stream's ``piece`` (its index) if given."""
    bones, root, joints, rotations = motion
    a, b = span
    acfg = loaded.audio_config
    factor = upsample_factor(model_fps=int(acfg.fps), fps=fps)
    beats = song.beats[(song.beats >= a) & (song.beats < b)]
    metadata = dict(metadata, duration=(b - a) / acfg.fps, frames=(b - a) * factor, model_frames=b - a,
                    start=(song.i0 + a * acfg.hop_length) / acfg.sample_rate,
                    end=(song.i0 + b * acfg.hop_length) / acfg.sample_rate)
    if piece is not None:
        metadata["piece"] = {"index": piece, "first": a, "start": a / acfg.fps}
    return Dance(joints=joints[a * factor:b * factor].astype(np.float32), fps=fps,
                 bones=bones[a:b].astype(np.float32), root=root[a:b].astype(np.float32),
                 model_fps=int(acfg.fps), beat_times=(beats - a).astype(np.float64) / acfg.fps,
                 rotations=rotations[a * factor:b * factor].astype(np.float32), metadata=metadata,
                 timings=clock.timings)


def take_turns_of(loaded: LoadedModel, *, seed: int, key: int | None, frames: int) -> np.ndarray:
    """The take's turning rate over the song's ``frames`` model frames (the seed danced as it is)."""
    turns = take_turns([*take_key(seed, key), TURN_KEY], frames=frames, fps=loaded.audio_config.fps)
    turns[:loaded.clip_config.seed_frames] = 0.0
    return turns


def finish_motion(loaded: LoadedModel, bones: np.ndarray, root: np.ndarray, *, turns: np.ndarray, fps: int,
                  travel: str, clock: StageClock) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The networks' first ``n`` frames (``bones`` (n, 23, 3), the chained ``root`` (n, 3)) made
    a dancer's, with the song's :func:`take_turns_of`: wrists no faster than the dancers', rigid, turned and travelling over the floor,
    lifted onto it, upsampled to ``fps`` and grounded. Frame ``t`` depends on frames up to
    :data:`STREAM_MARGIN` after it and none beyond, so a prefix of the song finishes its early
    frames exactly as the whole song does (what :func:`stream_song` relies on).

    Returns the model-rate ``bones`` and ``root`` and the output-rate ``joints`` and
    ``rotations``.
    """
    model_fps = int(loaded.audio_config.fps)
    with clock("upsample"):
        bones = rigidify(limit_pose_speed(bones, fps=model_fps), through_rotations=True)
        bones, root = dancer_motion(bones, root, travel=travel, fps=model_fps, turns=turns[:len(bones)])
        root = lift_above_floor(bones, root)
        joints, rotations = output_motion(bones, root, factor=upsample_factor(model_fps=model_fps, fps=fps),
                                          model_fps=model_fps)
    return bones, root, joints, rotations


#: Seconds of the dance that ``genre_seen`` classifies (from its start; ~0.1 s of work).
GENRE_SEEN_SECONDS = 30.0


def genre_seen(joints: np.ndarray, *, fps: int) -> str:
    """The genre the package's classifier (``metrics.genre``) sees in the dance's first
    :data:`GENRE_SEEN_SECONDS`: what "auto" danced, and a check on a genre asked for."""
    from .metrics.genre import bundled_classifier
    from .motion import resample_joints
    from .skeleton import SMPL_FPS

    window = np.asarray(joints[: int(GENRE_SEEN_SECONDS * fps)], dtype=np.float64)
    if fps != SMPL_FPS:
        window = resample_joints(window, src_fps=fps, dst_fps=SMPL_FPS)
    return bundled_classifier().predict(window, fps=SMPL_FPS)


@dataclass
class SongFeatures(SongAudio):
    """A :class:`~danceanyway.song.SongAudio` of ``music`` with its beats: model frames inside
    the song (a tempo grid if none were detected, ``beat_source`` "grid")."""

    music: str | os.PathLike
    beats: np.ndarray
    beat_source: str


def song_features(music: str | os.PathLike, loaded: LoadedModel, *, start: float | None,
                  end: float | None, clock: StageClock, ahead: FeaturesAhead | None = None) -> SongFeatures:
    """Load the audio, cut ``[start, end)``, pad to whole windows, extract features and beats
    (:func:`~danceanyway.song.song_audio`), or take them from ``ahead`` where it made them."""
    acfg, ccfg = loaded.audio_config, loaded.clip_config
    part = None
    if ahead is not None:
        with clock("features"):  # waiting for them
            part = ahead.get(music, audio=acfg, clip=ccfg)
    if part is None:
        part = song_audio(music, audio=acfg, clip=ccfg, start=start, end=end, clock=clock)
    beats, beat_source = _song_beats(part.feats, part.n, fps=acfg.fps, music=music)
    return SongFeatures(**{f.name: getattr(part, f.name) for f in fields(part)}, music=music, beats=beats,
                        beat_source=beat_source)


def _song_beats(feats: Any, n: int, *, fps: int, music: Any) -> tuple[np.ndarray, str]:
    """Beats of the song (not of the padding); beatless audio dances on a tempo grid."""
    beats = np.asarray(feats.beats, dtype=np.int64)
    beats = beats[beats < n]
    if len(beats) >= 2:
        return beats, "detected"
    warnings.warn(f"{music}: no beats detected (silent or beatless audio); dancing on a "
                  f"{FALLBACK_BPM:g} BPM grid", UserWarning, stacklevel=3)
    return np.asarray(grid_beats(n, fps=fps, bpm=FALLBACK_BPM), dtype=np.int64), "grid"


def song_key(music: str | os.PathLike) -> int:
    """A song's part in a take's draws (the seed bank's window, the noise, the clock phase): its
    file's sha256 as a number (the same file always dances the same way with one seed; another
    song draws anew). A file that cannot be read is an :class:`AudioError` naming it."""
    try:
        return int(file_sha256(music)[:15], 16)
    except OSError as exc:
        raise AudioError(f"{music}: cannot read the music file ({exc.strerror or exc})") from None


def dance_windows(loaded: LoadedModel, song: SongFeatures, seed_src: SeedMotion, *, seed: int,
                  key: int | None, progress: bool, clock: StageClock, genre: str | None = None) -> np.ndarray:
    """Every window's poses (:func:`window_poses` to its end).

    Returns
    -------
    np.ndarray [shape=(total, 23, 3)] unit bone directions (window 0's seed first).
    """
    bones = np.zeros(0)
    for _, bones in window_poses(loaded, song, seed_src, seed=seed, key=key, progress=progress, clock=clock,
                                 genre=genre):
        pass
    return unit_bones(bones)


def unit_bones(bones: np.ndarray) -> np.ndarray:
    """Bone directions of unit length (each frame on its own)."""
    return bones / np.maximum(np.linalg.norm(bones, axis=-1, keepdims=True), 1e-12)


def window_poses(loaded: LoadedModel, song: SongFeatures, seed_src: SeedMotion, *, seed: int,
                 key: int | None, progress: bool, clock: StageClock,
                 genre: str | None = None) -> Iterator[tuple[int, np.ndarray]]:
    """The windows' poses one window at a time, each seeded with the last 2 s of the dance so
    far; the noise and the clock phase are the take of ``seed`` and the song's ``key``
    (:func:`song_key`). Yields ``(w, bones)`` once window ``w`` is made: ``bones``
    [shape=(total, 23, 3)] (one array, filled as it goes; :func:`unit_bones` makes its frames
    unit directions) holds every frame up to the end of window ``w``, final.
    """
    ccfg, dev = loaded.clip_config, loaded.device
    T, S = ccfg.clip_frames, ccfg.seed_frames
    noise = song_noise(seed, first=song.first, frames=song.total, dim=loaded.model.cfg.rps_noise_dim, song_key=key)
    phase = seed_phase(seed, period=loaded.model.cfg.position_period, song_key=key)
    mfcc = torch.as_tensor(np.asarray(song.feats.mfcc, dtype=np.float32), device=dev)
    chroma = torch.as_tensor(np.asarray(song.feats.chroma, dtype=np.float32), device=dev)
    genres = None if loaded.model.cfg.genres == 0 else torch.tensor([genre_index(genre)], device=dev)
    bones = np.zeros((song.total, 23, 3), dtype=np.float64)
    bones[:S] = seed_src.bones
    starts = tqdm(song.starts, desc=Path(song.music).name, unit="window", leave=False, disable=not progress)
    for w, a in enumerate(int(x) for x in starts):
        with torch.inference_mode(), one_cpu_thread(dev):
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
                    frame_offset=torch.tensor([song.first + a + phase], device=dev), genre=genres)
            bones[a + S:a + T] = blend_onto_seed(out[0].double().cpu().numpy()[S:], seed=seed_bones)
        yield w, bones


#: Windows of the first batch of the trajectory predictor, then of every later batch. The
#: predictor's numbers depend (in float32's last bits) on how many windows share a batch, so
#: :func:`dance_song` and :func:`stream_song` batch them alike; the first batch is small so a
#: stream's first piece comes early, the later ones large because a batch costs 0.13-0.25 s
#: however few windows it holds (docs/design/pipeline.md#streaming).
FIRST_TRAJECTORY_BATCH = 4
TRAJECTORY_BATCH = 32


def trajectory_batches(windows: int) -> list[range]:
    """The windows of each batch of the trajectory predictor, in order."""
    edges = [0, min(windows, FIRST_TRAJECTORY_BATCH)]
    while edges[-1] < windows:
        edges.append(min(windows, edges[-1] + TRAJECTORY_BATCH))
    return [range(a, b) for a, b in zip(edges[:-1], edges[1:])]


def window_trajectory(loaded: LoadedModel, bones: np.ndarray, starts: np.ndarray, *,
                      seed_root: np.ndarray, total: int) -> np.ndarray:
    """The predictor's pelvis path: the windows' trajectories in :func:`trajectory_batches`,
    chained into one path. (:func:`~danceanyway.floor.dancer_path` then gives it its travel
    and keeps it on the floor.)

    Returns
    -------
    np.ndarray [shape=(total, 3)]
    """
    local = np.concatenate([local_trajectories(loaded, bones, starts[batch], seed_root=seed_root if batch[0] == 0
                                               else None) for batch in trajectory_batches(len(starts))])
    return chain_trajectories(local, starts=starts, clip=loaded.clip_config, total=total)


def local_trajectories(loaded: LoadedModel, bones: np.ndarray, starts: np.ndarray, *,
                       seed_root: np.ndarray | None) -> np.ndarray:
    """The window-local trajectories of the windows starting at ``starts``, in one batch.

    Windows after the first get a standing seed root (their true root is only known once the
    previous window is chained); window 0 (``seed_root`` given) starts from the seed motion's.

    Returns
    -------
    np.ndarray [shape=(len(starts), T, 3)]
    """
    T, S = loaded.clip_config.clip_frames, loaded.clip_config.seed_frames
    win_bones = np.stack([bones[int(a):int(a) + T] for a in starts])
    seed_roots = np.zeros((len(starts), S, 3))
    seed_roots[:, :, 1] = standing_height(win_bones[:, :S])
    if seed_root is not None:
        seed_roots[0] = seed_root
    with torch.inference_mode(), one_cpu_thread(loaded.device):
        local = loaded.model.traj.generate(
            bones=torch.as_tensor(win_bones, dtype=torch.float32, device=loaded.device),
            seed_root=torch.as_tensor(seed_roots, dtype=torch.float32, device=loaded.device),
        ).double().cpu().numpy()
    local[:, :S] = seed_roots
    return local


def song_metadata(loaded: LoadedModel, song: SongFeatures, *, fps: int, seed: int, seed_src: SeedMotion,
                  travel: str, genre: str | None) -> dict[str, Any]:
    """The metadata of a dance of ``song`` (:class:`~danceanyway.dance.Dance`) but its span's:
    ``duration``, ``frames``, ``model_frames``, ``start`` and ``end`` are :func:`motion_dance`'s."""
    acfg = loaded.audio_config
    return {
        "fps": fps, "model_fps": int(acfg.fps),
        "checkpoint": loaded.checkpoint, "checkpoint_sha256": loaded.checkpoint_sha256,
        "seed": seed, "seed_motion": seed_src.source, "package_version": __version__,
        "music": str(Path(song.music).resolve()), "beats": song.beat_source,
        "tempo": float(getattr(song.feats, "tempo", 0.0) or 0.0), "windows": int(len(song.starts)),
        "ablation": loaded.ablation, "travel": travel, "genre": AUTO_NAME if genre is None else genre,
    }
