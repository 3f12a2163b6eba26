"""Does a dance develop, or loop? Repetition, take-to-take distance and floor use (numpy only).

Every pose distance here is the mean per-joint Euclidean distance between two poses with the
pelvis subtracted (metres): the body's shape and facing, not where it stands. A distance is
reported relative to the **random-pair distance** of the same motion(s), the mean distance
between frames drawn at random, so 1.0 means "as different as any two frames" and 0 means
"the same pose". Shapes: n frames, 24 joints (SMPL order, joint 0 the pelvis), y up.

- :func:`lag_repetition`: the pose at t against the pose at t + lag (a loop of period ``lag``
  scores near 0; real dancers score about 1).
- :func:`take_distance`: two dances at the same frame index (two seeds of one song; or a song
  and the same song started later, compared at the same position in the window).
- :func:`floor_speed`, :func:`max_travel`, :func:`roam`: the pelvis over the floor (x, z).
"""

from __future__ import annotations

import numpy as np

__all__ = ["body_speed", "floor_speed", "lag_repetition", "max_travel", "pose_distance", "random_pair_distance",
           "roam", "take_distance"]

_PAIRS = 4000


def _relative(joints: np.ndarray) -> np.ndarray:
    joints = np.asarray(joints, dtype=np.float64)
    if joints.ndim != 3 or joints.shape[-1] != 3:
        raise ValueError(f"joints: expected shape (n, j, 3), got {joints.shape}")
    return joints - joints[:, :1]


def pose_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per-frame distance of two pelvis-relative pose sequences of the same length, metres."""
    return np.linalg.norm(a - b, axis=-1).mean(axis=-1)


def random_pair_distance(*motions: np.ndarray, seed: int = 0) -> float:
    """Mean distance between random frames of the pooled motions (pelvis-relative)."""
    pool = np.concatenate([_relative(m) for m in motions], axis=0)
    rng = np.random.default_rng(seed)
    i, j = rng.integers(0, len(pool), (2, _PAIRS))
    return float(pose_distance(pool[i], pool[j]).mean())


def lag_repetition(joints: np.ndarray, *, fps: float, lag: float) -> float:
    """Distance between the poses ``lag`` seconds apart over the random-pair distance."""
    rel = _relative(joints)
    k = int(round(lag * fps))
    if not 0 < k < len(rel):
        raise ValueError(f"lag {lag} s: the motion lasts {len(rel) / fps:.2f} s")
    return float(pose_distance(rel[:-k], rel[k:]).mean() / random_pair_distance(joints))


def take_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Same-frame distance of two dances over the random-pair distance of both (cropped to the shorter)."""
    n = min(len(a), len(b))
    ra, rb = _relative(a[:n]), _relative(b[:n])
    return float(pose_distance(ra, rb).mean() / random_pair_distance(a[:n], b[:n]))


def body_speed(joints: np.ndarray, *, fps: float) -> float:
    """Mean joint speed relative to the pelvis, m/s: how fast the body moves, not the dancer."""
    rel = _relative(joints)
    return float(np.linalg.norm(np.diff(rel, axis=0), axis=-1).mean() * fps)


def floor_speed(joints: np.ndarray, *, fps: float) -> float:
    """Mean horizontal (x, z) speed of the pelvis, m/s."""
    root = np.asarray(joints, dtype=np.float64)[:, 0, [0, 2]]
    return float(np.linalg.norm(np.diff(root, axis=0), axis=-1).mean() * fps)


def _from_start(joints: np.ndarray) -> np.ndarray:
    """Horizontal distance of the pelvis from its first frame's position, per frame, metres."""
    root = np.asarray(joints, dtype=np.float64)[:, 0, [0, 2]]
    return np.linalg.norm(root - root[:1], axis=-1)


def max_travel(joints: np.ndarray) -> float:
    """Largest horizontal distance of the pelvis from where it started, metres."""
    return float(_from_start(joints).max())


def roam(joints: np.ndarray) -> float:
    """Mean horizontal distance of the pelvis from where it started, metres: how much of the
    floor a dance uses (a dancer on the spot scores near 0, one who travels away grows). The
    protocol's kinetic "energy expenditure" entries follow it (docs/findings/motion-diversity.md)."""
    return float(_from_start(joints).mean())
