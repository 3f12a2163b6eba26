"""SMPL-24 skeleton: joint names, parents, rest offsets (REFERENCE §2). numpy only.

Shape legend: n frames, j = 24 joints, k = 23 bones. Bone ``k`` goes from ``PARENTS[k + 1]`` to
joint ``k + 1`` (bones are indexed by their child joint minus one). Units: metres, y-up,
+x is the body's left, +z forward.
"""

from __future__ import annotations

import numpy as np

JOINT_NAMES: tuple[str, ...] = (
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2",
    "left_ankle", "right_ankle", "spine3", "left_foot", "right_foot", "neck", "left_collar",
    "right_collar", "head", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
    "left_wrist", "right_wrist", "left_hand", "right_hand",
)
NUM_JOINTS = 24
NUM_BONES = NUM_JOINTS - 1
JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(JOINT_NAMES)}

PARENTS: tuple[int, ...] = (
    -1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21,
)

# Rest offset of each joint from its parent (SMPL male, zero shape), metres.
REST_OFFSETS = np.array([
    [0.0, 0.0, 0.0],
    [0.05858135, -0.08228004, -0.01766408],
    [-0.06030973, -0.09051332, -0.01354254],
    [0.00443945, 0.12440352, -0.03838522],
    [0.04345142, -0.38646945, 0.008037],
    [-0.04325663, -0.38368791, -0.00484304],
    [0.00448844, 0.1379564, 0.02682033],
    [-0.01479032, -0.42687458, -0.037428],
    [0.01905555, -0.4200455, -0.03456167],
    [-0.00226458, 0.05603239, 0.00285505],
    [0.04105436, -0.06028581, 0.12204243],
    [-0.03483987, -0.06210566, 0.13032329],
    [-0.0133902, 0.21163553, -0.03346758],
    [0.07170245, 0.11399969, -0.01889817],
    [-0.08295366, 0.11247234, -0.02370739],
    [0.01011321, 0.08893734, 0.05040987],
    [0.12292141, 0.04520509, -0.019046],
    [-0.11322832, 0.04685326, -0.00847207],
    [0.2553319, -0.01564902, -0.02294649],
    [-0.26012748, -0.01436928, -0.03126873],
    [0.26570925, 0.01269811, -0.00737473],
    [-0.26910836, 0.00679372, -0.00602676],
    [0.08669055, -0.01063603, -0.01559429],
    [-0.0887537, -0.00865157, -0.01010708],
], dtype=np.float64)
REST_OFFSETS.setflags(write=False)

# Pelvis position of the real SMPL model at zero pose/shape: pelvis = trans + J0.
SMPL_J0 = np.array([-0.00217, -0.24079, 0.02858], dtype=np.float64)
SMPL_J0.setflags(write=False)

# Scale constants of the geometric features (REFERENCE §2).
HUMERUS_LENGTH = 0.25684  # hl: left shoulder-elbow
SHOULDER_WIDTH = 0.39085  # sw
HIP_WIDTH = 0.11925  # hw

# Body parts over bones (bone k = child joint k + 1), used by the pose encoder's part pooling.
BODY_PARTS: dict[str, tuple[int, ...]] = {
    "torso": tuple(JOINT_INDEX[n] - 1 for n in ("spine1", "spine2", "spine3", "left_hip", "right_hip")),
    "head": tuple(JOINT_INDEX[n] - 1 for n in ("neck", "head")),
    "left_arm": tuple(JOINT_INDEX[n] - 1 for n in ("left_collar", "left_shoulder", "left_elbow", "left_wrist", "left_hand")),
    "right_arm": tuple(JOINT_INDEX[n] - 1 for n in ("right_collar", "right_shoulder", "right_elbow", "right_wrist", "right_hand")),
    "left_leg": tuple(JOINT_INDEX[n] - 1 for n in ("left_knee", "left_ankle", "left_foot")),
    "right_leg": tuple(JOINT_INDEX[n] - 1 for n in ("right_knee", "right_ankle", "right_foot")),
}
