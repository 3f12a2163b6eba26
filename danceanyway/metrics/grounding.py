"""Is the dance on the floor? Foot height, planted-foot slide, window rise, wrist speed and
the heading of the floor use (numpy only; issue 32's measures).

Shapes: n frames, 24 joints (SMPL order), y up, metres, the floor at y = 0. "The feet" are the
four foot joints (both ankles and both toes); "the lowest foot" is the lowest of them in each
frame.

- :func:`lowest_foot`: the lowest foot joint's height and index, per frame.
- :func:`on_floor_share`: the share of frames with a foot within ``tol`` of the floor.
- :func:`planted_slide`: the median horizontal speed of the lowest foot while it is on the floor.
- :func:`window_rise`: mean lowest-foot height over each window's last 2 s minus its first 1 s.
- :func:`wrist_speed`: a percentile of both wrists' speed.
- :func:`farthest_heading`, :func:`heading_spread`, :func:`time_near_farthest`: where a dance
  goes over the floor, and whether it presses against an edge.
"""

from __future__ import annotations

import numpy as np

from ..skeleton import JOINT_INDEX

__all__ = ["FOOT_JOINTS", "ON_FLOOR_TOLERANCE", "farthest_heading", "heading_spread", "lowest_foot",
           "on_floor_share", "planted_slide", "time_near_farthest", "window_rise", "wrist_speed"]

#: Ankles and toes, the joints a foot stands on.
FOOT_JOINTS = tuple(JOINT_INDEX[n] for n in ("left_ankle", "right_ankle", "left_foot", "right_foot"))
#: A foot joint this close to the floor (m) is on it.
ON_FLOOR_TOLERANCE = 0.03
_WRISTS = (JOINT_INDEX["left_wrist"], JOINT_INDEX["right_wrist"])


def _joints(joints: np.ndarray) -> np.ndarray:
    joints = np.asarray(joints, dtype=np.float64)
    if joints.ndim != 3 or joints.shape[1] != 24 or joints.shape[2] != 3:
        raise ValueError(f"joints: expected shape (n, 24, 3), got {joints.shape}")
    return joints


def lowest_foot(joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Height (m) and joint index of the lowest foot joint, per frame: ``(n,)``, ``(n,)``."""
    feet = _joints(joints)[:, FOOT_JOINTS, 1]
    which = feet.argmin(axis=1)
    return feet[np.arange(len(feet)), which], np.asarray(FOOT_JOINTS)[which]


def on_floor_share(joints: np.ndarray, *, tol: float = ON_FLOOR_TOLERANCE) -> float:
    """Share of frames whose lowest foot joint is within ``tol`` metres of the floor (y = 0)."""
    height, _ = lowest_foot(joints)
    return float(np.mean(np.abs(height) <= tol))


def planted_slide(joints: np.ndarray, *, fps: float, tol: float = ON_FLOOR_TOLERANCE) -> float:
    """Median horizontal speed (m/s) of the lowest foot joint over the steps where it stays the
    same joint and is on the floor at both ends (a planted foot moves at about 0); 0 without any."""
    joints = _joints(joints)
    height, which = lowest_foot(joints)
    frames = np.arange(len(joints) - 1)
    keep = (which[1:] == which[:-1]) & (np.abs(height[1:]) <= tol) & (np.abs(height[:-1]) <= tol)
    if not keep.any():
        return 0.0
    j = which[:-1][keep]
    t = frames[keep]
    step = joints[t + 1, j][:, [0, 2]] - joints[t, j][:, [0, 2]]
    return float(np.median(np.linalg.norm(step, axis=-1)) * fps)


def window_rise(joints: np.ndarray, *, fps: float, seed_seconds: float = 2.0,
                window_seconds: float = 5.0) -> np.ndarray:
    """Per window, the lowest foot's mean height over its last 2 s minus its first 1 s (m).

    The long form's window ``k`` makes the dance's seconds ``[seed + 5k, seed + 5(k + 1))`` of
    new motion (``seed_seconds`` = the 2 s seed, ``window_seconds`` = the 5 s window step);
    only whole windows count. A dance whose feet rise through every window scores high.
    """
    height, _ = lowest_foot(joints)
    out = []
    k = 0
    while True:
        a = int(round((seed_seconds + window_seconds * k) * fps))
        b = int(round((seed_seconds + window_seconds * (k + 1)) * fps))
        if b > len(height):
            break
        first = height[a:a + int(round(fps))].mean()
        last = height[b - int(round(2 * fps)):b].mean()
        out.append(last - first)
        k += 1
    return np.asarray(out, dtype=np.float64)


def wrist_speed(joints: np.ndarray, *, fps: float, percentile: float = 99.9) -> float:
    """The ``percentile`` of both wrists' speed (m/s), world frame."""
    wrists = _joints(joints)[:, _WRISTS]
    speed = np.linalg.norm(np.diff(wrists, axis=0), axis=-1) * fps
    return float(np.percentile(speed, percentile)) if speed.size else 0.0


def _offsets(joints: np.ndarray) -> np.ndarray:
    """The pelvis' (joint 0's) horizontal offsets from its start; any (n, j, 3) joints."""
    joints = np.asarray(joints, dtype=np.float64)
    if joints.ndim != 3 or joints.shape[2] != 3 or len(joints) == 0:
        raise ValueError(f"joints: expected shape (n, j, 3), got {joints.shape}")
    root = joints[:, 0, [0, 2]]
    return root - root[:1]


def farthest_heading(joints: np.ndarray) -> np.ndarray:
    """Unit (x, z) direction from the pelvis' start to its farthest point; zeros if it never moves."""
    offsets = _offsets(joints)
    far = offsets[np.linalg.norm(offsets, axis=-1).argmax()]
    length = float(np.linalg.norm(far))
    return far / length if length > 1e-9 else np.zeros(2)


def heading_spread(dances: list[np.ndarray]) -> float:
    """Resultant length of the dances' :func:`farthest_heading`: 1 if every dance heads the same
    way, near 0 if they point every way."""
    headings = np.stack([farthest_heading(j) for j in dances])
    return float(np.linalg.norm(headings.mean(axis=0)))


def time_near_farthest(joints: np.ndarray, *, within: float = 0.5) -> float:
    """Share of frames the pelvis spends within ``within`` metres of its farthest distance from
    the start: a dance pressed against an edge of the floor scores high."""
    distance = np.linalg.norm(_offsets(joints), axis=-1)
    return float(np.mean(distance >= distance.max() - within))
