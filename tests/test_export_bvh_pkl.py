"""BVH and AIST++ pkl exporters: round trips through independent readers."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest

from danceanyway import skeleton as sk
from danceanyway.errors import ConfigError, MotionFormatError, OutputExistsError
from danceanyway.motion.formats.bvh import (
    BvhMotion,
    bvh_forward_kinematics,
    matrix_to_euler_zxy,
    read_bvh,
    write_bvh,
)
from danceanyway.motion.formats.pkl import write_aist_pkl


def random_motion(seed: int, n: int = 12) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=(n, 24, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    rotations = axis * rng.uniform(0, np.pi, size=(n, 24, 1))
    root = rng.normal(size=(n, 3)) + [0, 1, 0]
    return rotations, root


def zxy(z: float, x: float, y: float) -> np.ndarray:
    cz, sz, cx, sx, cy, sy = np.cos(z), np.sin(z), np.cos(x), np.sin(x), np.cos(y), np.sin(y)
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    return Rz @ Rx @ Ry


def bvh_joints_in_smpl_order(motion: BvhMotion, scale: float = 100.0) -> np.ndarray:
    idx = [motion.names.index(n) for n in sk.JOINT_NAMES]
    return bvh_forward_kinematics(motion)[:, idx] / scale


# ---------------------------------------------------------------- Euler extraction

def test_euler_zxy_known_angles_and_random_round_trip():
    np.testing.assert_allclose(matrix_to_euler_zxy(zxy(0.3, -0.5, 1.2)), [0.3, -0.5, 1.2], atol=1e-12)
    R = sk.axis_angle_to_matrix(random_motion(0, n=40)[0].reshape(-1, 3))
    e = matrix_to_euler_zxy(R)
    rebuilt = np.stack([zxy(*a) for a in e])
    np.testing.assert_allclose(rebuilt, R, atol=1e-12)
    assert np.all(np.abs(e[:, 1]) <= np.pi / 2 + 1e-12)


@pytest.mark.parametrize("x", [np.pi / 2, -np.pi / 2, np.pi / 2 - 1e-9, -np.pi / 2 + 1e-8])
def test_euler_zxy_gimbal_lock_is_exact(x):
    R = zxy(0.7, x, -0.4)
    e = matrix_to_euler_zxy(R)
    assert np.all(np.isfinite(e))
    np.testing.assert_allclose(zxy(*e), R, atol=1e-7)
    assert e[1] == pytest.approx(x, abs=1e-6)


# ---------------------------------------------------------------- BVH write -> read -> FK

def test_bvh_round_trip_reproduces_joints(tmp_path: Path):
    rotations, root = random_motion(1)
    # Frames that hit the ZXY gimbal lock exactly (x = +-90 degrees) on several joints.
    lock = sk.matrix_to_axis_angle(np.stack([zxy(0.4, np.pi / 2, 0.9), zxy(-1.0, -np.pi / 2, 0.2)]))
    rotations[0, [0, 4, 18]] = lock[0]
    rotations[1, [0, 9, 19]] = lock[1]
    joints = sk.forward_kinematics(rotations, root)
    path = write_bvh(tmp_path / "dance.bvh", rotations=rotations, root=root, fps=60)
    motion = read_bvh(path)
    assert motion.frames.shape == (12, 6 + 23 * 3)
    assert motion.frame_time == pytest.approx(1 / 60)
    np.testing.assert_allclose(bvh_joints_in_smpl_order(motion), joints, atol=1e-3)
    # The real precision is far better than the 1 mm contract.
    assert np.abs(bvh_joints_in_smpl_order(motion) - joints).max() < 1e-6
    assert [p.name for p in tmp_path.iterdir()] == ["dance.bvh"]  # no temp file left behind


def test_bvh_hierarchy_matches_skeleton(tmp_path: Path):
    rotations, root = random_motion(2, n=2)
    motion = read_bvh(write_bvh(tmp_path / "a.bvh", rotations=rotations, root=root, fps=10, scale=1.0))
    assert sorted(motion.names) == sorted(sk.JOINT_NAMES) and motion.names[0] == "pelvis"
    for j, name in enumerate(motion.names):
        smpl = sk.JOINT_INDEX[name]
        parent = motion.parents[j]
        assert (parent < 0 and smpl == 0) or sk.JOINT_INDEX[motion.names[parent]] == sk.PARENTS[smpl]
        np.testing.assert_allclose(motion.offsets[j], sk.REST_OFFSETS[smpl], atol=1e-6)
        expected = ("Xposition", "Yposition", "Zposition") * (smpl == 0) + ("Zrotation", "Xrotation", "Yrotation")
        assert motion.channels[j] == expected
    leaves = sorted(motion.names[p] for p, _ in motion.end_sites)
    assert leaves == sorted(["left_foot", "right_foot", "head", "left_hand", "right_hand"])
    np.testing.assert_allclose(motion.frames[:, :3], root, atol=1e-6)  # scale=1: metres


def test_bvh_euler_channels_are_unwrapped_over_time(tmp_path: Path):
    n = 37
    rotations = np.zeros((n, 24, 3))
    rotations[:, 0, 2] = np.linspace(0, 2 * np.pi, n)  # one full turn of the pelvis about z
    rotations[:, 0] = sk.matrix_to_axis_angle(sk.axis_angle_to_matrix(rotations[:, 0]))  # wrap
    motion = read_bvh(write_bvh(tmp_path / "spin.bvh", rotations=rotations, root=np.zeros((n, 3)), fps=30))
    z_channel = motion.frames[:, 3]
    assert np.abs(np.diff(z_channel)).max() < 11.0  # 10 degrees a frame, no 360 jumps
    assert z_channel[-1] - z_channel[0] == pytest.approx(360.0, abs=1e-4)


def test_pipeline_bones_to_bvh_matches_bones_to_joints(tmp_path: Path):
    rng = np.random.default_rng(3)
    bones = rng.normal(size=(5, 23, 3))  # e.g. network output: not rigid, not unit
    root = rng.normal(size=(5, 3))
    bones = sk.rigidify(bones)
    rotations = sk.bones_to_rotations(bones)
    motion = read_bvh(write_bvh(tmp_path / "p.bvh", rotations=rotations, root=root, fps=10))
    np.testing.assert_allclose(bvh_joints_in_smpl_order(motion), sk.bones_to_joints(bones, root), atol=1e-6)


def test_write_bvh_overwrite_protection(tmp_path: Path):
    rotations, root = random_motion(4, n=2)
    path = write_bvh(tmp_path / "a.bvh", rotations=rotations, root=root, fps=10)
    with pytest.raises(OutputExistsError, match=r"a\.bvh: already exists"):
        write_bvh(path, rotations=rotations, root=root, fps=10)
    write_bvh(path, rotations=rotations[:1], root=root[:1], fps=10, overwrite=True)
    assert read_bvh(path).frames.shape[0] == 1


def test_write_bvh_rejects_bad_input(tmp_path: Path):
    rotations, root = random_motion(5, n=3)
    out = tmp_path / "x.bvh"
    with pytest.raises(MotionFormatError, match=r"rotations: expected shape \(n, 24, 3\), got \(3, 72\)"):
        write_bvh(out, rotations=rotations.reshape(3, 72), root=root, fps=10)
    with pytest.raises(MotionFormatError, match=r"root: expected shape \(3, 3\) to match rotations, got \(2, 3\)"):
        write_bvh(out, rotations=rotations, root=root[:2], fps=10)
    with pytest.raises(MotionFormatError, match=r"at least one frame"):
        write_bvh(out, rotations=rotations[:0], root=root[:0], fps=10)
    bad = rotations.copy()
    bad[1, 3, 0] = np.nan
    with pytest.raises(MotionFormatError, match=r"rotations: contains NaN"):
        write_bvh(out, rotations=bad, root=root, fps=10)
    with pytest.raises(ConfigError, match=r"fps: expected a positive finite number, got 0"):
        write_bvh(out, rotations=rotations, root=root, fps=0)
    with pytest.raises(ConfigError, match=r"scale: expected a positive number, got 'cm'"):
        write_bvh(out, rotations=rotations, root=root, fps=10, scale="cm")
    with pytest.raises(MotionFormatError, match=r"offsets: expected finite shape \(24, 3\), got \(23, 3\)"):
        write_bvh(out, rotations=rotations, root=root, fps=10, offsets=np.zeros((23, 3)))
    names = list(sk.JOINT_NAMES)
    names[3] = "spine 1"
    with pytest.raises(ConfigError, match=r"joint_names: expected 24 unique names without whitespace"):
        write_bvh(out, rotations=rotations, root=root, fps=10, joint_names=tuple(names))
    assert not out.exists()


# ---------------------------------------------------------------- BVH reader errors

GOOD_BVH = """HIERARCHY
ROOT hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT knee
  {
    OFFSET 0 -10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 -10 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.5
1 2 3 0 0 0 90 0 0
0 0 0 0 90 0 0 0 0
"""


def test_read_bvh_hand_written_file(tmp_path: Path):
    path = tmp_path / "h.bvh"
    path.write_text(GOOD_BVH)
    motion = read_bvh(path)
    assert motion.names == ("hips", "knee") and motion.parents == (-1, 0)
    joints = bvh_forward_kinematics(motion)
    # Frame 0: knee turned +90 about z, hips at (1, 2, 3): knee joint still 10 below hips.
    np.testing.assert_allclose(joints[0], [[1, 2, 3], [1, -8, 3]], atol=1e-12)
    # Frame 1: hips turned +90 about x: the (0, -10, 0) offset becomes (0, 0, -10).
    np.testing.assert_allclose(joints[1], [[0, 0, 0], [0, 0, -10]], atol=1e-12)


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda t: t.replace("MOTION\n", ""), r"no MOTION section"),
        (lambda t: t.replace("HIERARCHY", "HIERARCH"), r"line 1: expected 'HIERARCHY', got 'HIERARCH'"),
        (lambda t: t.replace("OFFSET 0 -10 0\n    CHANNELS", "OFFSET 0 -1x 0\n    CHANNELS"),
         r"line 8: expected an OFFSET number, got '-1x'"),
        (lambda t: t.replace("CHANNELS 3 Zrotation", "CHANNELS 3 Wrotation"), r"expected a channel name"),
        (lambda t: t.replace("CHANNELS 3", "CHANNELS 9"), r"expected a channel count 0\.\.6, got '9'"),
        (lambda t: t.replace("  }\n}\nMOTION", "  }\nMOTION"), r"expected .*'}'.*got end of file"),
        (lambda t: t.replace("Frames: 2", "Frames: 3"), r"header says 3 frames, found 2 rows"),
        (lambda t: t.replace("Frames: 2", "Frames: two"), r"are not numbers"),
        (lambda t: t.replace("Frame Time: 0.5", "Frame Time: 0"), r"Frame Time > 0"),
        (lambda t: t.replace("Frame Time", "FrameTime"), r"expected 'Frame Time:'"),
        (lambda t: t.replace("1 2 3 0 0 0 90 0 0", "1 2 3 0 0 0 90 0"), r"frame 0 has 8 values, .* 9 channels"),
        (lambda t: t.replace("0 0 0 0 90 0 0 0 0", "0 0 0 0 90 0 0 0 nan?"), r"frame 1 has a non-numeric value"),
    ],
)
def test_read_bvh_malformed_files_name_the_file(tmp_path: Path, mutate, message):
    path = tmp_path / "bad.bvh"
    path.write_text(mutate(GOOD_BVH))
    with pytest.raises(MotionFormatError, match=r"bad\.bvh: .*" + message):
        read_bvh(path)


def test_read_bvh_missing_and_binary(tmp_path: Path):
    with pytest.raises(MotionFormatError, match=r"nope\.bvh: no such BVH file"):
        read_bvh(tmp_path / "nope.bvh")
    binary = tmp_path / "bin.bvh"
    binary.write_bytes(b"\xff\xfe\x00\x81" * 10)
    with pytest.raises(MotionFormatError, match=r"bin\.bvh: cannot read as a BVH text file"):
        read_bvh(binary)


# ---------------------------------------------------------------- AIST++ pkl

@pytest.mark.parametrize("scaling", [1.0, 93.5])
def test_aist_pkl_round_trip(tmp_path: Path, scaling: float):
    rotations, root = random_motion(6, n=8)
    joints = sk.forward_kinematics(rotations, root)
    path = write_aist_pkl(tmp_path / "m.pkl", rotations=rotations, root=root, scaling=scaling)
    with open(path, "rb") as fh:
        data = pickle.load(fh)
    assert set(data) == {"smpl_poses", "smpl_trans", "smpl_scaling", "smpl_loss"}
    assert data["smpl_poses"].shape == (8, 72) and data["smpl_poses"].dtype == np.float32
    assert data["smpl_trans"].shape == (8, 3) and data["smpl_scaling"].shape == (1,)
    assert data["smpl_loss"] == 0.0
    np.testing.assert_allclose(data["smpl_trans"], (root - sk.SMPL_J0) * scaling, rtol=1e-6, atol=1e-5)
    rebuilt = sk.forward_kinematics(
        data["smpl_poses"].reshape(-1, 24, 3), data["smpl_trans"] / data["smpl_scaling"], add_j0=True
    )
    np.testing.assert_allclose(rebuilt, joints, atol=1e-2)
    assert np.abs(rebuilt - joints).max() < 1e-5  # float32 storage, not the 1 cm contract
    assert [p.name for p in tmp_path.iterdir()] == ["m.pkl"]


def test_aist_pkl_errors(tmp_path: Path):
    rotations, root = random_motion(7, n=2)
    path = write_aist_pkl(tmp_path / "m.pkl", rotations=rotations, root=root)
    with pytest.raises(OutputExistsError, match=r"m\.pkl: already exists"):
        write_aist_pkl(path, rotations=rotations, root=root)
    write_aist_pkl(path, rotations=rotations, root=root, overwrite=True)
    out = tmp_path / "n.pkl"
    with pytest.raises(MotionFormatError, match=r"rotations: expected shape \(n, 24, 3\), got \(2, 23, 3\)"):
        write_aist_pkl(out, rotations=rotations[:, :23], root=root)
    with pytest.raises(MotionFormatError, match=r"root: expected shape \(2, 3\)"):
        write_aist_pkl(out, rotations=rotations, root=root[:, :2])
    with pytest.raises(MotionFormatError, match=r"root: contains NaN"):
        write_aist_pkl(out, rotations=rotations, root=np.full((2, 3), np.inf))
    with pytest.raises(ConfigError, match=r"scaling: expected a positive finite number, got -1"):
        write_aist_pkl(out, rotations=rotations, root=root, scaling=-1)
    with pytest.raises(ConfigError, match=r"scaling: expected a positive number, got None"):
        write_aist_pkl(out, rotations=rotations, root=root, scaling=None)
    assert not out.exists()
