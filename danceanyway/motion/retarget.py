"""Retargeting: a dance's SMPL-24 rotations onto any skeleton, with the skeleton's own rest pose.

One rule serves the VRM Animation export (onto the package's T-pose rig) and ``retarget``
(onto a user's character). For every SMPL joint ``j`` mapped to a node ``k`` of the target:

- the rest correction ``C_j`` turns the target's rest bone directions (``k`` to the nodes of
  ``j``'s mapped children, in world space) onto SMPL's rest directions: the minimal rotation
  for one child; for the pelvis and the chest, their own bone (to the spine, to the neck)
  exactly and then the turn about it that fits the hips or collars best (their offsets are the
  body's shape, which differs from rig to rig); the parent's correction for a leaf;
- the node's animated world rotation is ``G_j(t) C_j R_k``, with ``G_j`` the dance's world
  rotation and ``R_k`` the node's rest world rotation; so every mapped bone points where the
  dance's bone points, whatever the rest pose (T-pose, A-pose) and the bone's own axes;
- nodes that are not mapped (fingers, twist bones, an extra spine) keep their rest rotation
  relative to their parent, so they get no track (a character's thousand extra bones cost
  nothing); the local rotation written for a mapped node is ``R_parent(t)^-1 R_k(t)``;
- the hips follow the dance's pelvis path over the floor scaled by the ratio of the legs (the
  target's hip-knee-ankle length over SMPL's), and in height they put the character's own
  lowest foot joint where the dance's is (scaled), plus the character's sole (how far its rest
  mesh reaches below that joint): its feet stand on the floor whatever its proportions.

Scales in the target's rest transforms are taken out of the rotations (a Mixamo armature at
0.01 is common); a non-uniform scale above the skeleton is not supported (the bone directions
would shear).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import MotionFormatError
from ..skeleton import (
    CHILDREN, JOINT_INDEX, NUM_JOINTS, PARENTS, REST_OFFSETS, axis_angle_to_matrix, forward_kinematics, kabsch,
    matrix_to_quat, rest_positions, rotation_between,
)

#: SMPL joints a character must have to be danced (the rest are used when present).
REQUIRED_JOINTS: tuple[str, ...] = (
    "pelvis", "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle", "head",
    "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
)
_LEGS = (("left_hip", "left_knee"), ("left_knee", "left_ankle"), ("right_hip", "right_knee"),
         ("right_knee", "right_ankle"))


@dataclass(frozen=True)
class Rig:
    """A target skeleton at rest.

    Attributes
    ----------
    parents : tuple of int
        Parent node of every node (-1 for a root).
    rest_world : np.ndarray [shape=(N, 4, 4)]
        Every node's world transform at rest (row-major, column vectors).
    joints : dict
        SMPL joint index -> node index, for the mapped joints.
    soles : dict
        Foot node -> (m, 3) points of its sole, in metres in the node's rest axes: the mesh a
        planted foot stands on (none for a rig without a mesh: its foot joints stand instead).
    """

    parents: tuple[int, ...]
    rest_world: np.ndarray
    joints: dict[int, int]
    soles: dict[int, np.ndarray] = field(default_factory=dict)


def _orthonormal(m: np.ndarray) -> np.ndarray:
    """The rotation part of 3x3 matrices with scale (polar decomposition by SVD)."""
    u, _, vt = np.linalg.svd(m)
    r = u @ vt
    flip = np.linalg.det(r) < 0
    if np.any(flip):
        u = u.copy()
        u[flip, :, -1] *= -1
        r = u @ vt
    return r


def rest_corrections(rig: Rig) -> dict[int, np.ndarray]:
    """``C_j`` for every mapped SMPL joint (module docstring)."""
    node_pos = rig.rest_world[:, :3, 3]
    smpl_pos = rest_positions()
    corrections: dict[int, np.ndarray] = {}
    for j in range(NUM_JOINTS):  # parents before children
        if j not in rig.joints:
            continue
        k = rig.joints[j]
        pairs, primary = [], None
        for c in _mapped_descendants(j, rig):
            target = node_pos[rig.joints[c]] - node_pos[k]
            source = smpl_pos[c] - smpl_pos[j]
            if np.linalg.norm(target) > 1e-9 and np.linalg.norm(source) > 1e-9:
                if primary is None and c in _SPINE_CHAIN:
                    primary = len(pairs)
                pairs.append((target / np.linalg.norm(target), source / np.linalg.norm(source)))
        if not pairs:
            ancestor = _mapped_ancestor(j, rig)
            corrections[j] = corrections[ancestor] if ancestor is not None else np.eye(3)
        elif len(pairs) == 1:
            corrections[j] = rotation_between(pairs[0][0], pairs[0][1])
        elif primary is not None:
            corrections[j] = _along_then_about(pairs, primary)
        else:
            corrections[j] = kabsch(np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs]))
    return corrections


# The chain a branching joint's own bone follows (the pelvis' is the spine, the chest's the neck).
_SPINE_CHAIN = frozenset(JOINT_INDEX[n] for n in ("spine1", "spine2", "spine3", "neck", "head"))


def _along_then_about(pairs: list[tuple[np.ndarray, np.ndarray]], primary: int) -> np.ndarray:
    """The rotation that turns the primary direction exactly onto its source (a branching
    joint's own bone: the pelvis to the spine, the chest to the neck), then about it as the
    other children fit best (the hips, the collars: the body's shape)."""
    align = rotation_between(pairs[primary][0], pairs[primary][1])
    axis = pairs[primary][1]
    sin_sum = cos_sum = 0.0
    for i, (target, source) in enumerate(pairs):
        if i == primary:
            continue
        u = align @ target
        u, v = u - axis * (axis @ u), source - axis * (axis @ source)
        sin_sum += float(axis @ np.cross(u, v))
        cos_sum += float(u @ v)
    angle = np.arctan2(sin_sum, cos_sum)
    return axis_angle_to_matrix(axis * angle) @ align


def _mapped_descendants(j: int, rig: Rig) -> list[int]:
    """The nearest mapped SMPL descendants of ``j`` (its children, or theirs when one is missing)."""
    out = []
    for c in CHILDREN[j]:
        out.extend([c] if c in rig.joints else _mapped_descendants(c, rig))
    return out


def _mapped_ancestor(j: int, rig: Rig) -> int | None:
    p = PARENTS[j]
    while p >= 0 and p not in rig.joints:
        p = PARENTS[p]
    return p if p >= 0 else None


def leg_scale(rig: Rig, *, name: str = "retarget") -> float:
    """The target's leg length (hip-knee-ankle, both legs) over SMPL's: how much bigger it is;
    MotionFormatError naming ``name`` (the character's file) if the legs have no length."""
    pos = rig.rest_world[:, :3, 3]
    target = sum(np.linalg.norm(pos[rig.joints[JOINT_INDEX[b]]] - pos[rig.joints[JOINT_INDEX[a]]]) for a, b in _LEGS)
    smpl = rest_positions()
    source = sum(np.linalg.norm(smpl[JOINT_INDEX[b]] - smpl[JOINT_INDEX[a]]) for a, b in _LEGS)
    if not target > 1e-6:
        raise MotionFormatError(f"{name}: the character's legs have no length (hips, knees and ankles coincide)")
    return float(target / source)


def retarget(rig: Rig, rotations: np.ndarray, root: np.ndarray) -> tuple[dict[int, np.ndarray], np.ndarray]:
    """The target's animation for a dance.

    Parameters
    ----------
    rig : Rig
    rotations : np.ndarray [shape=(T, 24, 3)] the dance's local axis-angle rotations.
    root : np.ndarray [shape=(T, 3)] the pelvis path, metres.

    Returns
    -------
    local : dict
        Node -> (T, 4) local rotations ``(w, x, y, z)``, for the mapped nodes only: the bones it
        moves. Every other node keeps its rest rotation under its parent and gets no track.
    hips : np.ndarray [shape=(T, 3)]
        The hips node's local translation.
    """
    t = rotations.shape[0]
    local_smpl = axis_angle_to_matrix(rotations)
    glob = np.empty_like(local_smpl)
    glob[:, 0] = local_smpl[:, 0]
    for j in range(1, NUM_JOINTS):
        glob[:, j] = glob[:, PARENTS[j]] @ local_smpl[:, j]
    corrections = rest_corrections(rig)
    rest_rot = _orthonormal(rig.rest_world[:, :3, :3])
    by_node = {k: j for j, k in rig.joints.items()}
    hips = rig.joints[0]
    carrying = _carrying(by_node, hips, rig.parents)
    world: dict[int, np.ndarray] = {}
    local: dict[int, np.ndarray] = {}
    for k in nodes_below(hips, rig.parents):  # parents before children
        if k not in carrying:
            continue  # keeps its rest pose under its parent, and carries no mapped bone: no track
        p = rig.parents[k]
        parent_world = world.get(p, np.broadcast_to(rest_rot[p] if p >= 0 else np.eye(3), (t, 3, 3)))
        if k in by_node:
            j = by_node[k]
            world[k] = glob[:, j] @ (corrections[j] @ rest_rot[k])
        else:
            rest_local = (rest_rot[p].T if p >= 0 else np.eye(3)) @ rest_rot[k]
            world[k] = parent_world @ rest_local
            continue  # its own rotation is its rest one: no track
        local[k] = matrix_to_quat(np.swapaxes(parent_world, 1, 2) @ world[k])
    scale = leg_scale(rig)
    hips_world = np.asarray(root, dtype=np.float64) * scale
    hips_world[:, 1] += _feet_on_floor(rig, world, rest_rot, rotations, root, scale=scale)
    parent = rig.parents[hips]
    to_parent = np.linalg.inv(rig.rest_world[parent]) if parent >= 0 else np.eye(4)
    hips_local = hips_world @ to_parent[:3, :3].T + to_parent[:3, 3]
    return local, hips_local


FOOT_JOINTS: tuple[int, ...] = tuple(JOINT_INDEX[f"{side}_{part}"] for side in ("left", "right")
                                     for part in ("ankle", "foot"))


def _feet_on_floor(rig: Rig, world: dict[int, np.ndarray], rest_rot: np.ndarray, rotations: np.ndarray,
                   root: np.ndarray, *, scale: float) -> np.ndarray:
    """How far to raise the scaled hips, per frame, so that the character's own lowest foot
    point (its sole's lowest point, :attr:`Rig.soles`, or its lowest mapped ankle or toe) is at
    the dance's lowest foot joint, scaled: where the dance plants a foot, so does the mesh."""
    feet = [j for j in FOOT_JOINTS if j in rig.joints]
    dance = forward_kinematics(rotations, np.asarray(root, dtype=np.float64))
    pos = rig.rest_world[:, :3, 3]
    hips = rig.joints[0]
    below = []
    for j in feet:  # the foot's lowest point under the hips, down the character's own chain
        node = k = rig.joints[j]
        height = np.zeros(len(root))
        while k != hips:
            p = rig.parents[k]
            height += np.einsum("tj,j->t", world[p][:, 1], rest_rot[p].T @ (pos[k] - pos[p]))
            k = p
        sole = rig.soles.get(node)
        if sole is not None and len(sole):
            height = height + np.einsum("tj,mj->tm", world[node][:, 1], sole).min(axis=1)
        below.append(height)
    want = scale * dance[:, feet, 1].min(axis=-1)
    return want - scale * np.asarray(root, dtype=np.float64)[:, 1] - np.min(below, axis=0)


def _carrying(mapped: dict[int, int], hips: int, parents: tuple[int, ...]) -> set[int]:
    """The mapped nodes and the unmapped ones between them and the hips (whose world rotation a
    mapped bone below needs): each node is visited once, however long the chains."""
    carrying = {hips}
    for k in mapped:
        while k not in carrying and k >= 0:
            carrying.add(k)
            k = parents[k]
    return carrying


def nodes_below(node: int, parents: tuple[int, ...]) -> list[int]:
    """``node`` and every node under it, parents before children."""
    children: dict[int, list[int]] = {}
    for i, p in enumerate(parents):
        children.setdefault(p, []).append(i)
    order, stack = [], [node]
    while stack:
        k = stack.pop()
        order.append(k)
        stack.extend(reversed(children.get(k, [])))
    return order


# ----------------------------------------------------------------------------- naming schemes

#: SMPL joint -> VRM 1.0 humanoid bone (``left_hand``, the palm's end, has no humanoid bone).
VRM_BONES: dict[str, str] = {
    "pelvis": "hips", "spine1": "spine", "spine2": "chest", "spine3": "upperChest", "neck": "neck", "head": "head",
    "left_collar": "leftShoulder", "left_shoulder": "leftUpperArm", "left_elbow": "leftLowerArm",
    "left_wrist": "leftHand", "left_hip": "leftUpperLeg", "left_knee": "leftLowerLeg", "left_ankle": "leftFoot",
    "left_foot": "leftToes",
    "right_collar": "rightShoulder", "right_shoulder": "rightUpperArm", "right_elbow": "rightLowerArm",
    "right_wrist": "rightHand", "right_hip": "rightUpperLeg", "right_knee": "rightLowerLeg",
    "right_ankle": "rightFoot", "right_foot": "rightToes",
}


def tpose_offsets() -> np.ndarray:
    """SMPL's rest offsets with the limbs and spine straightened into VRM's T-pose.

    The spine, neck and head point up, the legs down, the arms (from the collar on) out along
    +-x, the feet forward (SMPL's turn-out taken off); every bone keeps its SMPL length, and the
    hips and collars keep SMPL's direction.
    """
    offsets = np.array(REST_OFFSETS)
    up, down, left = np.array([0.0, 1.0, 0.0]), np.array([0.0, -1.0, 0.0]), np.array([1.0, 0.0, 0.0])
    straight = {"spine1": up, "spine2": up, "spine3": up, "neck": up, "head": up,
                "left_knee": down, "right_knee": down, "left_ankle": down, "right_ankle": down,
                "left_shoulder": left, "left_elbow": left, "left_wrist": left, "left_hand": left,
                "right_shoulder": -left, "right_elbow": -left, "right_wrist": -left, "right_hand": -left}
    for name, direction in straight.items():
        j = JOINT_INDEX[name]
        offsets[j] = direction * np.linalg.norm(REST_OFFSETS[j])
    for name in ("left_foot", "right_foot"):
        j = JOINT_INDEX[name]
        forward = np.array([0.0, REST_OFFSETS[j, 1], REST_OFFSETS[j, 2]])
        offsets[j] = forward / np.linalg.norm(forward) * np.linalg.norm(REST_OFFSETS[j])
    return offsets
