"""Input checks shared by the motion writers (BVH, AIST++ pkl)."""

from __future__ import annotations

import math

import numpy as np

from ..errors import ConfigError, MotionFormatError
from ..skeleton import NUM_JOINTS


def check_positive(value: float, *, name: str) -> float:
    """``value`` as a float; :class:`ConfigError` naming ``name`` unless positive and finite."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}: expected a positive number, got {value!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise ConfigError(f"{name}: expected a positive finite number, got {value!r}")
    return v


def check_motion(rotations: np.ndarray, root: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """float64 ``rotations`` (n, 24, 3) and ``root`` (n, 3), n >= 1, finite; else MotionFormatError."""
    rotations = np.asarray(rotations, dtype=np.float64)
    root = np.asarray(root, dtype=np.float64)
    if rotations.ndim != 3 or rotations.shape[1:] != (NUM_JOINTS, 3):
        raise MotionFormatError(f"rotations: expected shape (n, 24, 3), got {tuple(rotations.shape)}")
    if root.shape != (rotations.shape[0], 3):
        raise MotionFormatError(
            f"root: expected shape ({rotations.shape[0]}, 3) to match rotations, got {tuple(root.shape)}"
        )
    if rotations.shape[0] == 0:
        raise MotionFormatError("rotations: expected at least one frame, got 0")
    for name, arr in (("rotations", rotations), ("root", root)):
        if not np.all(np.isfinite(arr)):
            raise MotionFormatError(f"{name}: contains NaN or infinite values")
    return rotations, root
