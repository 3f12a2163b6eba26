"""The package's mannequin: a skinned figure on the SMPL-24 rest skeleton, for glTF exports.

One capsule per bone (rounded at both ends, tapered, elliptical across the torso), a head and
two hands and feet, about 3,600 vertices. Every vertex of a bone's capsule belongs to the
bone's joint, blended smoothly into the neighbouring joints over the last quarter of the
bone at each end (half and half at the joint itself), so elbows and knees bend without a
crease and the capsules of two bones meet in one rounded joint (docs/design/exports-viewer-study.md,
"The mannequin").

The figure is built in the rest pose of :data:`~danceanyway.skeleton.REST_OFFSETS`; its
joints are the skin's joints in SMPL order.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..skeleton import JOINT_INDEX, PARENTS, rest_positions

SEGMENTS = 10  # around each capsule
RINGS = 4  # along each capsule's straight part
CAP_RINGS = 3  # on each rounded end
BLEND = 0.25  # share of a bone, at each end, over which its weight passes to the next joint

# (parent joint, child joint): radius at the parent, at the child, width/depth of the section.
_J = JOINT_INDEX
_LIMBS: tuple[tuple[str, str, float, float, float], ...] = (
    ("pelvis", "spine1", 0.125, 0.115, 1.35),
    ("spine1", "spine2", 0.115, 0.115, 1.3),
    ("spine2", "spine3", 0.12, 0.13, 1.35),
    ("spine3", "neck", 0.125, 0.06, 1.5),
    ("pelvis", "left_hip", 0.09, 0.085, 1.0),
    ("pelvis", "right_hip", 0.09, 0.085, 1.0),
    ("left_hip", "left_knee", 0.08, 0.055, 1.0),
    ("right_hip", "right_knee", 0.08, 0.055, 1.0),
    ("left_knee", "left_ankle", 0.052, 0.038, 1.0),
    ("right_knee", "right_ankle", 0.052, 0.038, 1.0),
    ("left_ankle", "left_foot", 0.04, 0.035, 1.2),
    ("right_ankle", "right_foot", 0.04, 0.035, 1.2),
    ("neck", "head", 0.05, 0.05, 1.0),
    ("spine3", "left_collar", 0.06, 0.06, 1.0),
    ("spine3", "right_collar", 0.06, 0.06, 1.0),
    ("left_collar", "left_shoulder", 0.058, 0.055, 1.0),
    ("right_collar", "right_shoulder", 0.058, 0.055, 1.0),
    ("left_shoulder", "left_elbow", 0.05, 0.04, 1.0),
    ("right_shoulder", "right_elbow", 0.05, 0.04, 1.0),
    ("left_elbow", "left_wrist", 0.04, 0.03, 1.0),
    ("right_elbow", "right_wrist", 0.04, 0.03, 1.0),
    ("left_wrist", "left_hand", 0.03, 0.027, 1.5),
    ("right_wrist", "right_hand", 0.03, 0.027, 1.5),
)
# Leaf parts: (joint, offset of the far end from the joint in metres, radius, section ratio).
_ENDS: tuple[tuple[str, tuple[float, float, float], float, float], ...] = (
    ("head", (0.0, 0.1, 0.015), 0.1, 0.85),
    ("left_hand", (0.08, -0.005, 0.0), 0.026, 1.6),
    ("right_hand", (-0.08, -0.005, 0.0), 0.026, 1.6),
    ("left_foot", (0.0, -0.01, 0.06), 0.035, 1.3),
    ("right_foot", (0.0, -0.01, 0.06), 0.035, 1.3),
)


@dataclass(frozen=True)
class Mesh:
    """A skinned triangle mesh in the rest pose: float32 positions/normals, four joints per vertex."""

    positions: np.ndarray  # (V, 3) float32, metres
    normals: np.ndarray  # (V, 3) float32, unit
    joints: np.ndarray  # (V, 4) uint8, SMPL joint indices
    weights: np.ndarray  # (V, 4) float32, rows sum to 1
    indices: np.ndarray  # (F * 3,) uint16, counter-clockwise seen from outside


def _smooth(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def _capsule(a: np.ndarray, b: np.ndarray, ra: float, rb: float, ratio: float) -> tuple[np.ndarray, np.ndarray,
                                                                                       np.ndarray, np.ndarray]:
    """Vertices, outward normals, the parameter u along a -> b (<0 and >1 on the caps), faces."""
    axis = b - a
    length = float(np.linalg.norm(axis))
    axis = axis / length
    side = np.array([1.0, 0.0, 0.0]) - axis * axis[0]  # the section's wide axis: the body's left
    if np.linalg.norm(side) < 0.3:
        side = np.array([0.0, 0.0, 1.0]) - axis * axis[2]
    side /= np.linalg.norm(side)
    depth = np.cross(axis, side)
    # Profile from pole to pole: (distance along the axis, radius scale, u).
    profile = [(-ra, 0.0, 0.0)]
    for k in range(1, CAP_RINGS + 1):
        t = (np.pi / 2) * (1 - k / (CAP_RINGS + 1))
        profile.append((-ra * np.sin(t), ra * np.cos(t), 0.0))
    for k in range(RINGS + 1):
        u = k / RINGS
        profile.append((u * length, ra + (rb - ra) * u, u))
    for k in range(1, CAP_RINGS + 1):
        t = (np.pi / 2) * k / (CAP_RINGS + 1)
        profile.append((length + rb * np.sin(t), rb * np.cos(t), 1.0))
    profile.append((length + rb, 0.0, 1.0))
    angles = np.linspace(0, 2 * np.pi, SEGMENTS, endpoint=False)
    ring = np.cos(angles)[:, None] * side * ratio + np.sin(angles)[:, None] * depth
    verts, us = [], []
    for along, radius, u in profile:
        verts.append(a + axis * along + radius * ring)
        us.append(np.full(SEGMENTS, u))
    verts = np.concatenate(verts)
    u = np.concatenate(us)
    # Where the caps begin and end, u keeps blending: the cap belongs to the joint it covers.
    u = np.where(np.arange(len(u)) < SEGMENTS * (CAP_RINGS + 1), 0.0, u)
    rows = np.arange(len(profile) - 1)[:, None] * SEGMENTS
    p0 = (rows + np.arange(SEGMENTS)).reshape(-1)
    p1 = (rows + (np.arange(SEGMENTS) + 1) % SEGMENTS).reshape(-1)
    faces = np.concatenate([np.stack([p0, p0 + SEGMENTS, p1 + SEGMENTS], 1), np.stack([p0, p1 + SEGMENTS, p1], 1)])
    # Orient outwards: the faces' normals point away from the bone's axis.
    tri = verts[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    mid = tri.mean(axis=1)
    outward = mid - (a + axis * np.clip((mid - a) @ axis, 0.0, length)[:, None])
    if np.sum(np.einsum("ij,ij->i", normal, outward)) < 0:
        faces = faces[:, ::-1]
    return verts, u, faces, axis


def _vertex_normals(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    tri = verts[faces]
    face_n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals = np.zeros_like(verts)
    for k in range(3):
        np.add.at(normals, faces[:, k], face_n)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return normals / np.where(length > 1e-12, length, 1.0)


def _part_weights(u: np.ndarray, joint: int, near: int | None, far: int | None) -> tuple[np.ndarray, np.ndarray]:
    """Joints and weights of a part owned by ``joint``: blended into ``near`` at u = 0, ``far`` at 1."""
    w_near = np.zeros_like(u) if near is None else 0.5 * _smooth(1 - u / BLEND)
    w_far = np.zeros_like(u) if far is None else 0.5 * _smooth((u - (1 - BLEND)) / BLEND)
    joints = np.zeros((len(u), 4), dtype=np.uint8)
    weights = np.zeros((len(u), 4), dtype=np.float64)
    joints[:, 0] = joint
    weights[:, 0] = 1 - w_near - w_far
    if near is not None:
        joints[:, 1] = near
        weights[:, 1] = w_near
    if far is not None:
        joints[:, 2] = far
        weights[:, 2] = w_far
    # Zero weights point at joint 0, as the glTF validator expects of unused slots.
    joints[weights == 0] = 0
    return joints, weights


@lru_cache(maxsize=1)
def mannequin() -> Mesh:
    """The mannequin on the SMPL rest skeleton (cached; the arrays are read-only)."""
    return figure_on(rest_positions())


def figure_on(rest: np.ndarray) -> Mesh:
    """The mannequin's parts between the given rest joint positions (24, 3): the same figure on
    another skeleton (the README's retargeted character is one)."""
    parts = []
    for parent, child, ra, rb, ratio in _LIMBS:
        p, c = _J[parent], _J[child]
        verts, u, faces, _ = _capsule(rest[p], rest[c], ra, rb, ratio)
        near = PARENTS[p] if PARENTS[p] >= 0 else None
        # A branch (pelvis -> hip, spine3 -> collar) blends into its child only: it is the
        # child's limb that bends, the torso stays one piece.
        far = c
        joints, weights = _part_weights(u, p, near, far)
        parts.append((verts, faces, joints, weights))
    for name, reach, radius, ratio in _ENDS:
        j = _J[name]
        reach = np.asarray(reach, dtype=np.float64)
        if name.endswith("hand"):  # a hand goes on along its forearm, whatever the rest pose
            along = rest[j] - rest[PARENTS[j]]
            reach = along / np.linalg.norm(along) * np.linalg.norm(reach)
        verts, u, faces, _ = _capsule(rest[j], rest[j] + reach, radius, radius * 0.9, ratio)
        joints, weights = _part_weights(u, j, PARENTS[j], None)
        parts.append((verts, faces, joints, weights))
    positions, faces, joints, weights, base = [], [], [], [], 0
    for verts, f, jo, we in parts:
        positions.append(verts)
        faces.append(f + base)
        joints.append(jo)
        weights.append(we)
        base += len(verts)
    positions = np.concatenate(positions)
    faces = np.concatenate(faces)
    weights = np.concatenate(weights)
    weights /= weights.sum(axis=1, keepdims=True)
    mesh = Mesh(positions=positions.astype(np.float32), normals=_vertex_normals(positions, faces).astype(np.float32),
                joints=np.concatenate(joints), weights=weights.astype(np.float32),
                indices=faces.reshape(-1).astype(np.uint16))
    for array in (mesh.positions, mesh.normals, mesh.joints, mesh.weights, mesh.indices):
        array.setflags(write=False)
    return mesh
