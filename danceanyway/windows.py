"""Window maths of the long form: where windows start, how a window joins the one before
(poses and trajectory), and the per-song inputs that a take (a seed and the song) sets: RPS's
noise and the take's phase.

Shape legend: W windows, T = 70 window frames, s = T_S = 20 seed frames, k = 23 bones.
Window ``w`` starts at frame ``w * (T - s)`` and is seeded with the last ``s`` frames of the
dance so far, so each window adds ``T - s`` = 50 new frames.
"""

from __future__ import annotations

import math

import numpy as np

from .config import ClipConfig
from scipy.ndimage import gaussian_filter1d

from .skeleton import JOINT_INDEX, bones_to_joints, rotation_between, slerp_directions

# New frames after a window boundary over which the window is bent onto the previous one:
# 0.5 s, about one beat at typical dance tempi, short enough to keep the new window's motion.
BLEND_FRAMES = 5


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


#: The fastest a wrist may move about the pelvis, m/s. The real dancers' 99.9th percentile is
#: 3-10 m/s (world frame, travel included); the networks' reached 16 m/s where a whole pose
#: changes in about one model frame.
WRIST_SPEED_LIMIT = 8.0
_WRISTS = [JOINT_INDEX["left_wrist"], JOINT_INDEX["right_wrist"]]


def limit_pose_speed(bones: np.ndarray, *, fps: float, limit: float = WRIST_SPEED_LIMIT,
                     rounds: int = 12) -> np.ndarray:
    """Bones whose poses never change faster than the dancers': where a wrist would move about
    the pelvis faster than ``limit`` m/s from one frame to the next, both frames are eased
    towards their neighbours (every bone towards a Gaussian of one frame), and again, up to
    ``rounds`` times. Everywhere else the motion is untouched.

    ``bones`` [shape=(n, 23, 3)] unit directions at ``fps`` -> the same.
    """
    out = np.array(bones, dtype=np.float64)
    for _ in range(rounds):
        wrists = bones_to_joints(out, np.zeros(out.shape[:-2] + (3,)))[:, _WRISTS]
        fast = np.linalg.norm(np.diff(wrists, axis=0), axis=-1).max(axis=-1) * fps > limit
        if not fast.any():
            break
        weight = np.zeros(len(out))
        weight[:-1][fast] = 1.0
        weight[1:][fast] = 1.0
        smooth = gaussian_filter1d(out, 1.0, axis=0, mode="nearest")
        eased = np.flatnonzero(weight)  # only these change (the others keep every bit: a song's
        # first frames come out the same however much of the song follows, docs/design/pipeline.md)
        ahead = smooth[eased] / np.maximum(np.linalg.norm(smooth[eased], axis=-1, keepdims=True), 1e-12)
        out[eased] = slerp_directions(out[eased], ahead, np.ones(ahead.shape[:2]))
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


#: Frames of song noise drawn per block of :func:`song_noise`.
NOISE_BLOCK = 100


def take_key(seed: int, song_key: int | None) -> list[int]:
    """The random stream of one take: ``seed`` alone, or ``seed`` and the song
    (``pipeline.song_key``), so that two songs danced with one seed are two unrelated takes
    (the same noise and clock phase for every song made their dances alike). The seed-bank
    window is drawn from it as it is; every other draw of the take appends a label of its own
    (:data:`NOISE_KEY` + block, :data:`PHASE_KEY`, :data:`TURN_KEY`)."""
    return [seed] if song_key is None else [seed, song_key]


#: Label of a song's noise blocks after its take key (``NOISE_KEY + block``). It must not be
#: 0: numpy's ``SeedSequence`` ignores trailing zeros, so ``[seed, song_key, 0]`` would be the
#: seed-bank draw's own stream ``[seed, song_key]``. (The seed-alone take keeps its blocks at
#: ``[seed, block]``, as it always drew them.)
NOISE_KEY = 2**41


def song_noise(seed: int, *, first: int, frames: int, dim: int, song_key: int | None = None) -> np.ndarray:
    """RPS's noise for song frames ``first .. first + frames``: a fixed field over the song's time.

    Frame ``t`` of the song always gets the same standard-normal vector for a given ``seed``
    (and ``song_key``, :func:`take_key`), whatever the window it falls in and wherever the
    excerpt starts (``--start``): the seed picks a take of the whole song, and a window's noise
    is set by the music's time, not by the window's place. Drawn in blocks of
    :data:`NOISE_BLOCK` frames, each from its own ``numpy`` generator seeded with
    ``(seed, song_key, NOISE_KEY + block)``, or ``(seed, block)`` without a song.

    Returns
    -------
    np.ndarray [shape=(frames, dim)] float32
    """
    lo, hi = first // NOISE_BLOCK, (first + frames - 1) // NOISE_BLOCK
    key, label = take_key(seed, song_key), (0 if song_key is None else NOISE_KEY)
    blocks = [np.random.default_rng([*key, label + block]).standard_normal((NOISE_BLOCK, dim), dtype=np.float32)
              for block in range(lo, hi + 1)]
    field = np.concatenate(blocks)
    offset = first - lo * NOISE_BLOCK
    return field[offset:offset + frames]


#: Key of the seed's song-position phase in :func:`seed_phase` (the noise blocks use 0, 1, ...).
PHASE_KEY = 2**40


#: Label of the take's turn on the floor (``floor.take_turns``) after its take key.
TURN_KEY = 2**42


def seed_phase(seed: int, *, period: int, song_key: int | None = None) -> int:
    """Where a take starts on RPS's song-position clock (``ModelConfig.position_period``).

    A model trained with song positions saw every clip at a uniformly random place on a clock of
    ``period`` frames, so it treats the clock's phase as a free choice, like its noise. The seed
    picks that phase (with the song, where ``song_key`` is given: :func:`take_key`): each seed is
    its own take of the song, and within a take the clock follows the song's time. 0 for a model
    with window positions (``period`` 0, the paper's).
    """
    if period <= 0:
        return 0
    return int(np.random.default_rng([*take_key(seed, song_key), PHASE_KEY]).integers(period))
