"""The motion type and the checks every reader and writer shares.

A :class:`Motion` is what any reader gives back: 24 SMPL joints in metres, y up, at the rate the
source was captured or written at, plus the rotations where the source has them and the song
where the source carries one. Everything that validates a motion array lives here, so a shape
or a frame rate is checked one way everywhere, and always with :class:`MotionFormatError`.

Shape legend: T frames, 24 joints, 23 bones.
"""

from __future__ import annotations

import math
import stat
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from ..errors import ConfigError, MotionFormatError
from ..skeleton import NUM_JOINTS, forward_kinematics, joints_to_bones


@dataclass(frozen=True, eq=False)
class Motion:
    """One motion, read from any source the package knows (:func:`danceanyway.motion.read_motion`).

    Give either ``positions`` or ``rotations`` with ``trans``; ``joints`` is the one the other
    code uses.

    Attributes
    ----------
    name : str
        File stem or folder name; pairs predictions with music and names converted outputs.
    fps : float
        Frame rate of every per-frame array.
    positions : np.ndarray [shape=(T, 24, 3)] or None
        Joint positions, metres, y up, when the source stores positions.
    rotations : np.ndarray [shape=(T, 24, 3)] or None
        Local axis-angle rotations (joint 0 the global orientation), when the source has them.
    trans : np.ndarray [shape=(T, 3)] or None
        SMPL translation in metres without the model's J0, given with ``rotations``.
    path : Path or None
        The file or folder it came from.
    music : Path or None
        The song it was danced to, when the source carries one (Dance with Melody).
    music_start : float
        Song time of frame 0, seconds.
    source : object or None
        The format's own record (a Dance-with-Melody sequence, a dance npz's arrays).
    kind : str
        The name of the format that read it (``"npz"``, ``"dwm"``, ...), set by ``read_motion``.
    """

    name: str
    fps: float
    positions: np.ndarray | None = None
    rotations: np.ndarray | None = None
    trans: np.ndarray | None = None
    path: Path | None = None
    music: Path | None = None
    music_start: float = 0.0
    source: Any = field(default=None, repr=False)
    kind: str = ""

    @cached_property
    def joints(self) -> np.ndarray:
        """(T, 24, 3) float64 joint positions; SMPL-model joints (pelvis at trans + J0) for poses."""
        if self.positions is not None:
            return self.positions
        return forward_kinematics(self.rotations, self.trans, add_j0=True)

    @property
    def n_frames(self) -> int:
        return int((self.positions if self.positions is not None else self.rotations).shape[0])

    @property
    def bones(self) -> np.ndarray:
        """(T, 23, 3) unit bone directions at ``fps``."""
        return joints_to_bones(self.joints)[0]

    @property
    def root(self) -> np.ndarray:
        """(T, 3) pelvis positions, metres."""
        return self.joints[:, 0]


class Exportable(Protocol):
    """What the writers of :mod:`danceanyway.motion.formats` take: a generated dance, or any motion
    brought to the same fields (``danceanyway.dance.Dance``)."""

    joints: np.ndarray  # (m, 24, 3) at fps
    fps: int
    bones: np.ndarray  # (n, 23, 3) rigid unit directions at model_fps
    root: np.ndarray  # (n, 3) at model_fps
    model_fps: int
    beat_times: np.ndarray
    rotations: np.ndarray  # (m, 24, 3) at fps
    metadata: dict[str, Any]


# ----------------------------------------------------------------------------- validation

def check_joints(
    joints: np.ndarray, *, name: str = "joints", min_frames: int = 2, num_joints: int | None = NUM_JOINTS,
) -> np.ndarray:
    """Return ``joints`` as a float64 (T, J, 3) array or raise :class:`MotionFormatError`.

    Parameters
    ----------
    joints : np.ndarray [shape=(T, J, 3)]
        Joint positions in metres.
    name : str
        What to call the array in the error message (a file name or an argument name).
    min_frames : int
        The fewest frames the caller can work with.
    num_joints : int or None
        Required J; ``None`` accepts any.
    """
    want_j = "J" if num_joints is None else str(num_joints)
    return check_array(joints, name=name, what="joint positions", shape=(None, num_joints, 3),
                       expected=f"(T, {want_j}, 3)", min_rows=min_frames, rows="motion has {n} frames")


