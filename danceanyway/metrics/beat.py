"""Beat alignment score (BAS), the Bailando recipe the paper's Table 1 follows.

Motion beats: per-frame velocity = mean over joints of |p[t+1] - p[t]| (length T-1), smoothed by
``scipy.ndimage.gaussian_filter`` with sigma = 5 frames, beats = its strict local minima
(``argrelextrema(np.less)``, order 1). BAS of a motion = mean over music beats b (frames < T-1)
of exp(-d_b^2 / (2 * 3^2)), d_b = distance in frames to the nearest motion beat.

Music beats: audio at sr = fps * 512 (30720 Hz for 60 fps), percussive part of
``librosa.effects.hpss``, onset strength with ``aggregate=np.median`` and hop 512, then
``librosa.beat.beat_track`` with its defaults; with hop 512 at that rate one onset frame is one
motion frame.

The recipe is stated in 60 fps frames. At another frame rate sigma and the 3-frame tolerance
are scaled by fps / 60 so they keep their length in seconds; at 60 fps this is the reference.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from scipy.ndimage import gaussian_filter
from scipy.signal import argrelextrema

from ..errors import AudioError, MotionFormatError
from .motion_io import check_fps, check_joints

REFERENCE_FPS = 60.0
SMOOTH_SIGMA = 5.0  # frames at 60 fps
BEAT_TOLERANCE = 3.0  # frames at 60 fps
HOP_LENGTH = 512


def motion_velocity(joints: np.ndarray, *, fps: float = 60.0) -> np.ndarray:
    """Smoothed kinetic velocity of a motion, the curve whose minima are motion beats.

    Parameters
    ----------
    joints : np.ndarray [shape=(T, J, 3)]
    fps : float
        Frame rate (sets the smoothing width, 5 frames at 60 fps).

    Returns
    -------
    np.ndarray [shape=(T-1,)]
        Mean over joints of the per-frame displacement norm (metres per frame), smoothed.
    """
    p = check_joints(joints, min_frames=2, num_joints=None)
    fps = check_fps(fps)
    vel = np.linalg.norm(p[1:] - p[:-1], axis=-1).mean(axis=-1)
    return gaussian_filter(vel, SMOOTH_SIGMA * fps / REFERENCE_FPS)


def motion_beats(joints: np.ndarray, *, fps: float = 60.0) -> np.ndarray:
    """Frames of the strict local minima of :func:`motion_velocity`.

    Returns
    -------
    np.ndarray [shape=(nb,)] int64, sorted
    """
    return argrelextrema(motion_velocity(joints, fps=fps), np.less)[0].astype(np.int64)


def _check_beats(music_beats: np.ndarray) -> np.ndarray:
    beats = np.asarray(music_beats)
    if beats.ndim != 1:
        raise MotionFormatError(f"music_beats: shape {beats.shape}, expected (nb,) frame numbers")
    if beats.size and (not np.issubdtype(beats.dtype, np.number) or not np.isfinite(beats).all()):
        raise MotionFormatError("music_beats: expected finite frame numbers")
    return beats.astype(np.float64)


def beat_alignment_score(joints: np.ndarray, music_beats: np.ndarray, *, fps: float = 60.0) -> float:
    """BAS of one motion against its music beats.

    Parameters
    ----------
    joints : np.ndarray [shape=(T, J, 3)]
        The whole motion as stored (no truncation, no root zeroing).
    music_beats : np.ndarray [shape=(nb,)]
        Music beat frames at ``fps``; beats at frames >= T-1 are ignored.
    fps : float

    Returns
    -------
    float
        In [0, 1]. NaN when no music beat falls inside the motion (the score is undefined;
        :func:`~danceanyway.metrics.evaluate.evaluate_folders` leaves such files out), 0 when
        the motion has no velocity minimum at all.
    """
    fps = check_fps(fps)
    beats = _check_beats(music_beats)
    mb = motion_beats(joints, fps=fps)
    n_vel = np.asarray(joints).shape[0] - 1
    beats = beats[beats < n_vel]
    if beats.size == 0:
        return float("nan")
    if mb.size == 0:
        return 0.0
    d = np.abs(beats[:, None] - mb[None, :].astype(np.float64)).min(axis=1)
    tol = BEAT_TOLERANCE * fps / REFERENCE_FPS
    return float(np.exp(-(d ** 2) / (2.0 * tol ** 2)).mean())


def music_beats_from_audio(path: str | os.PathLike, *, fps: float = 60.0) -> np.ndarray:
    """Music beat frames of an audio file by the Bailando/AIST++ recipe.

    Parameters
    ----------
    path : str or PathLike
        Any file librosa can read (wav, flac, ogg, mp3).
    fps : float
        Motion frame rate; the audio is loaded at fps * 512 Hz so beat frames are motion frames.

    Returns
    -------
    np.ndarray [shape=(nb,)] int64, sorted, unique
    """
    import librosa  # heavy import, only needed when music is scored

    from ..audio import load_audio

    path = Path(path)
    fps = check_fps(fps)
    sr = int(round(fps * HOP_LENGTH))
    if not path.is_file():
        raise AudioError(f"{path}: no such audio file")
    # the package's one loader: same formats as `generate` (incl. the bundled-ffmpeg fallback)
    y = load_audio(path, sample_rate=sr)
    if y.size < HOP_LENGTH:
        raise AudioError(f"{path}: audio has {y.size} samples at {sr} Hz, expected at least {HOP_LENGTH}")
    _, percussive = librosa.effects.hpss(y)
    env = librosa.onset.onset_strength(y=percussive, sr=sr, aggregate=np.median, hop_length=HOP_LENGTH)
    _, beats = librosa.beat.beat_track(onset_envelope=env, sr=sr, hop_length=HOP_LENGTH)
    return np.unique(np.asarray(beats, dtype=np.int64))
