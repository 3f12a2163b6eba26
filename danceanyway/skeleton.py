"""SMPL-24 skeleton: joint names, parents, rest offsets (REFERENCE §2). numpy only.

Shape legend: n frames, j = 24 joints, k = 23 bones. Bone ``k`` goes from ``PARENTS[k + 1]`` to
joint ``k + 1`` (bones are indexed by their child joint minus one). Units: metres, y-up,
+x is the body's left, +z forward.
"""

from __future__ import annotations

import numpy as np

from .errors import MotionFormatError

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

# The SMPL / AIST++ frame rate: AIST++ pickles carry no rate and every SMPL tool reads them as
# 60 fps, and every metric of the evaluation protocol is defined at it.
SMPL_FPS = 60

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

# Rest length of every bone (bone k = child joint k + 1), metres.
REST_BONE_LENGTHS = np.linalg.norm(REST_OFFSETS[1:], axis=-1)
REST_BONE_LENGTHS.setflags(write=False)

# Children of each joint, derived once from PARENTS.
CHILDREN: tuple[tuple[int, ...], ...] = tuple(
    tuple(c for c in range(NUM_JOINTS) if PARENTS[c] == j) for j in range(NUM_JOINTS)
)

# Below this norm a vector is treated as zero (directions) or two directions as exactly opposite.
_EPS = 1e-12


# --------------------------------------------------------------------------------------------
# Validation helpers
# --------------------------------------------------------------------------------------------

def _as_array(x: np.ndarray, *, name: str, tail: tuple[int, ...]) -> np.ndarray:
    """Return ``x`` as float64, raising :class:`MotionFormatError` unless it ends in ``tail``."""
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim < len(tail) or tuple(arr.shape[arr.ndim - len(tail):]) != tail:
        want = "(..., " + ", ".join(str(t) for t in tail) + ")"
        raise MotionFormatError(f"{name}: expected shape {want}, got {tuple(arr.shape)}")
    return arr


def _check_lead(a: np.ndarray, b: np.ndarray, *, names: tuple[str, str], tails: tuple[int, int]) -> None:
    lead_a = a.shape[: a.ndim - tails[0]]
    lead_b = b.shape[: b.ndim - tails[1]]
    if lead_a != lead_b:
        raise MotionFormatError(
            f"{names[0]} and {names[1]}: leading (frame) dimensions differ, "
            f"{tuple(lead_a)} vs {tuple(lead_b)}"
        )


def _normalize(v: np.ndarray) -> np.ndarray:
    """Unit vectors along the last axis; zero vectors stay zero instead of becoming NaN."""
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(norm > _EPS, v / np.maximum(norm, _EPS), 0.0)


# --------------------------------------------------------------------------------------------
# Rotation utilities. Quaternions are (w, x, y, z); matrices act on column vectors.
# --------------------------------------------------------------------------------------------

def axis_angle_to_quat(aa: np.ndarray) -> np.ndarray:
    """Axis-angle (direction = axis, norm = angle in radians) to unit quaternion.

    Parameters
    ----------
    aa : np.ndarray [shape=(..., 3)]

    Returns
    -------
    q : np.ndarray [shape=(..., 4)], (w, x, y, z), w >= 0 for angles <= pi.
    """
    aa = _as_array(aa, name="aa", tail=(3,))
    angle = np.linalg.norm(aa, axis=-1, keepdims=True)
    half = 0.5 * angle
    # sin(angle/2)/angle, with its Taylor series near zero so tiny angles keep full precision.
    small = angle < 1e-6
    scale = np.where(small, 0.5 - angle**2 / 48.0, np.sin(half) / np.where(small, 1.0, angle))
    return np.concatenate([np.cos(half), aa * scale], axis=-1)