def check_array(value: Any, *, name: str, what: str, shape: tuple[int | None, ...], expected: str,
                min_rows: int = 0, rows: str = "{n} rows") -> np.ndarray:
    """``value`` as a finite float64 array of ``shape`` (None: any length) with >= ``min_rows`` rows.

    Raises :class:`MotionFormatError` naming ``name``: not numeric, not of ``shape`` (``expected``
    words it), too few rows (``rows`` words it, ``{n}`` the count) or NaN / inf. ``what`` is
    the array's name in the messages; a plural ("joint positions") takes plural verbs.
    """
    arr = _numeric(value, name=name, what=what)
    has, contains = ("have", "contain") if what.endswith("s") else ("has", "contains")
    if arr.ndim != len(shape) or any(want is not None and got != want for got, want in zip(arr.shape, shape)):
        raise MotionFormatError(f"{name}: {what} {has} shape {tuple(arr.shape)}, expected {expected}")
    if arr.shape[0] < min_rows:
        raise MotionFormatError(f"{name}: {rows.format(n=arr.shape[0])}, expected at least {min_rows}")
    if not np.isfinite(arr).all():
        raise MotionFormatError(f"{name}: {what} {contains} NaN or infinite values")
    return arr


def check_rotations(rotations: np.ndarray, root: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """float64 ``rotations`` (n, 24, 3) and ``root`` (n, 3), n >= 1, finite; else MotionFormatError."""
    rotations = _numeric(rotations, name="rotations", what="rotations")
    root = _numeric(root, name="root", what="root positions")
    if rotations.ndim != 3 or rotations.shape[1:] != (NUM_JOINTS, 3):
        raise MotionFormatError(f"rotations: expected shape (n, 24, 3), got {tuple(rotations.shape)}")
    if root.shape != (rotations.shape[0], 3):
        raise MotionFormatError(
            f"root: expected shape ({rotations.shape[0]}, 3) to match rotations, got {tuple(root.shape)}"
        )
    if rotations.shape[0] == 0:
        raise MotionFormatError("rotations: expected at least one frame, got 0")
    for label, arr in (("rotations", rotations), ("root", root)):
        if not np.all(np.isfinite(arr)):
            raise MotionFormatError(f"{label}: contains NaN or infinite values")
    return rotations, root


#: Frame rates a motion may declare: from 1 fps (slower is not motion capture) to 1000 fps (the
#: fastest optical capture); anything else would make resampling allocate by the gigabyte.
MOTION_FPS_RANGE = (1.0, 1000.0)


def check_fps(fps: float, *, name: str = "fps") -> float:
    """Return ``fps`` as a float, or raise :class:`MotionFormatError` unless it lies in
    :data:`MOTION_FPS_RANGE`."""
    value = _positive(fps, name=name, error=MotionFormatError,
                      not_number="{name}: frame rate {value!r} is not a number",
                      not_positive="{name}: frame rate {value!r}, expected a positive number")
    lo, hi = MOTION_FPS_RANGE
    if not lo <= value <= hi:
        raise MotionFormatError(f"{name}: frame rate {value:g} fps, expected {lo:g} to {hi:g} fps")
    return value


def check_regular_file(path: Path, *, limit: int, what: str) -> int:
    """``path``'s size in bytes, after checking that it is a regular file of at most ``limit``
    bytes: a device (``/dev/zero``), a pipe (which would block) or a folder is refused before
    it is opened, and so is a file larger than any real one of its kind.

    Raises FileNotFoundError when it is missing (each reader words that itself), else
    :class:`MotionFormatError`.
    """
    info = path.stat()
    if not stat.S_ISREG(info.st_mode):
        raise MotionFormatError(f"{path}: not a regular file (a folder, device or pipe), expected a {what}")
    if info.st_size > limit:
        raise MotionFormatError(f"{path}: {info.st_size / 2**20:.0f} MiB, more than the {limit / 2**20:.0f} MiB "
                                f"of any real {what}")
    return info.st_size


def check_positive(value: float, *, name: str) -> float:
    """``value`` as a float; :class:`ConfigError` naming ``name`` unless positive and finite."""
    return _positive(value, name=name, error=ConfigError,
                     not_number="{name}: expected a positive number, got {value!r}",
                     not_positive="{name}: expected a positive finite number, got {value!r}")


def _positive(value: Any, *, name: str, error: type[Exception], not_number: str, not_positive: str) -> float:
    if isinstance(value, (str, bytes, bool)) or value is None:
        raise error(not_number.format(name=name, value=value))
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise error(not_number.format(name=name, value=value)) from None
    if not math.isfinite(number) or number <= 0:
        raise error(not_positive.format(name=name, value=value))
    return number


def as_finite(value: Any, *, name: str, what: str) -> np.ndarray:
    """``value`` as a float64 array; :class:`MotionFormatError` naming ``name`` if it is not numeric
    or holds NaN / inf."""
    arr = _numeric(value, name=name, what=what)
    if not np.all(np.isfinite(arr)):
        bad = int(np.size(arr) - np.count_nonzero(np.isfinite(arr)))
        raise MotionFormatError(f"{name}: {what} has {bad} non-finite values (NaN or inf)")
    return arr


#: The largest rotation angle read, in radians (a real one is at most pi, an unwrapped Euler
#: channel a few turns): beyond it sines lose every digit and FK overflows into NaN warnings.
MAX_ANGLE = 1e4


def check_angles(angles: np.ndarray, *, name: str, what: str, degrees: bool = False) -> np.ndarray:
    """``angles`` (finite floats) unless one exceeds :data:`MAX_ANGLE` (radians, or its degrees):
    :class:`MotionFormatError` naming ``name``, before any trigonometry warns."""
    limit = np.degrees(MAX_ANGLE) if degrees else MAX_ANGLE
    worst = float(np.max(np.abs(angles))) if np.size(angles) else 0.0
    if worst > limit:
        unit = "degrees" if degrees else "radians"
        raise MotionFormatError(f"{name}: {what} reach {worst:.3g} {unit}; no rotation is beyond {limit:.3g} "
                                f"{unit} (not a motion file's angles)")
    return angles


def _numeric(value: Any, *, name: str, what: str) -> np.ndarray:
    if np.iscomplexobj(value):  # numpy would drop the imaginary part with a ComplexWarning
        raise MotionFormatError(f"{name}: {what} {'are' if what.endswith('s') else 'is'} complex numbers, "
                                f"expected real ones")
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise MotionFormatError(f"{name}: {what} {'are' if what.endswith('s') else 'is'} not a numeric array") from None
    return arr


def up_axis(up: str) -> int:
    """Index of the vertical axis: ``"y"`` -> 1, ``"z"`` -> 2."""
    if up == "y":
        return 1
    if up == "z":
        return 2
    raise MotionFormatError(f"up: axis {up!r}, expected 'y' or 'z'")


# ----------------------------------------------------------------------------- resampling

def resample_joints(joints: np.ndarray, *, src_fps: float, dst_fps: float) -> np.ndarray:
    """Linearly interpolate joint positions from ``src_fps`` to ``dst_fps``.

    Output frame k is at time k / dst_fps, for every k whose time lies within the input
    (the last input frame is at (T-1) / src_fps).

    Parameters
    ----------
    joints : np.ndarray [shape=(T, J, 3)]
    src_fps, dst_fps : float
        Input and output frame rates.

    Returns
    -------
    np.ndarray [shape=(T', J, 3)]
        ``T' = floor((T-1) * dst_fps / src_fps) + 1``; the input itself when the rates agree.
    """
    src_fps = check_fps(src_fps, name="src_fps")
    dst_fps = check_fps(dst_fps, name="dst_fps")
    joints = np.asarray(joints, dtype=np.float64)
    if src_fps == dst_fps:
        return joints
    n_in = joints.shape[0]
    # the small epsilon keeps an exact final frame (e.g. 10 -> 60 fps) from being lost to rounding
    n_out = int(np.floor((n_in - 1) * dst_fps / src_fps + 1e-9)) + 1
    pos = np.arange(n_out) * (src_fps / dst_fps)
    lo = np.clip(np.floor(pos).astype(np.int64), 0, n_in - 1)
    hi = np.minimum(lo + 1, n_in - 1)
    w = (pos - lo)[:, None, None]
    return joints[lo] * (1.0 - w) + joints[hi] * w
