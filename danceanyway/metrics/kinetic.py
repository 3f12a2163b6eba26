"""Kinetic features (72 = 24 joints x 3), the AIST++ API definition used by published tables.

For each joint, with frame time dt = 1 / fps and a sliding window of w = 2 frames:

- windowed velocity at frame i (i = 1..T-1): the mean of the one-step differences p[k] - p[k-1]
  over k = i-w..i+w with k-1 >= 0 and k < T, divided by dt;
- horizontal kinetic energy = mean over i of |v_horizontal|^2, vertical = mean of v_up^2
  (no 1/2, no mass);
- energy expenditure = mean over i of the norm of the windowed mean of a_k over k = i-w..i+w with
  k-1 >= 0 and k+1 < T, where a_k = (v2 - v1) / dt, v2 = (p[k+1] - p[k]) / dt and, in the
  reference code, ``v1 = p[k] - p[k-1] / dt`` (an operator-precedence slip). Published numbers
  include the slip, so it is the default; ``corrected=True`` uses v1 = (p[k] - p[k-1]) / dt.
  Because of the slip the expenditure depends on absolute position: the evaluation protocol
  subtracts the first frame's root position first.

Output order per joint j: [horizontal, vertical, expenditure] at indices 3j, 3j+1, 3j+2.

Shape legend: T frames, J joints.
"""

from __future__ import annotations

import numpy as np

from ..motion import SMPL_FPS, check_fps, check_joints, up_axis

SLIDING_WINDOW = 2


def _window_mean(x: np.ndarray, valid: np.ndarray, frames: np.ndarray, w: int) -> np.ndarray:
    """Mean of ``x[k]`` over valid k in [i-w, i+w] for each i in ``frames``.

    ``x`` (T, ...) is zero where ``valid`` (T,) is false, so zero padding reproduces the bound
    checks of the reference loop exactly (sums of shifted slices, no cumulative-sum drift).
    """
    pad = [(w, w)] + [(0, 0)] * (x.ndim - 1)
    xp = np.pad(x, pad)
    vp = np.pad(valid.astype(np.float64), (w, w))
    total = np.zeros((len(frames),) + x.shape[1:])
    count = np.zeros(len(frames))
    for j in range(-w, w + 1):
        total += xp[frames + j + w]
        count += vp[frames + j + w]
    return total / count.reshape((-1,) + (1,) * (x.ndim - 1))


def kinetic_features(
    joints: np.ndarray, *, fps: float = SMPL_FPS, up: str = "y", corrected: bool = False,
) -> np.ndarray:
    """Kinetic feature vector of one motion.

    Parameters
    ----------
    joints : np.ndarray [shape=(T, J, 3)]
        Joint positions in metres, T >= 3 (the protocol passes root-zeroed joints at 60 fps).
    fps : float
        Frame rate; dt = 1 / fps (1/60 in the reference).
    up : {"y", "z"}
        Vertical axis; the other two are horizontal.
    corrected : bool
        Use (p[k] - p[k-1]) / dt for v1 in the expenditure instead of the reference's
        p[k] - p[k-1] / dt.

    Returns
    -------
    np.ndarray [shape=(3 J,)] float64
        [horizontal, vertical, expenditure] per joint.
    """
    p = check_joints(joints, min_frames=3, num_joints=None)
    dt = 1.0 / check_fps(fps)
    vert = up_axis(up)
    horiz = [a for a in range(3) if a != vert]
    n = p.shape[0]
    idx = np.arange(n)
    frames = np.arange(1, n)
    w = SLIDING_WINDOW

    # one-step differences d[k] = p[k] - p[k-1], valid for k >= 1
    d = np.zeros_like(p)
    d[1:] = p[1:] - p[:-1]
    vel = _window_mean(d, idx >= 1, frames, w) / dt  # (T-1, J, 3)
    horizontal = (vel[..., horiz] ** 2).sum(-1).mean(0)
    vertical = (vel[..., vert] ** 2).mean(0)

    # a[k] valid for 1 <= k <= T-2
    a = np.zeros_like(p)
    v2 = (p[2:] - p[1:-1]) / dt
    if corrected:
        v1 = (p[1:-1] - p[:-2]) / dt
    else:
        v1 = p[1:-1] - p[:-2] / dt  # reference precedence, kept on purpose (see module docstring)
    a[1:-1] = (v2 - v1) / dt
    acc = _window_mean(a, (idx >= 1) & (idx <= n - 2), frames, w)
    expenditure = np.linalg.norm(acc, axis=-1).mean(0)

    return np.stack([horizontal, vertical, expenditure], axis=-1).reshape(-1)
