"""Music file -> dance, for songs of any length: the steps of :func:`generate`. Inference only.

Shape legend: n song frames at the model rate (10 fps), m = n * factor frames at the output
rate, W windows, T = 70 window frames, s = T_S = 20 seed frames, B = 20 beat slots,
k = 23 bones, j = 24 joints.

Long form. The networks see 7 s windows (T frames) whose first 2 s (s frames) are the seed;
window ``w`` is seeded with the last ``s`` frames of the dance so far
(:mod:`danceanyway.windows`). The audio is padded with silence up to the end of the last window
and the dance is cropped back to the song. The first window's seed (a seed-bank motion, a file
or the idle pose) is the first 2 s of the dance.

Steps of :func:`generate`, each a function of its own:

1. check every argument (:func:`danceanyway.inputs.check_inputs`, the only checks);
2. load the model (:mod:`danceanyway.model_file`) and the first seed (:func:`first_seed`);
3. :func:`dance_song`: :func:`song_features` (audio, features, beats), :func:`dance_windows`
   (per window the model's ``window_step``: BPS gives the beat poses, RPS every pose),
   :func:`window_trajectory` (all windows at once), then rigidify, floor and upsample into the
   :class:`~danceanyway.dance.Dance`.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from . import __version__
from .audio import clip_beats, extract_features, grid_beats, load_audio, song_span
from .clock import StageClock
from .dance import Dance
from .devices import one_cpu_thread
from .errors import AudioError
from .floor import dancer_motion, take_turns
from .genres import AUTO_NAME, genre_index
from .inputs import check_genre, check_genre_input, check_inputs
from .io import file_sha256
from .model_file import LoadedModel, as_loaded, read_model_file
from .seeds import SeedMotion, bank_seed, load_seed
from .skeleton import rigidify
from .upsample import lift_above_floor, output_motion, upsample_factor
from .windows import (TURN_KEY, blend_onto_seed, chain_trajectories, limit_pose_speed, seed_phase, song_noise,
                      standing_height, take_key, window_starts)

__all__ = ["dance_song", "generate"]

FALLBACK_BPM = 120.0


def generate(music: str | os.PathLike, *, checkpoint: str | os.PathLike | None = None,
             seed_motion: str | os.PathLike | None = None, start: float | None = None,
             end: float | None = None, fps: int = 30, seed: int = 0, device: Any = "auto",
             model: Any = None, travel: str = "feet", genre: str | None = None,
             progress: bool = False) -> Dance:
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
        With the song (its file's bytes), draws the take: the seed-bank window, the noise and
        the clock phase. The same song and seed give the same dance; a re-encoded copy of a
        song is another song.
    device : "auto", "cpu", "cuda[:N]" or torch.device
    model : LoadedModel or DanceAnyWayModel, optional
        An already loaded model (reused across songs); exclusive with ``checkpoint``.
    travel : {"feet", "predictor"}
        Where the pelvis' travel over the floor comes from: the stance foot (default; the
        dancer moves as its steps carry it) or the paper's trajectory predictor alone.
    genre : str, optional
        The genre to dance (``danceanyway.genres.GENRES``: ``"krump"``, ``"waltz"``, ...; the
        datasets' codes such as ``"KR"`` too, any case). None: the music decides (the model's
        "no genre" input); the metadata's ``genre`` is then ``"auto"``. Needs a model trained with
        genres (the bundled one is).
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
    dev = check_inputs(music, checkpoint=checkpoint, seed_motion=seed_motion, start=start, end=end,
                       fps=fps, seed=seed, device=device, model=model, travel=travel)
    genre = check_genre(genre)
    clock = StageClock()
    with clock("load"):
        loaded = as_loaded(model, dev) if model is not None else read_model_file(checkpoint, dev)
        check_genre_input(loaded, genre)
    with clock("windows"):
        key = song_key(music)
        seed_src = first_seed(seed_motion, loaded, seed=int(seed), genre=genre, key=key)
    return dance_song(music, loaded, seed_src, start=start, end=end, fps=int(fps), seed=int(seed),
                      travel=travel, genre=genre, progress=progress, clock=clock, key=key)


def dance_song(music: str | os.PathLike, loaded: LoadedModel, seed_src: SeedMotion, *,
               start: float | None, end: float | None, fps: int, seed: int, travel: str,
               key: int | None, genre: str | None = None, progress: bool = False,
               clock: StageClock | None = None) -> Dance:
    """The steps of :func:`generate` after its door, for inputs already checked.

    A command with many songs checks its options, loads the model and the first seed once, and
    calls this for each song. ``key`` is the song's :func:`song_key`, as :func:`generate` passes:
    the take's noise and clock phase are drawn from the seed and the song. ``None`` draws them
    from the seed alone (the protocol's take, whose seeds differ per sequence already); it is
    not ``generate``'s dance of the song.
    """
    clock = StageClock() if clock is None else clock
    loaded = loaded.networks_for(genre)
    factor = upsample_factor(model_fps=loaded.audio_config.fps, fps=fps)
    song = song_features(music, loaded, start=start, end=end, clock=clock)
    with clock("windows"), one_cpu_thread(loaded.device):
        bones = dance_windows(loaded, song, seed_src, seed=seed, genre=genre, progress=progress, clock=clock,
                              key=key)
    with clock("trajectory"), one_cpu_thread(loaded.device):
        root = window_trajectory(loaded, bones, song.starts, seed_root=seed_src.root, total=song.total)
    with clock("upsample"):
        bones = rigidify(limit_pose_speed(bones[:song.n], fps=loaded.audio_config.fps))
        turns = take_turns([*take_key(seed, key), TURN_KEY], frames=song.n, fps=loaded.audio_config.fps)
        turns[:loaded.clip_config.seed_frames] = 0.0  # the seed is danced as it is
        bones, root = dancer_motion(bones, root[:song.n], travel=travel, fps=loaded.audio_config.fps, turns=turns)
        root = lift_above_floor(bones, root)
        joints, rotations = output_motion(bones, root, factor=factor, model_fps=int(loaded.audio_config.fps))
    metadata = _dance_metadata(loaded, song, fps=fps, seed=seed, seed_src=seed_src,
                               frames=int(joints.shape[0]))
    metadata["travel"] = travel
    metadata["genre"] = AUTO_NAME if genre is None else genre
    with clock("genre"):
        metadata["genre_seen"] = genre_seen(joints, fps=fps)
    return Dance(joints=joints.astype(np.float32), fps=fps, bones=bones.astype(np.float32),
                 root=root.astype(np.float32), model_fps=int(loaded.audio_config.fps),
                 beat_times=song.beats.astype(np.float64) / loaded.audio_config.fps,
                 rotations=rotations.astype(np.float32), metadata=metadata, timings=clock.timings)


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
        i0, i1 = song_span(len(y), acfg.sample_rate, start=start, end=end, path=music)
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


def first_seed(seed_motion: Any, loaded: LoadedModel, *, seed: int, genre: str | None = None,
               key: int | None = None) -> SeedMotion:
    """The first 2 s of the dance (:func:`danceanyway.seeds.load_seed`), drawn from the seed
    bank's windows of ``genre`` where the bank has some, by the seed and, given ``key``, the
    song (:func:`song_key`); a warning if a model without a seed bank starts from the idle pose."""
    seed_src = load_seed(seed_motion, seed_frames=loaded.clip_config.seed_frames,
                         model_fps=loaded.audio_config.fps, seed_bank=genre_bank(loaded.seed_bank, genre),
                         seed=seed, song_key=None if seed_motion is not None else key)
    if seed_motion is None and loaded.seed_bank is None:
        warnings.warn("the model has no seed bank; starting from the idle pose", UserWarning, stacklevel=3)
    return seed_src


def song_bank_seed(loaded: LoadedModel, *, seed: int, genre: str | None, key: int) -> SeedMotion:
    """The seed bank's window for the song of ``key`` (:func:`song_key`): a batch's per-song
    draw, after :func:`first_seed` has read the bank once at the door (the same window
    ``generate`` draws for the song alone)."""
    return bank_seed(genre_bank(loaded.seed_bank, genre), seed=seed,
                     seed_frames=loaded.clip_config.seed_frames, song_key=key)


def song_key(music: str | os.PathLike) -> int:
    """A song's part in a take's draws (the seed bank's window, the noise, the clock phase): its
    file's sha256 as a number (the same file always dances the same way with one seed; another
    song draws anew). A file that cannot be read is an :class:`AudioError` naming it."""
    try:
        return int(file_sha256(music)[:15], 16)
    except OSError as exc:
        raise AudioError(f"{music}: cannot read the music file ({exc.strerror or exc})") from None


def genre_bank(bank: Any, genre: str | None) -> Any:
    """The seed bank's windows of ``genre`` (a bank that records genres, and has that one); for
    no genre, its windows danced to their own song (a bank that records that: the clips the "no
    genre" slot learnt on); else the whole bank."""
    if bank is None:
        return bank
    if genre is None:
        keep = torch.as_tensor(bank["own_music"]) if "own_music" in bank else None
    else:
        keep = torch.as_tensor(bank["genre"]) == genre_index(genre) if "genre" in bank else None
    if keep is None or not bool(keep.any()):
        return bank
    return {k: torch.as_tensor(v)[keep] for k, v in bank.items()}


def dance_windows(loaded: LoadedModel, song: SongFeatures, seed_src: SeedMotion, *, seed: int,
                  key: int | None, progress: bool, clock: StageClock, genre: str | None = None) -> np.ndarray:
    """Every window's poses, each seeded with the last 2 s of the dance so far; the noise and
    the clock phase are the take of ``seed`` and the song's ``key`` (:func:`song_key`).

    Returns
    -------
    np.ndarray [shape=(total, 23, 3)] unit bone directions (window 0's seed first).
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
                    frame_offset=torch.tensor([song.first + a + phase], device=dev), genre=genres)
            bones[a + S:a + T] = blend_onto_seed(out[0].double().cpu().numpy()[S:], seed=seed_bones)
    return bones / np.maximum(np.linalg.norm(bones, axis=-1, keepdims=True), 1e-12)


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
