"""Kinematics: rotation utilities, FK, bones <-> joints <-> rotations, against analytic cases."""

from __future__ import annotations

import numpy as np
import pytest

from danceanyway import skeleton as sk
from danceanyway.errors import MotionFormatError


def random_aa(rng: np.random.Generator, shape: tuple[int, ...], max_angle: float = 3.0) -> np.ndarray:
    axis = rng.normal(size=shape + (3,))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    return axis * rng.uniform(0.0, max_angle, size=shape + (1,))


def random_rigid_pose(rng: np.random.Generator, n: int = 16) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    poses = random_aa(rng, (n, 24), max_angle=2.5)
    root = rng.normal(size=(n, 3))
    return poses, root, sk.forward_kinematics(poses, root)


def global_rotations(poses: np.ndarray) -> np.ndarray:
    """(..., 24, 3, 3) each joint's rotation in the world: its parent's times its own local one."""
    local = sk.axis_angle_to_matrix(poses)
    glob = local.copy()
    for j in range(1, 24):
        glob[..., j, :, :] = glob[..., sk.PARENTS[j], :, :] @ local[..., j, :, :]
    return glob


# ---------------------------------------------------------------- rotation utilities

@pytest.mark.parametrize(
    "aa, vec, expected",
    [
        ((0, 0, np.pi / 2), (1, 0, 0), (0, 1, 0)),   # +90 about z: x -> y
        ((np.pi / 2, 0, 0), (0, 1, 0), (0, 0, 1)),   # +90 about x: y -> z
        ((0, np.pi / 2, 0), (0, 0, 1), (1, 0, 0)),   # +90 about y: z -> x
        ((0, -np.pi / 2, 0), (1, 0, 0), (0, 0, 1)),  # -90 about y: x -> z
        ((np.pi, 0, 0), (0, 1, 0), (0, -1, 0)),      # 180 about x
    ],
)
def test_axis_angle_to_matrix_quarter_turns(aa, vec, expected):
    R = sk.axis_angle_to_matrix(np.array(aa, dtype=float))
    np.testing.assert_allclose(R @ np.array(vec, float), expected, atol=1e-12)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_quat_of_quarter_turn_about_z():
    q = sk.axis_angle_to_quat(np.array([0.0, 0.0, np.pi / 2]))
    np.testing.assert_allclose(q, [np.sqrt(0.5), 0, 0, np.sqrt(0.5)], atol=1e-12)


def test_round_trips_on_random_rotations():
    rng = np.random.default_rng(1)
    aa = random_aa(rng, (500,), max_angle=np.pi - 1e-3)
    R = sk.axis_angle_to_matrix(aa)
    np.testing.assert_allclose(sk.matrix_to_axis_angle(R), aa, atol=1e-9)
    q = sk.axis_angle_to_quat(aa)
    np.testing.assert_allclose(sk.quat_to_axis_angle(q), aa, atol=1e-9)
    np.testing.assert_allclose(sk.quat_to_matrix(q), R, atol=1e-12)
    q2 = sk.matrix_to_quat(R)
    np.testing.assert_allclose(q2, q * np.sign(q[:, :1]), atol=1e-9)


def test_round_trip_near_zero_and_near_pi():
    aa = np.array([[1e-9, 0, 0], [0, 0, 0], [0, np.pi - 1e-7, 0], [0, 0, np.pi]])
    R = sk.axis_angle_to_matrix(aa)
    np.testing.assert_allclose(sk.axis_angle_to_matrix(sk.matrix_to_axis_angle(R)), R, atol=1e-9)
    np.testing.assert_allclose(sk.matrix_to_axis_angle(R)[:2], aa[:2], atol=1e-15)


def test_quat_mul_composes_like_matrices():
    rng = np.random.default_rng(2)
    a, b = random_aa(rng, (50,)), random_aa(rng, (50,))
    qa, qb = sk.axis_angle_to_quat(a), sk.axis_angle_to_quat(b)
    np.testing.assert_allclose(
        sk.quat_to_matrix(sk.quat_mul(qa, qb)),
        sk.axis_angle_to_matrix(a) @ sk.axis_angle_to_matrix(b),
        atol=1e-12,
    )


