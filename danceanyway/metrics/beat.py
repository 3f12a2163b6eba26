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
from ..io import atomic_path
from ..motion import SMPL_FPS, check_fps, check_joints

REFERENCE_FPS = SMPL_FPS
SMOOTH_SIGMA = 5.0  # frames at 60 fps
BEAT_TOLERANCE = 3.0  # frames at 60 fps
HOP_LENGTH = 512


def motion_velocity(joints: np.ndarray, *, fps: float = SMPL_FPS) -> np.ndarray:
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


def motion_beats(joints: np.ndarray, *, fps: float = SMPL_FPS) -> np.ndarray:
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


def beat_alignment_score(joints: np.ndarray, music_beats: np.ndarray, *, fps: float = SMPL_FPS) -> float:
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


def music_beats_from_audio(path: str | os.PathLike, *, fps: float = SMPL_FPS) -> np.ndarray:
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

    from ..audio import librosa_beat, load_audio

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
    _, beats = librosa_beat().beat_track(onset_envelope=env, sr=sr, hop_length=HOP_LENGTH)
    return np.unique(np.asarray(beats, dtype=np.int64))


def plot_beat_alignment(
    path: str | os.PathLike,
    *,
    gt_joints: np.ndarray,
    pred_joints: np.ndarray,
    music_beats: np.ndarray,
    fps: float = SMPL_FPS,
) -> Path:
    """The paper's Fig. 4: kinetic velocity over time, GT vs generated, music beats marked.

    Plots the smoothed velocity BAS uses (metres per second), one panel per motion, with the
    music beats as vertical lines and the motion beats (velocity minima) as dots. Written
    atomically as a PNG.

    Parameters
    ----------
    path : str or PathLike
        Output PNG.
    gt_joints, pred_joints : np.ndarray [shape=(T, J, 3)]
        Whole motions at ``fps`` (lengths may differ).
    music_beats : np.ndarray [shape=(nb,)]
        Music beat frames at ``fps``.
    fps : float

    Returns
    -------
    Path
    """
    from matplotlib.figure import Figure  # plotting only here: `import danceanyway.metrics` stays light

    fps = check_fps(fps)
    beats = np.asarray(music_beats, dtype=np.float64).reshape(-1)
    fig = Figure(figsize=(10, 4.5), dpi=120)
    axes = fig.subplots(2, 1, sharex=True)
    for ax, (label, joints, color) in zip(
        axes, (("Ground truth", gt_joints, "tab:blue"), ("Generated", pred_joints, "tab:orange"))
    ):
        joints = check_joints(joints, name=label.lower(), min_frames=2, num_joints=None)
        vel = motion_velocity(joints, fps=fps) * fps
        t = np.arange(vel.size) / fps
        for b in beats[beats < vel.size]:
            ax.axvline(b / fps, color="0.6", lw=0.8, ls="--")
        mb = motion_beats(joints, fps=fps)
        ax.plot(t, vel, color=color, lw=1.4, label=label)
        ax.plot(mb / fps, vel[mb], "o", color=color, ms=3)
        ax.set_ylabel("velocity (m/s)")
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time (s)  -  dashed: music beats, dots: motion beats")
    fig.suptitle("Beat alignment: kinetic velocity")
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, format="png")
    return Path(path)
