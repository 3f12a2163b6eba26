"""Every motion source the package reads, as joint positions: the one place that knows them.

- a Dance-with-Melody sequence folder (``DANCE_<G>_<N>/`` with ``skeletons.json``);
- an AIST++ motion ``.pkl`` (the numpy-only unpickler; SMPL-model joints with J0, as in
  training);
- this package's dance ``.npz`` (the model-rate bones and root);
- a ``.bvh`` with the SMPL-24 joint names (unit inferred from the OFFSETs).

``seeds`` takes the first 2 s of any of them; ``danceanyway convert`` writes them out in the
export formats. :func:`source_bones` gives the rigid bones and pelvis path at any rate.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import DatasetError, MotionFormatError

SOURCE_KINDS = "a Dance-with-Melody sequence folder, an AIST++ motion .pkl, a danceanyway .npz or a .bvh"


@dataclass(frozen=True)
class SourceMotion:
    """A motion read from a file or folder.

    Attributes
    ----------
    name : str
        The file stem or folder name (``convert`` names its outputs after it).
    joints : np.ndarray [shape=(n, 24, 3)] metres, y up, at ``fps``
    fps : float
    music : Path or None
        The song the motion was danced to, when the source carries one (Dance with Melody).
    music_start : float
        Song time of frame 0, seconds.
    dwm : object or None
        The :class:`~danceanyway.data.dwm.DwmSequence` of a Dance-with-Melody folder.
    """

    name: str
    joints: np.ndarray
    fps: float
    music: Path | None = None
    music_start: float = 0.0
    dwm: object | None = None


def read_source(source: str | os.PathLike) -> SourceMotion:
    """Read any motion source (see the module docstring).

    Raises
    ------
    MotionFormatError
        Naming the path: missing, of an unknown kind, or malformed (a Dance-with-Melody folder's
        problems name the sequence).
    """
    path = Path(source)
    if path.is_dir():
        from .data.dwm import markers_to_joints, read_sequence

        try:
            seq = read_sequence(path)
        except DatasetError as exc:
            raise MotionFormatError(str(exc)) from None
        return SourceMotion(name=seq.name, joints=markers_to_joints(seq.markers), fps=25.0,
                            music=seq.audio, music_start=seq.music_start, dwm=seq)
    if not path.is_file():
        raise MotionFormatError(f"{path}: motion not found (expected {SOURCE_KINDS})")
    suffix = path.suffix.lower()
    readers = {".pkl": _read_aist_pkl, ".npz": _read_dance_npz, ".bvh": _read_bvh}
    if suffix not in readers:
        raise MotionFormatError(f"{path}: unknown motion format {path.suffix!r}; expected {SOURCE_KINDS}")
    joints, fps = readers[suffix](path)
    return SourceMotion(name=path.stem, joints=joints, fps=fps)


def source_bones(motion: SourceMotion, *, fps: int, floor: str = "constant"
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Unit bone directions and pelvis path at ``fps``: ``floor(n * fps / motion.fps)`` frames.

    Dance-with-Melody folders go through :func:`~danceanyway.data.dwm.sequence_bones` (its floor
    rule, ``floor``); other sources keep their heights.
    """
    from .skeleton import joints_to_bones
    from .upsample import resample_motion

    if motion.dwm is not None:
        from .data.dwm import sequence_bones

        return sequence_bones(motion.dwm, fps=fps, floor=floor)  # type: ignore[arg-type]
    bones, root = joints_to_bones(motion.joints)
    frames = max(1, int(math.floor(motion.joints.shape[0] * fps / motion.fps + 1e-9)))
    return resample_motion(bones, root, src_fps=motion.fps, dst_fps=fps, frames=frames)


def _read_aist_pkl(path: Path) -> tuple[np.ndarray, float]:
    """AIST++ ``motions/<seq>.pkl`` -> SMPL-model joints (pelvis at trans + J0), as in training."""
    from .data.aist import load_motion
    from .skeleton import forward_kinematics

    motion = load_motion(path)
    return forward_kinematics(motion.poses, motion.trans, add_j0=True), float(motion.fps)


def _read_dance_npz(path: Path) -> tuple[np.ndarray, float]:
    """This package's dance ``.npz``: joints from the model-rate bones and root."""
    from .export.npz import read_npz
    from .skeleton import bones_to_joints

    dance = read_npz(path)
    joints = bones_to_joints(dance["bones"].astype(np.float64), dance["root"].astype(np.float64))
    return joints, float(dance["metadata"]["model_fps"])


def _read_bvh(path: Path) -> tuple[np.ndarray, float]:
    """A BVH with the SMPL-24 joint names -> joint positions in metres at its frame rate.

    The file's unit is inferred from its OFFSETs against the SMPL rest offsets (centimetres
    in the files this package writes, but metres and inches exist in the wild).
    """
    from .export.bvh import bvh_forward_kinematics, read_bvh
    from .skeleton import JOINT_NAMES, REST_OFFSETS

    bvh = read_bvh(path)
    missing = [name for name in JOINT_NAMES if name not in bvh.names]
    if missing:
        raise MotionFormatError(
            f"{path}: BVH lacks SMPL-24 joints {missing[:5]}{'...' if len(missing) > 5 else ''}; "
            f"a seed BVH must use the joint names written by danceanyway's BVH export"
        )
    order = [bvh.names.index(name) for name in JOINT_NAMES]
    file_len = np.linalg.norm(np.asarray(bvh.offsets, dtype=np.float64)[order[1:]], axis=-1).sum()
    unit = file_len / np.linalg.norm(REST_OFFSETS[1:], axis=-1).sum()
    if not (np.isfinite(unit) and unit > 0) or bvh.frames.shape[0] == 0:
        raise MotionFormatError(f"{path}: BVH has no frames or zero-length OFFSETs")
    if not (np.isfinite(bvh.frame_time) and bvh.frame_time > 0):
        raise MotionFormatError(f"{path}: BVH Frame Time {bvh.frame_time!r} is not positive")
    joints = bvh_forward_kinematics(bvh)[:, order] / unit
    return joints, 1.0 / float(bvh.frame_time)
