"""AIST++ / SMPL motion pickle export.

Writes the dict layout of AIST++ ``motions/<seq>.pkl`` so tools built for AIST++ (its API,
Bailando/EDGE loaders, SMPL mesh renderers) read our dances unchanged:

- ``smpl_poses`` (n, 72) float32: local axis-angle rotations, 24 joints x 3, SMPL order;
- ``smpl_trans`` (n, 3) float32: SMPL translation in fitted units;
- ``smpl_scaling`` (1,) float32;
- ``smpl_loss`` float: unused by readers, 0.0.

SMPL semantics (the J0 convention): the real SMPL model places the pelvis at
``smpl_trans / smpl_scaling + SMPL_J0``, so ``smpl_trans = (root - SMPL_J0) * smpl_scaling``
for pelvis positions ``root`` in metres. Reading back with
``forward_kinematics(poses, smpl_trans / smpl_scaling, add_j0=True)`` gives the same joints.
"""

from __future__ import annotations

import os
import pickle
from pathlib import Path

import numpy as np

from ._checks import check_motion, check_positive
from ..io import atomic_write_bytes, check_writable
from ..skeleton import NUM_JOINTS, SMPL_J0

# Protocol 4 is readable by every Python 3.4+ (the AIST++ API and older research code).
_PICKLE_PROTOCOL = 4


def write_aist_pkl(
    path: str | os.PathLike,
    *,
    rotations: np.ndarray,
    root: np.ndarray,
    scaling: float = 1.0,
    overwrite: bool = False,
) -> Path:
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

    Returns
    -------
    path : Path
    """
    path = check_writable(path, overwrite=overwrite)
    rotations, root = check_motion(rotations, root)
    scaling = check_positive(scaling, name="scaling")

    payload = {
        "smpl_poses": rotations.reshape(len(rotations), NUM_JOINTS * 3).astype(np.float32),
        "smpl_trans": ((root - SMPL_J0) * scaling).astype(np.float32),
        "smpl_scaling": np.array([scaling], dtype=np.float32),
        "smpl_loss": 0.0,
    }
    return atomic_write_bytes(path, pickle.dumps(payload, protocol=_PICKLE_PROTOCOL))
