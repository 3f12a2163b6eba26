"""Seed motions: the 2 s of dance every generated dance starts from.

Shape legend: s seed frames (``ClipConfig.seed_frames`` = 20 at the model rate), k = 23 bones.

A seed is window-local, exactly like the clips the networks were trained on: unit bone
directions plus a pelvis trajectory whose *first-frame* x and z are subtracted (y is kept, the
height above the floor). Sources, in the order :func:`load_seed` tries them:

- ``None``: one entry of the model file's ``seed_bank`` (motions from the training split),
  picked from the generation seed and the song (``song_key``), so that a seed number
  reproduces a song's dance and different songs open differently;
- ``"idle"``: a neutral standing pose (arms lowered), held still;
- a path: an AIST++ motion ``.pkl`` (60 fps SMPL poses), this package's ``.npz`` dance, or a
  ``.bvh`` file (SMPL-24 joint names, as written by :mod:`danceanyway.motion.formats.bvh`).

A file motion contributes its *first* ``s`` model frames. A motion shorter than that is padded
at the front with its first frame, so its last frame still leads straight into the dance.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .errors import CheckpointError, MotionFormatError
from .motion import check_fps, check_joints, motion_bones, read_motion, readable_suffixes
from .skeleton import JOINT_INDEX, REST_OFFSETS, bones_to_joints, joints_to_bones
from .windows import take_key

IDLE = "idle"
# Arms lowered from the T-pose of REST_OFFSETS by this much: a relaxed A-pose, not a scarecrow.
IDLE_ARM_DROP_DEG = 70.0


@dataclass(frozen=True)
class SeedMotion:
    """A window-local seed at the model rate.

    Attributes
    ----------
    bones : np.ndarray [shape=(s, 23, 3)] float32 unit directions
    root : np.ndarray [shape=(s, 3)] float32, pelvis; ``root[0, [0, 2]] == 0``
    source : str
        Human-readable origin (``"seed_bank[3]"``, ``"idle"``, a file path) for the metadata.
    """

    bones: np.ndarray
    root: np.ndarray
    source: str


def idle_seed(*, seed_frames: int) -> SeedMotion:
    """Neutral standing pose, feet on the floor (lowest joint at y = 0), held for ``seed_frames``."""
    bones = REST_OFFSETS[1:] / np.linalg.norm(REST_OFFSETS[1:], axis=-1, keepdims=True)
    theta = np.deg2rad(IDLE_ARM_DROP_DEG)
    c, s = np.cos(theta), np.sin(theta)
    # Rotations about z (forward): the left arm points +x and turns down, the right mirrors it.
    rot_left = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    rot_right = rot_left.T
    for side, rot in (("left", rot_left), ("right", rot_right)):
        for joint in ("shoulder", "elbow", "wrist", "hand"):
            k = JOINT_INDEX[f"{side}_{joint}"] - 1
            bones[k] = rot @ bones[k]
    joints = bones_to_joints(bones[None], np.zeros((1, 3)))[0]
    root = np.array([0.0, -joints[:, 1].min(), 0.0])
    return SeedMotion(
        bones=np.repeat(bones[None], seed_frames, axis=0).astype(np.float32),
        root=np.repeat(root[None], seed_frames, axis=0).astype(np.float32),
        source=IDLE,
    )


def bank_seed(seed_bank: Mapping[str, Any], *, seed: int, seed_frames: int,
              origin: str = "model file", song_key: int | None = None) -> SeedMotion:
    """Pick one entry of a model file's ``seed_bank`` deterministically from the take's stream
    (``windows.take_key``): ``seed`` and, where given, the song's ``song_key`` (so that two songs
    danced with one seed open differently)."""
    try:
        bones = _to_numpy(seed_bank["bones"])
        root = _to_numpy(seed_bank["root"])
    except (KeyError, TypeError):
        raise CheckpointError(f"{origin}: seed_bank must be a dict with 'bones' and 'root'") from None
    n = bones.shape[0] if bones.ndim == 4 else 0
    if (n == 0 or bones.shape[1:] != (seed_frames, 23, 3) or root.shape != (n, seed_frames, 3)):
        raise CheckpointError(
            f"{origin}: seed_bank has bones {tuple(bones.shape)} and root {tuple(root.shape)}; "
            f"expected (S, {seed_frames}, 23, 3) and (S, {seed_frames}, 3) with S >= 1"
        )
    index = int(np.random.default_rng(take_key(seed, song_key)).integers(n))
    return _finish(bones[index], root[index], source=f"seed_bank[{index}]", where=origin)


def load_seed(source: str | os.PathLike | None, *, seed_frames: int, model_fps: int,
              seed_bank: Mapping[str, Any] | None = None, seed: int = 0,
              song_key: int | None = None) -> SeedMotion:
    """Resolve any seed source (see the module docstring) to a window-local :class:`SeedMotion`.

    Parameters
    ----------
    source : None, "idle" or path
        ``None`` uses ``seed_bank`` (the idle pose when there is none).
    seed_frames : int
        ``s``, frames of the seed at the model rate.
    model_fps : int
        Model frame rate; file motions are resampled to it.
    seed_bank : mapping, optional
        ``{"bones": (S, s, 23, 3), "root": (S, s, 3)}`` from the model file.
    seed : int
        Picks the seed-bank entry ...
    song_key : int, optional
        ... with the song's key where given (:func:`bank_seed`).

    Raises
    ------
    MotionFormatError
        Naming the file, if it is missing, of an unknown kind, or malformed.
    """
    if source is None:
        if seed_bank is None:
            return idle_seed(seed_frames=seed_frames)
        return bank_seed(seed_bank, seed=seed, seed_frames=seed_frames, song_key=song_key)
    if isinstance(source, str) and source == IDLE:
        return idle_seed(seed_frames=seed_frames)
    path = Path(source)
    if not path.exists():
        raise MotionFormatError(f"{path}: seed motion file not found")
    if path.is_file() and not any(path.name.lower().endswith(s) for s in readable_suffixes()):
        raise MotionFormatError(
            f"{path}: unknown seed motion format {path.suffix!r}; expected one of "
            f"{', '.join(readable_suffixes())}, a Dance-with-Melody folder, or 'idle'"
        )
    motion = read_motion(path)
    if motion.kind == "dwm":  # the dataset's own rigid skeleton and floor, as in training
        bones, root = motion_bones(motion, fps=model_fps, floor="track")
        if bones.shape[0] < seed_frames:
            pad = seed_frames - bones.shape[0]
            bones = np.concatenate([np.repeat(bones[:1], pad, 0), bones])
            root = np.concatenate([np.repeat(root[:1], pad, 0), root])
        return _finish(bones[:seed_frames], root[:seed_frames], source=str(path), where=str(path))
    return seed_from_joints(motion.joints, fps=motion.fps, seed_frames=seed_frames,
                            model_fps=model_fps, source=str(path))


def seed_from_joints(joints: np.ndarray, *, fps: float, seed_frames: int, model_fps: int,
                     source: str) -> SeedMotion:
    """First ``seed_frames`` model frames of a joint-position motion, as a window-local seed.

    Parameters
    ----------
    joints : np.ndarray [shape=(n, 24, 3)]
        Joint positions at ``fps``, metres, y-up.
    """
    joints = check_joints(joints, name=source, min_frames=1)
    fps = check_fps(fps, name=f"{source}: frame rate")
    # Model frame i is at source position i * fps / model_fps; positions past the motion's end
    # are shifted so the motion ends on the seed's last frame (padding at the front).
    pos = np.arange(seed_frames) * (fps / model_fps)
    overflow = pos[-1] - (joints.shape[0] - 1)
    if overflow > 0:
        pos = np.maximum(pos - overflow, 0.0)
    lo = np.floor(pos).astype(np.int64)
    hi = np.minimum(lo + 1, joints.shape[0] - 1)
    w = (pos - lo)[:, None, None]
    sampled = joints[lo] * (1.0 - w) + joints[hi] * w
    bones, root = joints_to_bones(sampled)
    return _finish(bones, root, source=source, where=source)


def _finish(bones: np.ndarray, root: np.ndarray, *, source: str, where: str) -> SeedMotion:
    bones = np.asarray(bones, dtype=np.float64)
    root = np.asarray(root, dtype=np.float64).copy()
    if not (np.isfinite(bones).all() and np.isfinite(root).all()):
        raise MotionFormatError(f"{where}: seed motion contains NaN or infinite values")
    norms = np.linalg.norm(bones, axis=-1, keepdims=True)
    if (norms < 1e-8).any():
        raise MotionFormatError(f"{where}: seed motion has zero-length bones")
    root[:, [0, 2]] -= root[0, [0, 2]]  # window-local: first frame at x = z = 0
    return SeedMotion(bones=(bones / norms).astype(np.float32), root=root.astype(np.float32),
                      source=source)


def _to_numpy(value: Any) -> np.ndarray:
    if hasattr(value, "detach"):
        value = value.detach().cpu().numpy()
    return np.asarray(value, dtype=np.float64)


def genre_bank(bank: Mapping[str, Any] | None, genre: str | None) -> Mapping[str, Any] | None:
    """The seed bank's windows of ``genre`` (a bank that records genres, and has that one); for
    no genre, its windows danced to their own song (a bank that records that: the clips the "no
    genre" slot learnt on); else the whole bank."""
    from .genres import genre_index

    if bank is None:
        return bank
    if genre is None:
        keep = _as_array(bank["own_music"]).astype(bool) if "own_music" in bank else None
    else:
        keep = _as_array(bank["genre"]) == genre_index(genre) if "genre" in bank else None
    if keep is None or not bool(keep.any()):
        return bank
    return {k: _as_array(v)[keep] for k, v in bank.items()}


def _as_array(value: Any) -> np.ndarray:
    """A bank's array as numpy, in its own dtype."""
    return np.asarray(value.detach().cpu().numpy() if hasattr(value, "detach") else value)
