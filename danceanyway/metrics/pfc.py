"""Physical foot contact score (PFC), EDGE's definition, reported x 10000.

At 30 fps (dt = 1/30): root velocity and acceleration by finite differences, the vertical
acceleration clamped below at 0, |a| divided by its maximum over the clip (â). Per-frame
horizontal speed (metres per frame) of the ankles and toes, joints 7, 10 (left) and 8, 11
(right), between frames t and t+1 for t = 1..T-2; left = min(speed 7, speed 10), right =
min(speed 8, speed 11). Clip score = mean over t of left * right * â[t-1].

A clip whose root never accelerates has â = 0/0 in EDGE's code (NaN); here its score is 0,
the limit of the formula: with no acceleration there is nothing the feet must support.

Frame rate: EDGE measures at 30 fps. A 60 fps motion keeps frames 0, 2, 4, ... (the protocol);
any integer multiple of 30 keeps every (fps/30)-th frame; other rates are linearly interpolated
to 30 fps (coarse for rates below 30 fps: resample such motions smoothly to 60 fps first).
"""

from __future__ import annotations

import numpy as np

from ..errors import MotionFormatError
from ..skeleton import JOINT_INDEX
from ..motion import SMPL_FPS, check_fps, check_joints, resample_joints, up_axis

PFC_FPS = 30.0
PFC_SCALE = 10000.0
LEFT_FOOT = (JOINT_INDEX["left_ankle"], JOINT_INDEX["left_foot"])  # ankle, toes (EDGE's 7, 10)
RIGHT_FOOT = (JOINT_INDEX["right_ankle"], JOINT_INDEX["right_foot"])  # (EDGE's 8, 11)


def to_pfc_rate(joints: np.ndarray, *, fps: float) -> np.ndarray:
    """Bring a motion to 30 fps as described in the module docstring.

    Parameters
    ----------
    joints : np.ndarray [shape=(T, J, 3)]
    fps : float

    Returns
    -------
    np.ndarray [shape=(T', J, 3)]
    """
    fps = check_fps(fps)
    ratio = fps / PFC_FPS
    if ratio >= 1 and abs(ratio - round(ratio)) < 1e-9:
        return np.asarray(joints, dtype=np.float64)[:: int(round(ratio))]
    return resample_joints(joints, src_fps=fps, dst_fps=PFC_FPS)


def pfc(joints: np.ndarray, *, fps: float = SMPL_FPS, up: str = "y") -> float:
    """PFC of one motion (the whole motion), x 10000.

    Parameters
    ----------
    joints : np.ndarray [shape=(T, 24, 3)]
        Joint positions in metres.
    fps : float
        Frame rate of ``joints``.
    up : {"y", "z"}
        Vertical axis (EDGE's own data is z-up; AIST++ and this package are y-up).

    Returns
    -------
    float
        Lower is better; 0 for a still body.
    """
    p = check_joints(joints, min_frames=2)
    vert = up_axis(up)
    flat = [a for a in range(3) if a != vert]
    p = to_pfc_rate(p, fps=fps)
    if p.shape[0] < 3:
        raise MotionFormatError(
            f"joints: {p.shape[0]} frames at {PFC_FPS:g} fps after resampling, expected at least 3"
        )
    dt = 1.0 / PFC_FPS
    root_v = (p[1:, 0] - p[:-1, 0]) / dt
    root_a = (root_v[1:] - root_v[:-1]) / dt
    root_a[:, vert] = np.maximum(root_a[:, vert], 0.0)
    root_a = np.linalg.norm(root_a, axis=-1)
    peak = root_a.max()
    if not peak > 0:
        return 0.0
    root_a = root_a / peak

    feet = p[:, list(LEFT_FOOT + RIGHT_FOOT)][..., flat]
    foot_v = np.linalg.norm(feet[2:] - feet[1:-1], axis=-1)  # (T-2, 4)
    left = np.minimum(foot_v[:, 0], foot_v[:, 1])
    right = np.minimum(foot_v[:, 2], foot_v[:, 3])
    return float((left * right * root_a).mean() * PFC_SCALE)
