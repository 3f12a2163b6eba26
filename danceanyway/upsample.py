"""Frame-rate conversion of dances from the model rate (10 fps) to 30 or 60 fps.

Shape legend: n frames at the model rate, m = n * factor frames at the output rate, k = 23 bones.

Joint positions are never interpolated: a straight line between two positions of a hand
shortens the forearm mid-swing. Instead each bone *direction* is slerped on the unit sphere
and the skeleton is rebuilt with its fixed bone lengths, so every output frame has exactly
the rest bone lengths. The root (pelvis) is a free point and is interpolated on its own.

Output frame ``i`` is at time ``i / factor`` in model frames, so output frame ``factor * t``
is model frame ``t`` unchanged. ``m = n * factor`` keeps the duration (``n / model_fps``
seconds); the ``factor - 1`` frames after the last model frame hold that last frame.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline

from .errors import ConfigError
from .skeleton import bones_to_joints, bones_to_rotations, rigidify, slerp_directions



def upsample_factor(*, model_fps: int, fps: int) -> int:
    """Integer ratio ``fps / model_fps``; :class:`ConfigError` if ``fps`` is not a multiple."""
    if not isinstance(fps, (int, np.integer)) or isinstance(fps, bool) or fps <= 0 or fps % model_fps:
        raise ConfigError(
            f"fps={fps!r}: expected a positive multiple of the model rate {model_fps} fps "
            f"(e.g. {model_fps}, {3 * model_fps}, {6 * model_fps})"
        )
    return int(fps // model_fps)


def _positions(n: int, factor: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Left frame, right frame and weight of every output frame (held past the last frame)."""
    t = np.minimum(np.arange(n * factor) / factor, n - 1)
    lo = np.floor(t).astype(np.int64)
    hi = np.minimum(lo + 1, n - 1)
    return lo, hi, t - lo


def upsample_bones(bones: np.ndarray, *, factor: int) -> np.ndarray:
    """Slerp unit bone directions to ``factor`` times the frame rate.

    Parameters
    ----------
    bones : np.ndarray [shape=(n, k, 3)]
        Unit bone directions at the model rate.
    factor : int
        Output frames per model frame (1, 3, 6 ...).

    Returns
    -------
    np.ndarray [shape=(n * factor, k, 3)]
        Unit directions; frame ``factor * t`` equals ``bones[t]``.
    """

    bones = np.asarray(bones, dtype=np.float64)
    if factor == 1:
        return bones.copy()
    n = bones.shape[0]
    lo, hi, w = _positions(n, factor)
    weights = np.broadcast_to(w[:, None], (len(w), bones.shape[1]))
    out = slerp_directions(bones[lo], bones[hi], np.ascontiguousarray(weights))
    exact = w == 0  # pass model frames through bit-exactly, not via slerp round-off
    out[exact] = bones[lo[exact]]
    return out


def upsample_root(root: np.ndarray, *, factor: int, method: str = "cubic") -> np.ndarray:
    """Interpolate the root trajectory to ``factor`` times the frame rate.

    Parameters
    ----------
    root : np.ndarray [shape=(n, 3)]
        Pelvis positions at the model rate, metres.
    factor : int
        Output frames per model frame.
    method : {"cubic", "linear"}
        ``"cubic"`` is a C2 cubic spline through the model frames (smooth velocity, no kinks at
        the model frames); ``"linear"`` is piecewise linear. Both pass through the model frames.

    Returns
    -------
    np.ndarray [shape=(n * factor, 3)]
    """
    if method not in ("cubic", "linear"):
        raise ConfigError(f"method={method!r}: expected 'cubic' or 'linear'")
    root = np.asarray(root, dtype=np.float64)
    if factor == 1:
        return root.copy()
    n = root.shape[0]
    lo, hi, w = _positions(n, factor)
    if method == "linear" or n < 3:
        out = root[lo] * (1.0 - w[:, None]) + root[hi] * w[:, None]
    else:

        t = np.minimum(np.arange(n * factor) / factor, n - 1)
        out = CubicSpline(np.arange(n), root, axis=0)(t)
    exact = w == 0
    out[exact] = root[lo[exact]]
    return out