def test_rotation_between_random_parallel_antiparallel():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(200, 3))
    b = rng.normal(size=(200, 3)) * 3.0
    ua, ub = a / np.linalg.norm(a, axis=-1, keepdims=True), b / np.linalg.norm(b, axis=-1, keepdims=True)
    R = sk.rotation_between(a, b)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", R, ua), ub, atol=1e-12)
    # Minimal: the angle equals the angle between the vectors, the axis is perpendicular to both.
    aa = sk.matrix_to_axis_angle(R)
    np.testing.assert_allclose(np.linalg.norm(aa, axis=-1), np.arccos(np.sum(ua * ub, -1)), atol=1e-9)
    np.testing.assert_allclose(np.sum(aa * ua, -1), 0.0, atol=1e-9)

    np.testing.assert_allclose(sk.rotation_between(a, 2 * a), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    for v in ([1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [0.3, -0.4, 0.5]):
        v = np.array(v)
        Rv = sk.rotation_between(v, -v)
        np.testing.assert_allclose(Rv @ v, -v, atol=1e-12)
        np.testing.assert_allclose(Rv @ Rv.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(Rv) == pytest.approx(1.0)
    # Almost opposite: exact to 1e-14 (the textbook 1 + a.b and half-vector formulas miss by 1e-11).
    v = np.array([0.0, 1.0, 0.0])
    w = -v + np.array([1e-11, 0.0, 0.0])
    np.testing.assert_allclose(sk.rotation_between(v, w) @ v, w / np.linalg.norm(w), atol=1e-14)


def test_slerp_directions():
    x, y = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    np.testing.assert_allclose(sk.slerp_directions(x, y, 0.5), [np.sqrt(0.5), np.sqrt(0.5), 0], atol=1e-12)
    np.testing.assert_allclose(sk.slerp_directions(x, y, 0.0), x, atol=1e-12)
    np.testing.assert_allclose(sk.slerp_directions(x, y, 1.0), y, atol=1e-12)
    mid = sk.slerp_directions(x, -x, 0.5)
    assert abs(mid @ x) < 1e-12 and np.linalg.norm(mid) == pytest.approx(1.0)
    # Batched weights: constant angular speed.
    w = np.linspace(0, 1, 7)
    d = sk.slerp_directions(np.broadcast_to(x, (7, 3)), np.broadcast_to(y, (7, 3)), w)
    np.testing.assert_allclose(np.arctan2(d[:, 1], d[:, 0]), w * np.pi / 2, atol=1e-12)


# ---------------------------------------------------------------- FK and bones

def test_fk_zero_pose_is_cumulative_rest_offsets():
    root = np.array([[0.5, 1.0, -2.0]])
    joints = sk.forward_kinematics(np.zeros((1, 24, 3)), root)
    expected = np.zeros((24, 3))
    for j in range(24):
        k = j
        while k >= 0:
            expected[j] += sk.REST_OFFSETS[k]
            k = sk.PARENTS[k]
    np.testing.assert_allclose(joints[0], expected + root[0], atol=1e-12)
    # Rest skeleton is ~1.575 m from head to toe (REFERENCE §2).
    assert joints[0, 15, 1] - joints[0, [10, 11], 1].min() == pytest.approx(1.575, abs=0.03)


def test_fk_quarter_turn_of_root_and_elbow():
    poses = np.zeros((1, 24, 3))
    poses[0, 0] = [0, np.pi / 2, 0]  # pelvis turns +90 about y: +x (left) -> -z
    joints = sk.forward_kinematics(poses, np.zeros((1, 3)))
    rest = sk.forward_kinematics(np.zeros((1, 24, 3)), np.zeros((1, 3)))
    Ry = np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0]], float)
    np.testing.assert_allclose(joints[0], rest[0] @ Ry.T, atol=1e-12)

    poses = np.zeros((1, 24, 3))
    poses[0, 18] = [0, 0, np.pi / 2]  # left elbow +90 about z: forearm turns from +x to +y
    joints = sk.forward_kinematics(poses, np.zeros((1, 3)))
    forearm = joints[0, 20] - joints[0, 18]
    off = sk.REST_OFFSETS[20]
    np.testing.assert_allclose(forearm, [-off[1], off[0], off[2]], atol=1e-12)
    np.testing.assert_allclose(joints[0, :19], rest[0, :19], atol=1e-12)