def quat_to_axis_angle(q: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) to axis-angle with angle in [0, pi].

    Parameters
    ----------
    q : np.ndarray [shape=(..., 4)] (normalised internally)

    Returns
    -------
    aa : np.ndarray [shape=(..., 3)]
    """
    q = _as_array(q, name="q", tail=(4,))
    q = q / np.maximum(np.linalg.norm(q, axis=-1, keepdims=True), _EPS)
    # q and -q are the same rotation; w >= 0 picks the angle in [0, pi].
    q = np.where(q[..., :1] < 0, -q, q)
    w, v = q[..., :1], q[..., 1:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, w)
    small = s < 1e-8
    # angle / sin(angle/2) -> 2 / w as the angle goes to zero.
    factor = np.where(small, 2.0 / np.maximum(w, _EPS), angle / np.where(small, 1.0, s))
    return v * factor


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) to rotation matrix.

    Parameters
    ----------
    q : np.ndarray [shape=(..., 4)] (normalised internally)

    Returns
    -------
    R : np.ndarray [shape=(..., 3, 3)]
    """
    q = _as_array(q, name="q", tail=(4,))
    q = q / np.maximum(np.linalg.norm(q, axis=-1, keepdims=True), _EPS)
    w, x, y, z = np.moveaxis(q, -1, 0)
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Rotation matrix to unit quaternion (w, x, y, z), w >= 0.

    Uses Shepperd's method: the quaternion component with the largest magnitude is computed
    first, so no division by a near-zero number happens for any rotation (180 degrees included).

    Parameters
    ----------
    R : np.ndarray [shape=(..., 3, 3)]

    Returns
    -------
    q : np.ndarray [shape=(..., 4)]
    """
    R = _as_array(R, name="R", tail=(3, 3))
    m = R
    tr = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    # 4 * component^2 for w, x, y, z.
    cand = np.stack([
        1 + tr,
        1 + m[..., 0, 0] - m[..., 1, 1] - m[..., 2, 2],
        1 - m[..., 0, 0] + m[..., 1, 1] - m[..., 2, 2],
        1 - m[..., 0, 0] - m[..., 1, 1] + m[..., 2, 2],
    ], axis=-1)
    best = np.argmax(cand, axis=-1)
    d = np.sqrt(np.maximum(np.take_along_axis(cand, best[..., None], axis=-1)[..., 0], _EPS))
    # Each row: the quaternion times 2*d when component `best` equals d/2.
    by_w = np.stack([d * d, m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], -1)
    by_x = np.stack([m[..., 2, 1] - m[..., 1, 2], d * d, m[..., 0, 1] + m[..., 1, 0], m[..., 0, 2] + m[..., 2, 0]], -1)
    by_y = np.stack([m[..., 0, 2] - m[..., 2, 0], m[..., 0, 1] + m[..., 1, 0], d * d, m[..., 1, 2] + m[..., 2, 1]], -1)
    by_z = np.stack([m[..., 1, 0] - m[..., 0, 1], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1], d * d], -1)
    stacked = np.stack([by_w, by_x, by_y, by_z], axis=-2)
    q = np.take_along_axis(stacked, best[..., None, None], axis=-2)[..., 0, :] / (2.0 * d[..., None])
    q = q / np.maximum(np.linalg.norm(q, axis=-1, keepdims=True), _EPS)
    return np.where(q[..., :1] < 0, -q, q)


def axis_angle_to_matrix(aa: np.ndarray) -> np.ndarray:
    """Axis-angle to rotation matrix. ``aa`` [shape=(..., 3)] -> ``R`` [shape=(..., 3, 3)]."""
    return quat_to_matrix(axis_angle_to_quat(aa))


def matrix_to_axis_angle(R: np.ndarray) -> np.ndarray:
    """Rotation matrix to axis-angle, angle in [0, pi]. ``R`` (..., 3, 3) -> (..., 3)."""
    return quat_to_axis_angle(matrix_to_quat(R))


def quat_mul(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Hamilton product ``q1 * q2`` (apply ``q2`` first, then ``q1``), broadcast over (..., 4)."""
    q1 = _as_array(q1, name="q1", tail=(4,))
    q2 = _as_array(q2, name="q2", tail=(4,))
    w1, x1, y1, z1 = np.moveaxis(q1, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(q2, -1, 0)
    return np.stack([
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ], axis=-1)


def _any_perpendicular(a: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to each (unit) ``a``: cross with its least-aligned axis."""
    axis = np.zeros_like(a)
    idx = np.argmin(np.abs(a), axis=-1)
    np.put_along_axis(axis, idx[..., None], 1.0, axis=-1)
    return _normalize(np.cross(a, axis))


def _quat_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Quaternion of the minimal rotation taking direction ``a`` to direction ``b``.

    Angle from atan2(|a x b|, a.b) and axis from a x b: unlike the textbook (1 + a.b, a x b)
    or the half-way vector, this keeps full precision when a and b are almost opposite. For
    exactly opposite vectors (|a x b| below 1e-12) the axis is any perpendicular to ``a``.
    A zero vector means "no constraint" and gives the identity rather than NaN.
    """
    a = _normalize(a)
    b = _normalize(b)
    a, b = np.broadcast_arrays(a, b)
    c = np.cross(a, b)
    s = np.linalg.norm(c, axis=-1, keepdims=True)
    d = np.sum(a * b, axis=-1, keepdims=True)
    half = 0.5 * np.arctan2(s, d)
    axis = np.where(s > _EPS, c / np.maximum(s, _EPS), _any_perpendicular(a))
    q = np.concatenate([np.cos(half), np.sin(half) * axis], axis=-1)
    identity = np.array([1.0, 0.0, 0.0, 0.0])
    parallel = (s <= _EPS) & (d >= 0)
    degenerate = (np.linalg.norm(a, axis=-1, keepdims=True) < 0.5) | (np.linalg.norm(b, axis=-1, keepdims=True) < 0.5)
    return np.where(parallel | degenerate, identity, q)


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Minimal rotation matrix taking direction ``a`` to direction ``b``.

    Parameters
    ----------
    a, b : np.ndarray [shape=(..., 3)], any non-zero length (normalised internally); broadcast.
        Parallel vectors give the identity, opposite vectors a 180 degree turn about an axis
        perpendicular to ``a``; a zero vector gives the identity.

    Returns
    -------
    R : np.ndarray [shape=(..., 3, 3)] with ``R @ unit(a) == unit(b)``.
    """
    a = _as_array(a, name="a", tail=(3,))
    b = _as_array(b, name="b", tail=(3,))
    return quat_to_matrix(_quat_between(a, b))


def slerp_directions(a: np.ndarray, b: np.ndarray, w: np.ndarray | float) -> np.ndarray:
    """Spherical interpolation between unit directions along the great circle.

    Parameters
    ----------
    a, b : np.ndarray [shape=(..., 3)] directions (normalised internally).
    w : float or np.ndarray [shape=(...)] weight, 0 gives ``a`` and 1 gives ``b``.

    Returns
    -------
    d : np.ndarray [shape=(..., 3)] unit directions. Opposite inputs turn about the same
        perpendicular axis :func:`rotation_between` uses, so the result is always defined.
    """
    a = _as_array(a, name="a", tail=(3,))
    b = _as_array(b, name="b", tail=(3,))
    aa = quat_to_axis_angle(_quat_between(a, b))
    w = np.asarray(w, dtype=np.float64)[..., None]
    R = axis_angle_to_matrix(aa * w)
    return _normalize(np.einsum("...ij,...j->...i", R, _normalize(a)))


def kabsch(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Proper rotation R minimising sum_c |R src_c - dst_c|^2 (batched SVD).

    ``src``, ``dst`` [shape=(..., m, 3)] -> ``R`` [shape=(..., 3, 3)].
    """
    H = np.einsum("...ci,...cj->...ij", src, dst)
    U, _, Vt = np.linalg.svd(H)
    V = np.swapaxes(Vt, -1, -2)
    Ut = np.swapaxes(U, -1, -2)
    # A reflection fits mirrored children better; flipping the weakest axis keeps det = +1.
    d = np.sign(np.linalg.det(V @ Ut))
    d = np.where(d == 0, 1.0, d)
    D = np.zeros(H.shape)
    D[..., 0, 0] = 1.0
    D[..., 1, 1] = 1.0
    D[..., 2, 2] = d
    return V @ D @ Ut


# --------------------------------------------------------------------------------------------
# Kinematics
# --------------------------------------------------------------------------------------------

def rest_positions(offsets: np.ndarray = REST_OFFSETS) -> np.ndarray:
    """World positions (24, 3) of the joints at rest (zero rotations, pelvis at the origin)."""
    pos = np.zeros((NUM_JOINTS, 3))
    for j in range(1, NUM_JOINTS):
        pos[j] = pos[PARENTS[j]] + offsets[j]
    return pos


def _global_rotations(poses: np.ndarray) -> np.ndarray:
    """Global rotation matrices (..., 24, 3, 3) from local axis-angle poses (..., 24, 3)."""
    local = axis_angle_to_matrix(poses)
    glob = np.empty_like(local)
    glob[..., 0, :, :] = local[..., 0, :, :]
    for j in range(1, NUM_JOINTS):
        glob[..., j, :, :] = glob[..., PARENTS[j], :, :] @ local[..., j, :, :]
    return glob


def forward_kinematics(
    poses: np.ndarray,
    trans: np.ndarray,
    *,
    offsets: np.ndarray = REST_OFFSETS,
    add_j0: bool = False,
) -> np.ndarray:
    """Joint positions from local axis-angle rotations and the root position.

    Global rotation of a joint = parent's global rotation x its local rotation; its position
    = parent's position + parent's global rotation applied to its rest offset.

    Parameters
    ----------
    poses : np.ndarray [shape=(..., 24, 3)] local axis-angle rotations (SMPL order).
    trans : np.ndarray [shape=(..., 3)] pelvis position in metres (``add_j0=False``), or the
        SMPL/AIST++ translation in metres (``add_j0=True``, pelvis = trans + SMPL_J0).
    offsets : np.ndarray [shape=(24, 3)] rest offset of each joint from its parent.
    add_j0 : bool
        Add :data:`SMPL_J0` to the root, to match joints of the real SMPL model.

    Returns
    -------
    joints : np.ndarray [shape=(..., 24, 3)]
    """
    poses = _as_array(poses, name="poses", tail=(NUM_JOINTS, 3))
    trans = _as_array(trans, name="trans", tail=(3,))
    offsets = _as_array(offsets, name="offsets", tail=(NUM_JOINTS, 3))
    if offsets.ndim != 2:
        raise MotionFormatError(f"offsets: expected shape (24, 3), got {tuple(offsets.shape)}")
    _check_lead(poses, trans, names=("poses", "trans"), tails=(2, 1))
    glob = _global_rotations(poses)
    joints = np.empty(poses.shape)
    joints[..., 0, :] = trans + (SMPL_J0 if add_j0 else 0.0)
    for j in range(1, NUM_JOINTS):
        p = PARENTS[j]
        joints[..., j, :] = joints[..., p, :] + glob[..., p, :, :] @ offsets[j]
    return joints


def joints_to_bones(joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit bone directions and root position from joint positions.

    Parameters
    ----------
    joints : np.ndarray [shape=(..., 24, 3)]

    Returns
    -------
    bones : np.ndarray [shape=(..., 23, 3)] unit parent->child directions (zero for a
        zero-length bone).
    root : np.ndarray [shape=(..., 3)] pelvis position.
    """
    joints = _as_array(joints, name="joints", tail=(NUM_JOINTS, 3))
    parents = np.asarray(PARENTS[1:])
    bones = _normalize(joints[..., 1:, :] - joints[..., parents, :])
    return bones, joints[..., 0, :].copy()


def bones_to_joints(
    bones: np.ndarray,
    root: np.ndarray,
    *,
    lengths: np.ndarray | None = None,
) -> np.ndarray:
    """Joint positions as root + cumulative bone length x bone direction.

    Parameters
    ----------
    bones : np.ndarray [shape=(..., 23, 3)] bone directions (normalised internally, so a
        network output that is not exactly unit still gets the right lengths).
    root : np.ndarray [shape=(..., 3)] pelvis position.
    lengths : np.ndarray [shape=(23,) or (..., 23)], optional, defaults to
        :data:`REST_BONE_LENGTHS`.

    Returns
    -------
    joints : np.ndarray [shape=(..., 24, 3)]
    """
    bones = _as_array(bones, name="bones", tail=(NUM_BONES, 3))
    root = _as_array(root, name="root", tail=(3,))
    _check_lead(bones, root, names=("bones", "root"), tails=(2, 1))
    if lengths is None:
        lengths = REST_BONE_LENGTHS
    lengths = np.asarray(lengths, dtype=np.float64)
    if lengths.ndim < 1 or lengths.shape[-1] != NUM_BONES:
        raise MotionFormatError(f"lengths: expected shape (..., 23), got {tuple(lengths.shape)}")
    vec = _normalize(bones) * lengths[..., None]
    joints = np.empty(bones.shape[:-2] + (NUM_JOINTS, 3))
    joints[..., 0, :] = root
    for j in range(1, NUM_JOINTS):
        joints[..., j, :] = joints[..., PARENTS[j], :] + vec[..., j - 1, :]
    return joints


def bones_to_rotations(bones: np.ndarray) -> np.ndarray:
    """Local axis-angle rotations whose forward kinematics reproduces the bone directions.

    Walks the tree from the pelvis. A joint with one child gets the minimal swing that turns
    its child's rest direction (as carried by the parent's global rotation) onto the target
    bone, so it inherits the parent's twist; pelvis and spine3 (several children) get the
    least-squares proper rotation over all their child offsets (Kabsch, weighted by length);
    leaves (feet, head, hands) get the identity.

    Parameters
    ----------
    bones : np.ndarray [shape=(..., 23, 3)] bone directions (normalised internally).

    Returns
    -------
    poses : np.ndarray [shape=(..., 24, 3)] local axis-angle rotations. For a rigid
        configuration (bones that came from some rotations with :data:`REST_OFFSETS`),
        ``forward_kinematics(poses, root)`` equals ``bones_to_joints(bones, root)`` to ~1e-12.
    """
    bones = _as_array(bones, name="bones", tail=(NUM_BONES, 3))
    lead = bones.shape[:-2]
    target = _normalize(bones)
    rest_dir = _normalize(REST_OFFSETS[1:])
    eye = np.broadcast_to(np.eye(3), lead + (3, 3))
    glob = np.empty(lead + (NUM_JOINTS, 3, 3))
    local = np.empty(lead + (NUM_JOINTS, 3, 3))
    for j in range(NUM_JOINTS):
        parent_glob = eye if PARENTS[j] < 0 else glob[..., PARENTS[j], :, :]
        children = CHILDREN[j]
        if not children:
            g = parent_glob
        elif len(children) == 1:
            c = children[0]
            carried = np.einsum("...ij,j->...i", parent_glob, rest_dir[c - 1])
            g = rotation_between(carried, target[..., c - 1, :]) @ parent_glob
        else:
            idx = [c - 1 for c in children]
            src = np.broadcast_to(REST_OFFSETS[list(children)], lead + (len(children), 3))
            dst = target[..., idx, :] * REST_BONE_LENGTHS[idx][:, None]
            g = kabsch(src, dst)
        glob[..., j, :, :] = g
        local[..., j, :, :] = np.swapaxes(parent_glob, -1, -2) @ g
    return matrix_to_axis_angle(local)


#: The joints with several children (pelvis, spine3), whose child bones rigidify moves.
_BRANCHES = tuple(j for j in range(NUM_JOINTS) if len(CHILDREN[j]) > 1)


def rigidify(bones: np.ndarray, *, through_rotations: bool = False) -> np.ndarray:
    """Project bone directions onto the nearest rigid-skeleton configuration.

    Parameters
    ----------
    bones : np.ndarray [shape=(..., 23, 3)]
    through_rotations : bool
        Take the round trip through :func:`bones_to_rotations` and forward kinematics (5x
        slower; the two agree to ~1e-15). A dance's model-rate bones take it: the grounding's
        contact decisions downstream can flip on a difference that small, and the dances stay
        what they were.

    Returns
    -------
    bones : np.ndarray [shape=(..., 23, 3)] unit directions of
        ``forward_kinematics(bones_to_rotations(bones))``. Single-child bones are unchanged;
        the children of pelvis and spine3 move to their least-squares rigid fit. Idempotent.
    """
    bones = _as_array(bones, name="bones", tail=(NUM_BONES, 3))
    target = _normalize(bones)
    if through_rotations or np.any(np.linalg.norm(target, axis=-1) < 0.5):  # a zero bone keeps its parent's carry
        poses = bones_to_rotations(bones)
        joints = forward_kinematics(poses, np.zeros(poses.shape[:-2] + (3,)))
        return joints_to_bones(joints)[0]
    # What the round trip gives, without it: a one-child joint's swing puts its
    # bone on the target exactly, and the children of pelvis and spine3 follow their Kabsch fit.
    out = target.copy()
    for j in _BRANCHES:
        idx = [c - 1 for c in CHILDREN[j]]
        rest = REST_OFFSETS[list(CHILDREN[j])]
        fit = kabsch(np.broadcast_to(rest, target.shape[:-2] + rest.shape),
                     target[..., idx, :] * REST_BONE_LENGTHS[idx][:, None])
        out[..., idx, :] = _normalize(np.einsum("...ij,cj->...ci", fit, rest))
    return out

