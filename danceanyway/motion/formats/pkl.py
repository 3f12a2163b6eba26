"""Motion pickles: AIST++ ``motions/<seq>.pkl`` (read and written), EDGE and Bailando (read).

Layouts read (by the keys inside):

- AIST++: ``smpl_poses`` (n, 72) or (n, 24, 3) local axis-angle, ``smpl_trans`` (n, 3) in fitted
  units, ``smpl_scaling`` (1,), ``smpl_loss`` (ignored); 60 fps. Joints by SMPL forward
  kinematics with the model's J0 (pelvis = trans / scaling + J0), as the published metric
  features were computed.
- EDGE: ``full_pose`` (n, 24, 3) joints, z up; rotated back to y up ((x, y, z) -> (x, z, -y)).
  EDGE generates at 30 fps: the caller's ``fps`` (or an ``fps`` entry) gives the rate.
- Bailando: ``pred_position`` (n, 72) joints, y up, at the caller's ``fps``.

Every pickle goes through :mod:`danceanyway.motion.safe_pickle`: numpy data only, no code runs.

The writer produces the AIST++ layout so tools built for AIST++ (its API, Bailando/EDGE loaders,
SMPL mesh renderers) read our dances unchanged. ``smpl_poses`` and ``smpl_trans`` are float32,
``smpl_loss`` is 0.0, and ``smpl_trans = (root - SMPL_J0) * smpl_scaling`` for pelvis positions
``root`` in metres (the J0 convention). AIST++ pickles carry no frame rate and every SMPL tool
reads them as 60 fps, so a dance is always written at 60 fps, whatever its output rate.
"""

from __future__ import annotations

import os
import pickle
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import ConfigError, MotionFormatError
from ...io import atomic_path, check_writable
from ...skeleton import NUM_JOINTS, SMPL_FPS, SMPL_J0
from ...upsample import output_motion
from ..core import Exportable, Motion, as_finite, check_angles, check_fps, check_positive, check_rotations
from ..safe_pickle import read_pickle
from . import MotionFormat

# Protocol 4 is readable by every Python 3.4+ (the AIST++ API and older research code).
_PICKLE_PROTOCOL = 4
AIST_KEYS = ("smpl_poses", "smpl_trans", "smpl_scaling")


def read(path: Path, fps: float | None) -> Motion:
    """Read an AIST++, EDGE or Bailando pickle (module docstring); MotionFormatError naming it."""
    data = read_pickle(path)
    if not isinstance(data, dict):
        raise MotionFormatError(
            f"{path}: pickle holds a {type(data).__name__}, expected a dict of motion arrays"
        )
    keys = sorted(str(k) for k in data)
    _refuse_keypoints(path, keys)
    if "full_pose" in data:
        return _edge(path, data, fps)
    if "smpl_poses" in data or "smpl_trans" in data:
        return read_aist(path, data)
    if "pred_position" in data:
        pos = as_finite(data["pred_position"], name=str(path), what="pred_position")
        if pos.ndim == 2 and pos.shape[1] == NUM_JOINTS * 3:
            pos = pos.reshape(-1, NUM_JOINTS, 3)
        return Motion(name=path.stem, fps=_rate(data, path, fps), positions=pos, path=path)
    raise MotionFormatError(
        f"{path}: pickle has keys {keys}, expected AIST++ (smpl_poses, smpl_trans, smpl_scaling), "
        "EDGE (full_pose) or Bailando (pred_position)"
    )


def read_aist(path: Path, data: Any = None) -> Motion:
    """An AIST++ motion pickle as a :class:`Motion` with ``rotations`` and ``trans``, 60 fps.

    ``trans`` is ``smpl_trans / smpl_scaling`` (metres, without J0).
    """
    path = Path(path)
    if data is None:
        data = read_pickle(path, what="AIST++ motion pickle")
    if not isinstance(data, dict):
        raise MotionFormatError(f"{path}: expected a dict with smpl_poses, smpl_trans, smpl_scaling, "
                                f"got {type(data).__name__}")
    _refuse_keypoints(path, [str(k) for k in data])
    missing = [k for k in AIST_KEYS if k not in data]
    if missing:
        raise MotionFormatError(
            f"{path}: missing keys {missing}; an AIST++ motion file has "
            f"smpl_poses, smpl_trans, smpl_scaling (found {sorted(map(str, data))})"
        )
    poses = check_angles(as_finite(data["smpl_poses"], name=str(path), what="smpl_poses"),
                         name=str(path), what="smpl_poses (axis-angle)")
    trans = as_finite(data["smpl_trans"], name=str(path), what="smpl_trans")
    scaling = as_finite(data["smpl_scaling"], name=str(path), what="smpl_scaling").reshape(-1)
    if poses.ndim == 2 and poses.shape[1] == NUM_JOINTS * 3:
        poses = poses.reshape(-1, NUM_JOINTS, 3)
    if poses.ndim != 3 or poses.shape[1:] != (NUM_JOINTS, 3) or poses.shape[0] == 0:
        raise MotionFormatError(f"{path}: smpl_poses has shape {poses.shape}, "
                                f"expected (n, 72) or (n, 24, 3) with n >= 1")
    if trans.shape != (poses.shape[0], 3):
        raise MotionFormatError(f"{path}: smpl_trans has shape {trans.shape}, expected ({poses.shape[0]}, 3) "
                                f"to match smpl_poses' {poses.shape[0]} frames")
    if scaling.size != 1 or not scaling[0] > 0:
        raise MotionFormatError(f"{path}: smpl_scaling is {scaling.tolist()}, expected one positive number")
    return Motion(name=path.stem, fps=SMPL_FPS, rotations=poses, trans=trans / float(scaling[0]),
                  path=path, source={"scaling": float(scaling[0])})