def resample_motion(bones: np.ndarray, root: np.ndarray, *, src_fps: float, dst_fps: float,
                    frames: int) -> tuple[np.ndarray, np.ndarray]:
    """Resample a motion between any two rates (e.g. a 25 fps capture to the 10 fps model rate).

    Output frame ``i`` is at time ``i / dst_fps``: bone directions are slerped between the two
    source frames around it and the root is interpolated linearly (positions of a free point;
    a spline would overshoot on capture noise). Times past the last source frame hold it.

    Returns
    -------
    bones : np.ndarray [shape=(frames, k, 3)] unit directions
    root : np.ndarray [shape=(frames, 3)]
    """

    bones = np.asarray(bones, dtype=np.float64)
    root = np.asarray(root, dtype=np.float64)
    n = bones.shape[0]
    t = np.minimum(np.arange(int(frames)) * (float(src_fps) / float(dst_fps)), n - 1)
    lo = np.floor(t + 1e-9).astype(np.int64)
    hi = np.minimum(lo + 1, n - 1)
    w = np.clip(t - lo, 0.0, 1.0)
    weights = np.ascontiguousarray(np.broadcast_to(w[:, None], (len(w), bones.shape[1])))
    out_bones = slerp_directions(bones[lo], bones[hi], weights)
    exact = w < 1e-9
    out_bones[exact] = bones[lo[exact]]
    out_root = root[lo] * (1.0 - w[:, None]) + root[hi] * w[:, None]
    return out_bones, out_root


def lift_above_floor(bones: np.ndarray, root: np.ndarray) -> np.ndarray:
    """Raise every frame whose lowest joint is below y = 0 just enough to touch the floor.

    A post-process: the trajectory predictor knows nothing about the floor and the rebuilt
    skeleton can dip below it. Frames already above the floor are left alone (jumps stay jumps).
    ``bones`` (n, 23, 3), ``root`` (n, 3) -> root (n, 3).
    """
    lowest = bones_to_joints(bones, root)[..., 1].min(axis=-1)
    out = np.array(root, dtype=np.float64)
    out[:, 1] += np.maximum(0.0, -lowest)
    return out


def output_motion(bones: np.ndarray, root: np.ndarray, *, factor: int, model_fps: int,
                  ground: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Model-rate rigid bones + root -> (joints, local rotations) at ``factor`` x the rate.

    Directions are slerped and the root spline-interpolated (bone lengths stay exact), the
    result is rigidified, and then grounded at the output rate (``ground.ground_motion``: feet
    on the floor, planted feet held, the pelvis height from the legs), so every export agrees.

    Parameters
    ----------
    bones : np.ndarray [shape=(n, 23, 3)] rigid unit bone directions at the model rate.
    root : np.ndarray [shape=(n, 3)] pelvis positions at the model rate, metres.
    factor : int
        Output frames per model frame.
    model_fps : int
        The model rate (the output rate is ``factor * model_fps``).
    ground : bool
        Ground the motion (every dance does); ``False`` gives the networks' motion as it was
        before grounding, lifted above the floor (for before/after figures).

    Returns
    -------
    joints : np.ndarray [shape=(n * factor, 24, 3)]
    rotations : np.ndarray [shape=(n * factor, 24, 3)] local axis-angle.
    """
    from .ground import ground_motion

    if factor == 1:
        bones_out, root_out = bones, root
    else:
        bones_out = _frame_by_frame(rigidify, upsample_bones(bones, factor=factor))
        root_out = upsample_root(root, factor=factor)
    if ground:
        bones_out, root_out = ground_motion(bones, root, fps=model_fps, factor=factor, fine=(bones_out, root_out))
    else:
        root_out = lift_above_floor(bones_out, root_out)
    return bones_to_joints(bones_out, root_out), _frame_by_frame(bones_to_rotations, bones_out)


#: Frames per slice of the per-frame steps: their temporaries (3x3 matrices, SVDs) would be
#: gigabytes for an hour at 30 fps.
FRAME_CHUNK = 6000


def _frame_by_frame(step: Any, bones: np.ndarray) -> np.ndarray:
    """``step(bones)`` for a step that treats every frame on its own, a slice at a time."""
    if len(bones) <= FRAME_CHUNK:
        return step(bones)
    return np.concatenate([step(bones[i:i + FRAME_CHUNK]) for i in range(0, len(bones), FRAME_CHUNK)])