def test_add_j0_shifts_everything_by_j0():
    rng = np.random.default_rng(4)
    poses, root, joints = random_rigid_pose(rng, n=4)
    shifted = sk.forward_kinematics(poses, root, add_j0=True)
    np.testing.assert_allclose(shifted - joints, np.broadcast_to(sk.SMPL_J0, joints.shape), atol=1e-12)


def test_batched_equals_single():
    rng = np.random.default_rng(5)
    poses, root, joints = random_rigid_pose(rng, n=6)
    batched = sk.forward_kinematics(poses.reshape(2, 3, 24, 3), root.reshape(2, 3, 3))
    np.testing.assert_allclose(batched.reshape(6, 24, 3), joints, atol=1e-14)
    np.testing.assert_allclose(sk.forward_kinematics(poses[2], root[2]), joints[2], atol=1e-14)


def test_rest_bone_lengths_and_scale_constants():
    np.testing.assert_allclose(sk.REST_BONE_LENGTHS, np.linalg.norm(sk.REST_OFFSETS[1:], axis=-1))
    assert sk.REST_BONE_LENGTHS[18 - 1] == pytest.approx(sk.HUMERUS_LENGTH, abs=1e-4)


def test_bones_joints_round_trip():
    rng = np.random.default_rng(6)
    _, root, joints = random_rigid_pose(rng)
    bones, root2 = sk.joints_to_bones(joints)
    np.testing.assert_allclose(np.linalg.norm(bones, axis=-1), 1.0, atol=1e-12)
    np.testing.assert_allclose(root2, root)
    np.testing.assert_allclose(sk.bones_to_joints(bones, root2), joints, atol=1e-6)
    # Non-unit input directions still get the rest lengths.
    np.testing.assert_allclose(sk.bones_to_joints(bones * 3.0, root2), joints, atol=1e-12)
    lengths = np.full(23, 0.1)
    np.testing.assert_allclose(
        np.linalg.norm(np.diff(sk.bones_to_joints(bones, root, lengths=lengths)[:, [0, 1]], axis=1), axis=-1), 0.1
    )


def test_bones_to_rotations_reproduces_rigid_poses():
    rng = np.random.default_rng(7)
    poses, root, joints = random_rigid_pose(rng, n=64)
    bones, _ = sk.joints_to_bones(joints)
    rot = sk.bones_to_rotations(bones)
    assert rot.shape == (64, 24, 3)
    np.testing.assert_allclose(sk.forward_kinematics(rot, root), joints, atol=1e-6)
    # Multi-child joints are fully determined: their global rotations are recovered exactly.
    g_true = global_rotations(poses)
    g_fit = global_rotations(rot)
    np.testing.assert_allclose(g_fit[:, [0, 9]], g_true[:, [0, 9]], atol=1e-9)
    # Leaves get identity local rotations.
    np.testing.assert_allclose(rot[:, [10, 11, 15, 22, 23]], 0.0, atol=1e-12)


def test_bones_to_rotations_zero_pose_is_identity():
    rest = sk.forward_kinematics(np.zeros((1, 24, 3)), np.zeros((1, 3)))
    rot = sk.bones_to_rotations(sk.joints_to_bones(rest)[0])
    np.testing.assert_allclose(rot, 0.0, atol=1e-9)


def test_single_child_swing_inherits_parent_twist():
    # Twisting the whole left leg about its own femur axis at the hip is invisible in the
    # femur direction; the swing solution puts that twist nowhere and still reproduces joints.
    poses = np.zeros((1, 24, 3))
    poses[0, 4] = [np.pi / 3, 0, 0]  # bend the knee only
    joints = sk.forward_kinematics(poses, np.zeros((1, 3)))
    rot = sk.bones_to_rotations(sk.joints_to_bones(joints)[0])
    np.testing.assert_allclose(rot[0, 1], 0.0, atol=1e-9)  # hip unchanged (femur at rest)
    np.testing.assert_allclose(sk.forward_kinematics(rot, np.zeros((1, 3))), joints, atol=1e-9)