def _refuse_keypoints(path: Path, keys: list[str]) -> None:
    if any(k.startswith("keypoints3d") for k in keys):
        raise MotionFormatError(
            f"{path}: this is an AIST++ keypoints3d file (COCO-17 keypoints), not a motion file; "
            "use the motions/<seq>.pkl file (smpl_poses, smpl_trans, smpl_scaling)"
        )


def _edge(path: Path, data: dict, fps: float | None) -> Motion:
    full = as_finite(data["full_pose"], name=str(path), what="full_pose")
    if full.ndim == 3 and full.shape[-1] == 3:
        # EDGE is z-up (it rotated AIST++ by +90 deg about x: (x, y, z) -> (x, -z, y)); undo it
        full = np.stack([full[..., 0], full[..., 2], -full[..., 1]], axis=-1)
    return Motion(name=path.stem, fps=_rate(data, path, fps), positions=full, path=path)


def _rate(data: dict, path: Path, fps: float | None) -> float:
    """The pickle's own ``fps`` entry, else the caller's rate (EDGE and Bailando store none)."""
    if "fps" in data:
        value = np.asarray(data["fps"])
        if value.size != 1:
            raise MotionFormatError(f"{path}: 'fps' entry has shape {value.shape}, expected a scalar")
        return check_fps(value.reshape(()).item(), name=f"{path}: 'fps'")
    if fps is None:
        raise MotionFormatError(f"{path}: this pickle stores no frame rate; give one (--fps)")
    return fps


def write_aist_pkl(path: str | os.PathLike, *, rotations: np.ndarray, root: np.ndarray,
                   scaling: float = 1.0, overwrite: bool = False) -> Path:
    """Write motion as an AIST++ ``motions/*.pkl`` dict (atomically).

    Parameters
    ----------
    path : str or PathLike
        Destination ``.pkl`` file.
    rotations : np.ndarray [shape=(n, 24, 3)]
        Local axis-angle rotations, SMPL joint order.
    root : np.ndarray [shape=(n, 3)]
        Pelvis positions in metres.
    scaling : float
        ``smpl_scaling``: file translation units per metre (AIST++ files carry ~90).
    overwrite : bool
        Replace an existing file instead of raising :class:`OutputExistsError`.
    """
    path = check_writable(path, overwrite=overwrite)
    data = aist_pkl_bytes(rotations=rotations, root=root, scaling=scaling)
    with atomic_path(path, overwrite=overwrite) as tmp:
        tmp.write_bytes(data)
    return path


def aist_pkl_bytes(*, rotations: np.ndarray, root: np.ndarray, scaling: float = 1.0) -> bytes:
    """The AIST++ pickle of a motion (see :func:`write_aist_pkl`)."""
    rotations, root = check_rotations(rotations, root)
    scaling = check_positive(scaling, name="scaling")
    payload = {
        "smpl_poses": rotations.reshape(len(rotations), NUM_JOINTS * 3).astype(np.float32),
        "smpl_trans": ((root - SMPL_J0) * scaling).astype(np.float32),
        "smpl_scaling": np.array([scaling], dtype=np.float32),
        "smpl_loss": 0.0,
    }
    return pickle.dumps(payload, protocol=_PICKLE_PROTOCOL)


def write(path: Path, dance: Exportable) -> None:
    """A dance as an AIST++ pickle at 60 fps (re-upsampled from the model rate if needed),
    written to ``path`` directly."""
    rotations, root = dance.rotations, dance.joints[:, 0]
    if dance.fps != SMPL_FPS:
        if SMPL_FPS % dance.model_fps:
            raise ConfigError(f"{path}: model rate {dance.model_fps} fps does not divide {SMPL_FPS} fps")
        joints, rotations = output_motion(np.asarray(dance.bones, dtype=np.float64),
                                          np.asarray(dance.root, dtype=np.float64),
                                          factor=SMPL_FPS // dance.model_fps, model_fps=dance.model_fps)
        root = joints[:, 0]
    path.write_bytes(aist_pkl_bytes(rotations=rotations, root=root))


FORMAT = MotionFormat(name="pkl", suffixes=(".pkl",), read=read, write=write,
                      describe="a .pkl (AIST++, EDGE or Bailando)")
