"""Read motions for evaluation: every file in a folder becomes 24 SMPL joints in metres, y-up.

Formats (picked by suffix, then by the keys inside):

- ``.npz`` with ``joints`` (T, 24, 3): metres, y-up. A scalar ``fps`` entry, or the ``fps`` of
  the JSON ``metadata`` entry of this package's own dance npz, overrides the caller's frame rate.
- AIST++ motion ``.pkl`` (``smpl_poses``, ``smpl_trans``, ``smpl_scaling``): forward kinematics
  with SMPL semantics (pelvis = trans / scaling + J0), 60 fps.
- EDGE-style ``.pkl`` with ``full_pose`` (T, 24, 3) joints. EDGE stores its motions z-up; they are
  rotated back to y-up ((x, y, z) -> (x, z, -y)). EDGE itself generates at 30 fps: pass ``fps=30``.
- Bailando-style ``.pkl`` with ``pred_position`` (T, 72) joints, y-up.

Anything else raises :class:`MotionFormatError` naming the file. ``.pkl`` files are unpickled,
which runs code embedded in them: read only files you trust.

Shape legend: T frames, 24 joints.
"""

from __future__ import annotations

import json
import os
import pickle
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DatasetError, MotionFormatError

MOTION_SUFFIXES: tuple[str, ...] = (".npz", ".pkl")
AISTPP_FPS = 60.0


@dataclass(frozen=True)
class Motion:
    """One motion read from disk.

    Attributes
    ----------
    name : str
        File stem, used to pair predictions with music.
    path : Path
        The file it came from.
    joints : np.ndarray [shape=(T, 24, 3)]
        Joint positions, metres, y-up, float64.
    fps : float
        Frame rate of ``joints``.
    """

    name: str
    path: Path
    joints: np.ndarray
    fps: float


# ----------------------------------------------------------------------------- validation