def test_rigidify_is_idempotent_and_fixes_rigid_input():
    rng = np.random.default_rng(8)
    _, _, joints = random_rigid_pose(rng, n=8)
    bones, _ = sk.joints_to_bones(joints)
    np.testing.assert_allclose(sk.rigidify(bones), bones, atol=1e-9)
    noisy = bones + rng.normal(scale=0.2, size=bones.shape)
    once = sk.rigidify(noisy)
    np.testing.assert_allclose(np.linalg.norm(once, axis=-1), 1.0, atol=1e-12)
    np.testing.assert_allclose(sk.rigidify(once), once, atol=1e-9)
    # Single-child bones are kept; only pelvis/spine3 children move.
    single = [c - 1 for c in range(1, 24) if c not in (1, 2, 3, 12, 13, 14)]
    unit = noisy / np.linalg.norm(noisy, axis=-1, keepdims=True)
    np.testing.assert_allclose(once[:, single], unit[:, single], atol=1e-9)
    assert np.abs(once[:, [0, 1, 2]] - unit[:, [0, 1, 2]]).max() > 1e-3


def test_rigidify_without_the_round_trip_is_the_round_trip():
    """The direct projection (the default) is what forward kinematics of bones_to_rotations gives,
    for poses near rest, far from it, and with a zero bone (which keeps its parent's carry)."""
    rng = np.random.default_rng(9)
    rest = sk.REST_OFFSETS[1:] / np.linalg.norm(sk.REST_OFFSETS[1:], axis=-1, keepdims=True)
    for bones in (rest + rng.normal(scale=0.05, size=(50, 23, 3)), rng.normal(size=(50, 23, 3))):
        np.testing.assert_allclose(sk.rigidify(bones), sk.rigidify(bones, through_rotations=True), atol=1e-12)
    zero = rng.normal(size=(4, 23, 3))
    zero[1, 5] = 0.0
    np.testing.assert_array_equal(sk.rigidify(zero), sk.rigidify(zero, through_rotations=True))


def test_shape_errors_name_argument_and_shape():
    with pytest.raises(MotionFormatError, match=r"poses: expected shape \(\.\.\., 24, 3\), got \(2, 23, 3\)"):
        sk.forward_kinematics(np.zeros((2, 23, 3)), np.zeros((2, 3)))
    with pytest.raises(MotionFormatError, match=r"poses and trans: leading .* \(2,\) vs \(3,\)"):
        sk.forward_kinematics(np.zeros((2, 24, 3)), np.zeros((3, 3)))
    with pytest.raises(MotionFormatError, match=r"offsets: expected shape \(24, 3\)"):
        sk.forward_kinematics(np.zeros((2, 24, 3)), np.zeros((2, 3)), offsets=np.zeros((2, 24, 3)))
    with pytest.raises(MotionFormatError, match=r"bones: expected shape"):
        sk.bones_to_rotations(np.zeros((2, 24, 3)))
    with pytest.raises(MotionFormatError, match=r"lengths: expected shape \(\.\.\., 23\), got \(5,\)"):
        sk.bones_to_joints(np.zeros((1, 23, 3)), np.zeros((1, 3)), lengths=np.ones(5))
    with pytest.raises(MotionFormatError, match=r"bones and root: leading"):
        sk.bones_to_joints(np.zeros((1, 23, 3)), np.zeros((2, 3)))
    with pytest.raises(MotionFormatError, match=r"joints: expected shape"):
        sk.joints_to_bones(np.zeros((24,)))
    with pytest.raises(MotionFormatError, match=r"R: expected shape \(\.\.\., 3, 3\)"):
        sk.matrix_to_quat(np.zeros((3, 4)))
    with pytest.raises(MotionFormatError, match=r"q1: expected shape"):
        sk.quat_mul(np.zeros(3), np.zeros(4))