def check_joints(
    joints: np.ndarray, *, name: str = "joints", min_frames: int = 2, num_joints: int | None = 24,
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
    try:
        arr = np.asarray(joints, dtype=np.float64)
    except (TypeError, ValueError):
        raise MotionFormatError(f"{name}: joint positions are not a numeric array") from None
    want_j = "J" if num_joints is None else str(num_joints)
    if arr.ndim != 3 or arr.shape[-1] != 3 or (num_joints is not None and arr.shape[1] != num_joints):
        raise MotionFormatError(
            f"{name}: joint positions have shape {tuple(arr.shape)}, expected (T, {want_j}, 3)"
        )
    if arr.shape[0] < min_frames:
        raise MotionFormatError(
            f"{name}: motion has {arr.shape[0]} frames, expected at least {min_frames}"
        )
    if not np.isfinite(arr).all():
        raise MotionFormatError(f"{name}: joint positions contain NaN or infinite values")
    return arr


def check_fps(fps: float, *, name: str = "fps") -> float:
    """Return ``fps`` as a float, or raise :class:`MotionFormatError` unless it is positive."""
    try:
        value = float(fps)
    except (TypeError, ValueError):
        raise MotionFormatError(f"{name}: frame rate {fps!r} is not a number") from None
    if not np.isfinite(value) or value <= 0:
        raise MotionFormatError(f"{name}: frame rate {fps!r}, expected a positive number")
    return value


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


# ----------------------------------------------------------------------------- readers

def _fps_from(data: dict, path: Path, default: float) -> float:
    if "fps" not in data:
        return default
    value = np.asarray(data["fps"])
    if value.size != 1:
        raise MotionFormatError(f"{path}: 'fps' entry has shape {value.shape}, expected a scalar")
    return check_fps(value.reshape(()).item(), name=f"{path}: 'fps'")


def _npz_metadata(value: np.ndarray, path: Path) -> dict:
    """This package's dance npz keeps its metadata as one JSON string (export/npz.py)."""
    try:
        meta = json.loads(str(value.reshape(()).item()))
    except (ValueError, TypeError):
        raise MotionFormatError(f"{path}: 'metadata' entry is not a JSON object") from None
    if not isinstance(meta, dict):
        raise MotionFormatError(f"{path}: 'metadata' entry is not a JSON object")
    return meta


def _read_npz(path: Path, fps: float) -> tuple[np.ndarray, float]:
    try:
        with np.load(path, allow_pickle=False) as data:
            if "joints" not in data.files:
                raise MotionFormatError(
                    f"{path}: npz has keys {sorted(data.files)}, expected 'joints' (T, 24, 3)"
                )
            joints = data["joints"]
            if "fps" in data.files:
                file_fps = _fps_from({"fps": data["fps"]}, path, fps)
            elif "metadata" in data.files:
                file_fps = _fps_from(_npz_metadata(data["metadata"], path), path, fps)
            else:
                file_fps = fps
    except MotionFormatError:
        raise
    except Exception as exc:  # zipfile/pickle/OS errors all mean the same thing to a user
        raise MotionFormatError(f"{path}: cannot read npz ({type(exc).__name__}: {exc})") from exc
    return joints, file_fps


def _aistpp_joints(data: dict, path: Path) -> np.ndarray:
    from ..skeleton import forward_kinematics

    poses = np.asarray(data["smpl_poses"], dtype=np.float64)
    trans = np.asarray(data["smpl_trans"], dtype=np.float64)
    scaling = np.asarray(data.get("smpl_scaling", 1.0), dtype=np.float64).reshape(-1)
    n = poses.shape[0] if poses.ndim >= 1 else 0
    if poses.ndim == 2 and poses.shape[1] == 72:
        poses = poses.reshape(n, 24, 3)
    if poses.ndim != 3 or poses.shape[1:] != (24, 3):
        raise MotionFormatError(
            f"{path}: smpl_poses has shape {tuple(np.shape(data['smpl_poses']))}, "
            "expected (N, 72) or (N, 24, 3)"
        )
    if trans.shape != (n, 3):
        raise MotionFormatError(
            f"{path}: smpl_trans has shape {tuple(trans.shape)}, expected ({n}, 3) to match smpl_poses"
        )
    if scaling.size != 1 or not np.isfinite(scaling[0]) or scaling[0] <= 0:
        raise MotionFormatError(
            f"{path}: smpl_scaling is {scaling.tolist()}, expected one positive number"
        )
    return forward_kinematics(poses, trans / scaling[0], add_j0=True)


def _edge_joints(data: dict) -> np.ndarray:
    full = np.asarray(data["full_pose"], dtype=np.float64)
    if full.ndim != 3 or full.shape[-1] != 3:
        return full  # check_joints reports the shape
    # EDGE is z-up (it rotated AIST++ by +90 deg about x: (x, y, z) -> (x, -z, y)); undo it
    return np.stack([full[..., 0], full[..., 2], -full[..., 1]], axis=-1)


def _read_pkl(path: Path, fps: float) -> tuple[np.ndarray, float]:
    try:
        with open(path, "rb") as fh:
            data = pickle.load(fh)
    except Exception as exc:
        raise MotionFormatError(f"{path}: cannot unpickle ({type(exc).__name__}: {exc})") from exc
    if not isinstance(data, dict):
        raise MotionFormatError(
            f"{path}: pickle holds a {type(data).__name__}, expected a dict of motion arrays"
        )
    keys = sorted(str(k) for k in data)
    if "full_pose" in data:
        return _edge_joints(data), _fps_from(data, path, fps)
    if "smpl_poses" in data and "smpl_trans" in data:
        return _aistpp_joints(data, path), _fps_from(data, path, AISTPP_FPS)
    if "pred_position" in data:
        pos = np.asarray(data["pred_position"], dtype=np.float64)
        if pos.ndim == 2 and pos.shape[1] == 72:
            pos = pos.reshape(-1, 24, 3)
        return pos, _fps_from(data, path, fps)
    if any(k.startswith("keypoints3d") for k in keys):
        raise MotionFormatError(
            f"{path}: this is an AIST++ keypoints3d file (COCO-17 keypoints), not a motion; "
            "use the motions/<seq>.pkl file (smpl_poses, smpl_trans, smpl_scaling)"
        )
    raise MotionFormatError(
        f"{path}: pickle has keys {keys}, expected AIST++ (smpl_poses, smpl_trans, smpl_scaling), "
        "EDGE (full_pose) or Bailando (pred_position)"
    )


def load_motion(path: str | os.PathLike, *, fps: float = 60.0) -> Motion:
    """Read one motion file as 24 joints in metres, y-up.

    Parameters
    ----------
    path : str or PathLike
        A ``.npz`` or ``.pkl`` file (see the module docstring for the layouts).
    fps : float
        Frame rate of files that do not state their own (npz without ``fps``, EDGE and Bailando
        pkl). AIST++ pkl files are 60 fps.

    Returns
    -------
    Motion
        ``joints`` (T, 24, 3) float64 with T >= 3, and the file's frame rate.
    """
    path = Path(path)
    fps = check_fps(fps)
    if not path.is_file():
        raise MotionFormatError(f"{path}: no such motion file")
    suffix = path.suffix.lower()
    if suffix == ".npz":
        joints, file_fps = _read_npz(path, fps)
    elif suffix == ".pkl":
        joints, file_fps = _read_pkl(path, fps)
    else:
        raise MotionFormatError(
            f"{path}: unsupported motion file type {path.suffix!r}, expected one of {list(MOTION_SUFFIXES)}"
        )
    # three frames: the kinetic acceleration window needs a frame on each side
    joints = check_joints(joints, name=str(path), min_frames=3)
    return Motion(name=path.stem, path=path, joints=joints, fps=file_fps)


def list_motion_files(folder: str | os.PathLike) -> list[Path]:
    """Every visible file in ``folder`` (not recursive), sorted by name.

    Raises :class:`DatasetError` if the folder is missing or holds no files. Hidden files
    (names starting with ".", e.g. temporary files of an atomic write) are skipped.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise DatasetError(f"{folder}: motion folder does not exist")
    files = sorted(p for p in folder.iterdir() if p.is_file() and not p.name.startswith("."))
    if not files:
        raise DatasetError(
            f"{folder}: motion folder is empty, expected {' or '.join(MOTION_SUFFIXES)} files"
        )
    return files


def load_motion_folder(folder: str | os.PathLike, *, fps: float = 60.0) -> list[Motion]:
    """Read every motion in ``folder`` (see :func:`load_motion`), sorted by file name."""
    return [load_motion(p, fps=fps) for p in list_motion_files(folder)]
