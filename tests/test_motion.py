"""The motion layer: one Motion type, the shared checks, and read_motion over every format."""

from __future__ import annotations

import os
import pickle

import numpy as np
import pytest

from danceanyway.errors import ConfigError, DatasetError, MotionFormatError
from danceanyway.metrics import geometric_features, kinetic_features
from danceanyway.motion import check_fps, check_joints, read_motion, resample_joints, up_axis
from danceanyway.skeleton import SMPL_J0

from fixtures.aist import SCALING, make_motion
from fixtures.motion import peak_memory, random_walk, rest_pose, still
from fixtures.pickles import RunsCode, dump


# ----------------------------------------------------------------------------- checks

def test_joint_and_fps_validation_errors():
    with pytest.raises(MotionFormatError, match=r"joints: joint positions have shape \(5, 23, 3\), expected \(T, 24, 3\)"):
        geometric_features(np.zeros((5, 23, 3)))
    with pytest.raises(MotionFormatError, match="joints: motion has 2 frames, expected at least 3"):
        kinetic_features(np.zeros((2, 24, 3)))
    with pytest.raises(MotionFormatError, match="joints: joint positions contain NaN"):
        kinetic_features(np.full((5, 24, 3), np.nan))
    with pytest.raises(MotionFormatError, match="joints: joint positions are not a numeric array"):
        check_joints([["a"]])
    with pytest.raises(MotionFormatError, match="fps: frame rate -1, expected a positive number"):
        kinetic_features(still(), fps=-1)
    with pytest.raises(MotionFormatError, match="fps: frame rate 'x' is not a number"):
        check_fps("x")
    with pytest.raises(MotionFormatError, match="up: axis 'x', expected 'y' or 'z'"):
        up_axis("x")


def test_resample_joints():
    p = random_walk(11, seed=6)  # 11 frames at 10 fps = 1 s
    q = resample_joints(p, src_fps=10, dst_fps=60)
    assert q.shape == (61, 24, 3)
    np.testing.assert_allclose(q[::6], p, atol=1e-12)
    np.testing.assert_allclose(q[3], (p[0] + p[1]) / 2, atol=1e-12)
    assert resample_joints(p, src_fps=60, dst_fps=60) is not None


# ----------------------------------------------------------------------------- motion files


# ----------------------------------------------------------------------------- readers

def test_read_npz_and_own_fps(tmp_path):
    p = random_walk(12, seed=7)
    np.savez(tmp_path / "a.npz", joints=p)
    np.savez(tmp_path / "b.npz", joints=p, fps=np.array(10.0), bones=np.zeros((12, 23, 3)))
    # this package's dance npz: fps inside a JSON metadata string
    np.savez(tmp_path / "c.npz", joints=p, metadata=np.array('{"fps": 60, "model_fps": 10}'))
    a = read_motion(tmp_path / "a.npz", fps=30)
    b = read_motion(tmp_path / "b.npz", fps=30)
    c = read_motion(tmp_path / "c.npz", fps=30)
    np.testing.assert_array_equal(a.joints, p)
    assert (a.fps, b.fps, c.fps, a.name) == (30.0, 10.0, 60.0, "a")


def test_read_aistpp_pkl_runs_smpl_fk(tmp_path):
    n, scale = 5, 93.5
    trans = np.array([0.1, 0.9, -0.3]) * scale
    data = {"smpl_poses": np.zeros((n, 72), np.float32), "smpl_trans": np.tile(trans, (n, 1)),
            "smpl_scaling": np.array([scale]), "smpl_loss": 0.0}
    path = tmp_path / "gBR_sBM_cAll_d04_mBR0_ch01.pkl"
    path.write_bytes(pickle.dumps(data))
    m = read_motion(path, fps=10)  # AIST++ is 60 fps whatever the caller says
    assert m.fps == 60.0
    np.testing.assert_allclose(m.joints[0], rest_pose() + trans / scale + SMPL_J0, atol=1e-6)


def test_read_edge_and_bailando_pkl(tmp_path):
    p = random_walk(6, seed=8)
    zup = np.stack([p[..., 0], -p[..., 2], p[..., 1]], axis=-1)
    (tmp_path / "edge.pkl").write_bytes(pickle.dumps({"full_pose": zup, "smpl_poses": np.zeros((6, 72))}))
    (tmp_path / "bail.pkl").write_bytes(pickle.dumps({"pred_position": p.reshape(6, 72)}))
    np.testing.assert_allclose(read_motion(tmp_path / "edge.pkl", fps=30).joints, p, atol=1e-12)
    assert read_motion(tmp_path / "edge.pkl", fps=30).fps == 30.0
    np.testing.assert_allclose(read_motion(tmp_path / "bail.pkl", fps=60).joints, p, atol=1e-12)


def test_motion_file_errors(tmp_path):
    def pkl(name, obj):
        path = tmp_path / name
        path.write_bytes(pickle.dumps(obj))
        return path

    with pytest.raises(MotionFormatError, match="missing.npz: motion not found"):
        read_motion(tmp_path / "missing.npz", fps=60)
    (tmp_path / "notes.txt").write_text("hi")
    with pytest.raises(MotionFormatError, match=r"notes.txt: unknown motion format '.txt'"):
        read_motion(tmp_path / "notes.txt")
    np.savez(tmp_path / "nojoints.npz", root=np.zeros((3, 3)))
    with pytest.raises(MotionFormatError, match=r"nojoints.npz: npz has keys \['root'\], expected 'joints'"):
        read_motion(tmp_path / "nojoints.npz", fps=60)
    (tmp_path / "corrupt.npz").write_bytes(b"garbage")
    with pytest.raises(MotionFormatError, match="corrupt.npz: cannot read npz"):
        read_motion(tmp_path / "corrupt.npz", fps=60)
    np.savez(tmp_path / "badfps.npz", joints=still(5), fps=np.array([10.0, 20.0]))
    with pytest.raises(MotionFormatError, match=r"badfps.npz: 'fps' entry has shape \(2,\), expected a scalar"):
        read_motion(tmp_path / "badfps.npz", fps=60)
    np.savez(tmp_path / "badmeta.npz", joints=still(5), metadata=np.array("[1, 2]"))
    with pytest.raises(MotionFormatError, match="badmeta.npz: 'metadata' entry is not a JSON object"):
        read_motion(tmp_path / "badmeta.npz", fps=60)
    np.savez(tmp_path / "notjson.npz", joints=still(5), metadata=np.array("{oops"))
    with pytest.raises(MotionFormatError, match="notjson.npz: 'metadata' entry is not valid JSON"):
        read_motion(tmp_path / "notjson.npz", fps=60)
    np.savez(tmp_path / "shape.npz", joints=np.zeros((5, 17, 3)))
    with pytest.raises(MotionFormatError, match=r"shape.npz: joint positions have shape \(5, 17, 3\)"):
        read_motion(tmp_path / "shape.npz", fps=60)
    (tmp_path / "junk.pkl").write_bytes(b"garbage")
    with pytest.raises(MotionFormatError, match="junk.pkl: not a readable motion pickle"):
        read_motion(tmp_path / "junk.pkl")
    with pytest.raises(MotionFormatError, match="list.pkl: pickle holds a list, expected a dict"):
        read_motion(pkl("list.pkl", [1, 2]))
    with pytest.raises(MotionFormatError, match="kp.pkl: this is an AIST\\+\\+ keypoints3d file"):
        read_motion(pkl("kp.pkl", {"keypoints3d": np.zeros((5, 17, 3)), "keypoints3d_optim": 0}))
    with pytest.raises(MotionFormatError, match=r"other.pkl: pickle has keys \['foo'\], expected AIST\+\+"):
        read_motion(pkl("other.pkl", {"foo": 1}))
    base = {"smpl_poses": np.zeros((4, 72)), "smpl_trans": np.zeros((4, 3)), "smpl_scaling": np.array([1.0])}
    with pytest.raises(MotionFormatError, match=r"p1.pkl: smpl_poses has shape \(4, 70\)"):
        read_motion(pkl("p1.pkl", {**base, "smpl_poses": np.zeros((4, 70))}))
    with pytest.raises(MotionFormatError, match=r"p2.pkl: smpl_trans has shape \(3, 3\), expected \(4, 3\)"):
        read_motion(pkl("p2.pkl", {**base, "smpl_trans": np.zeros((3, 3))}))
    with pytest.raises(MotionFormatError, match=r"p3.pkl: smpl_scaling is \[0.0\], expected one positive"):
        read_motion(pkl("p3.pkl", {**base, "smpl_scaling": np.array([0.0])}))



# ----------------------------------------------------------------------------- AIST++ pickles

def test_load_motion_values(tmp_path):
    data = make_motion(13, seed=3)
    m = read_motion(dump(tmp_path / "a.pkl", data))
    assert m.rotations.shape == (13, 24, 3) and m.rotations.dtype == np.float64
    assert m.trans.shape == (13, 3) and m.trans.dtype == np.float64
    assert m.fps == 60 and m.n_frames == 13
    assert m.source["scaling"] == pytest.approx(SCALING)
    np.testing.assert_allclose(m.trans, data["smpl_trans"].astype(np.float64) / SCALING, rtol=1e-12)
    np.testing.assert_array_equal(m.rotations.reshape(13, 72), data["smpl_poses"].astype(np.float64))
    # (N, 24, 3) storage gives the same motion
    data3 = dict(data, smpl_poses=data["smpl_poses"].reshape(13, 24, 3))
    m3 = read_motion(dump(tmp_path / "b.pkl", data3))
    np.testing.assert_array_equal(m3.rotations, m.rotations)


def test_load_motion_errors(tmp_path):
    good = make_motion(6, seed=0)
    with pytest.raises(MotionFormatError, match="missing.pkl: motion not found"):
        read_motion(tmp_path / "missing.pkl")

    whole = pickle.dumps(good)
    (tmp_path / "trunc.pkl").write_bytes(whole[: len(whole) // 2])
    with pytest.raises(MotionFormatError, match="trunc.pkl: not a readable .*truncated or corrupt"):
        read_motion(tmp_path / "trunc.pkl")
    (tmp_path / "junk.pkl").write_bytes(b"\x00\x01 this is not a pickle")
    with pytest.raises(MotionFormatError, match="junk.pkl: not a readable"):
        read_motion(tmp_path / "junk.pkl")

    kp = dump(tmp_path / "kp.pkl", {"keypoints3d": np.zeros((6, 17, 3)),
                                    "keypoints3d_optim": np.zeros((6, 17, 3))})
    with pytest.raises(MotionFormatError, match="kp.pkl: this is an AIST\\+\\+ keypoints3d file"):
        read_motion(kp)
    with pytest.raises(MotionFormatError, match=r"other.pkl: missing keys \['smpl_trans'"):
        read_motion(dump(tmp_path / "other.pkl", {"smpl_poses": good["smpl_poses"]}))
    with pytest.raises(MotionFormatError, match="list.pkl: pickle holds a list, expected a dict"):
        read_motion(dump(tmp_path / "list.pkl", [1, 2, 3]))

    bad_poses = dict(good, smpl_poses=np.zeros((6, 70), np.float32))
    with pytest.raises(MotionFormatError, match=r"poses.pkl: smpl_poses has shape \(6, 70\)"):
        read_motion(dump(tmp_path / "poses.pkl", bad_poses))
    bad_trans = dict(good, smpl_trans=np.zeros((5, 3), np.float32))
    with pytest.raises(MotionFormatError, match=r"trans.pkl: smpl_trans has shape \(5, 3\), expected \(6, 3\)"):
        read_motion(dump(tmp_path / "trans.pkl", bad_trans))
    nan = dict(good, smpl_trans=good["smpl_trans"].copy())
    nan["smpl_trans"][2, 1] = np.nan
    with pytest.raises(MotionFormatError, match="nan.pkl: smpl_trans has 1 non-finite"):
        read_motion(dump(tmp_path / "nan.pkl", nan))
    zero = dict(good, smpl_scaling=np.array([0.0]))
    with pytest.raises(MotionFormatError, match="scale.pkl: smpl_scaling is \\[0.0\\], expected one positive"):
        read_motion(dump(tmp_path / "scale.pkl", zero))


def test_load_motion_refuses_code_in_pickles(tmp_path):
    path = dump(tmp_path / "evil.pkl", {"smpl_poses": RunsCode(os.system, "echo pwned")})
    with pytest.raises(MotionFormatError, match="evil.pkl: .*refusing to load"):
        read_motion(path)




# --- what a file declares, against what it holds (issue 20: sizes, rates, nesting) ----------

def _bvh(fps: float = 30.0, frames: int = 4) -> str:
    from danceanyway.motion.formats.bvh import bvh_text

    return bvh_text(rotations=np.zeros((frames, 24, 3)), root=np.zeros((frames, 3)) + [0, 0.9, 0], fps=fps)


def _with_rate(tmp_path, kind: str, fps: float):
    """A motion file of ``kind`` that declares ``fps`` (and holds 4 ordinary frames)."""
    joints = still(4)
    if kind == "bvh":
        path = tmp_path / "r.bvh"
        text = _bvh()
        path.write_text(text.replace("Frame Time: 0.03333333", f"Frame Time: {1.0 / fps!r}"))
    elif kind == "npz-joints":
        path = tmp_path / "r.npz"
        np.savez(path, joints=joints, fps=np.float64(fps))
    else:  # npz-metadata
        path = tmp_path / "r.npz"
        np.savez(path, joints=joints, metadata=np.array(f'{{"fps": {fps!r}}}'))
    return path


@pytest.mark.parametrize("kind", ["bvh", "npz-joints", "npz-metadata"])
@pytest.mark.parametrize("fps", [1e-300, 1e-5, 0.5, 1e4, 1e300])
def test_frame_rates_outside_a_sane_range_are_refused(tmp_path, kind, fps):
    """A rate a file declares is bounded (1 to 1000 fps) before anything is resampled: 1e-5 fps
    would ask for gigabytes, 1e300 passed as 1 frame."""
    path = _with_rate(tmp_path, kind, fps)
    with pytest.raises(MotionFormatError, match=rf"{path.name}.*frame rate .* expected 1 to 1000 fps"):
        read_motion(path)


@pytest.mark.parametrize("kind", ["bvh", "npz-joints"])
@pytest.mark.parametrize("fps", [1.0, 24.0, 1000.0])
def test_ordinary_frame_rates_are_read(tmp_path, kind, fps):
    assert read_motion(_with_rate(tmp_path, kind, fps)).fps == pytest.approx(fps, rel=1e-6)


@pytest.mark.parametrize("suffix", [".bvh", ".npz"])
@pytest.mark.parametrize("what", ["device", "fifo", "folder"])
def test_devices_pipes_and_folders_are_refused_before_they_are_read(tmp_path, suffix, what):
    """``/dev/zero`` behind a motion name would be read until memory runs out, a FIFO would block
    forever: both are refused from their stat, before they are opened."""
    import signal

    path = tmp_path / f"x{suffix}"
    if what == "device":
        path.symlink_to("/dev/zero")
    elif what == "fifo":
        os.mkfifo(path)
    else:
        path.mkdir()
    signal.signal(signal.SIGALRM, lambda *_: pytest.fail("the reader blocked"))
    signal.alarm(10)
    try:
        with pytest.raises(MotionFormatError, match=rf"x{suffix}: not a regular file|x{suffix}: .*folder"):
            read_motion(path, fps=30)
    finally:
        signal.alarm(0)


def test_a_bvh_with_a_byte_order_mark_is_read(tmp_path):
    plain, marked = tmp_path / "plain.bvh", tmp_path / "marked.bvh"
    plain.write_text(_bvh(), encoding="utf-8")
    marked.write_text(_bvh(), encoding="utf-8-sig")
    assert marked.read_bytes().startswith(b"\xef\xbb\xbf")
    np.testing.assert_array_equal(read_motion(marked).joints, read_motion(plain).joints)


@pytest.mark.parametrize("depth", [65, 1000, 10_000])
def test_a_bvh_nested_deeper_than_a_skeleton_is_refused_in_one_line(tmp_path, depth):
    head = "HIERARCHY\nROOT hips\n{\nOFFSET 0 0 0\nCHANNELS 3 Xposition Yposition Zposition\n"
    body = "".join(f"JOINT j{i}\n{{\nOFFSET 0 1 0\nCHANNELS 0\n" for i in range(depth))
    text = head + body + "}\n" * (depth + 1) + "MOTION\nFrames: 1\nFrame Time: 0.0333\n0 0 0\n"
    path = tmp_path / "deep.bvh"
    path.write_text(text)
    with pytest.raises(MotionFormatError, match="deep.bvh: malformed BVH: joints nested deeper than 64"):
        read_motion(path)


@pytest.mark.parametrize("unused_mb", [50, 200])
def test_an_unused_array_in_an_npz_costs_no_memory(tmp_path, unused_mb):
    """Only the arrays the layout uses are decompressed: a small file that declares a huge extra
    array costs what its used arrays cost."""
    path = tmp_path / "extra.npz"
    np.savez_compressed(path, joints=still(4), fps=np.float64(30),
                        junk=np.zeros(unused_mb << 20, dtype=np.uint8))
    assert path.stat().st_size < (unused_mb << 20) // 50
    with peak_memory() as peak:
        motion = read_motion(path)
    assert motion.joints.shape == (4, 24, 3) and peak[0] < 10 << 20


@pytest.mark.parametrize("extra, under", [(1000, "head"), (3000, "left_hand"), (3000, "pelvis")])
def test_joints_nobody_reads_cost_no_memory(tmp_path, extra, under):
    """A BVH with thousands of extra zero-channel joints (issue 20: 1.3 MB cost 2.5 GB) costs
    what its SMPL-24 joints cost: forward kinematics runs only over the joints that are read."""
    from danceanyway.motion.formats.bvh import bvh_text
    from danceanyway.skeleton import forward_kinematics

    rng = np.random.default_rng(0)
    rotations, root = rng.normal(0, 0.2, (2000, 24, 3)), np.tile([0.0, 0.9, 0.0], (2000, 1))
    text = bvh_text(rotations=rotations, root=root, fps=60)
    head = f"JOINT {under}\n" if under != "pelvis" else "ROOT pelvis\n"
    at = text.index("CHANNELS", text.index(head))
    at = text.index("\n", at)  # after the joint's OFFSET and CHANNELS: where its children go
    filler = "".join(f"\nJOINT extra{k}\n{{\nOFFSET 0 0 0\nCHANNELS 0\nEnd Site\n{{\nOFFSET 0 1 0\n}}\n}}"
                     for k in range(extra))
    path = tmp_path / "extra.bvh"
    path.write_text(text[:at] + filler + text[at:])
    with peak_memory() as peak:
        motion = read_motion(path)
    assert np.abs(motion.joints - forward_kinematics(rotations, root)).max() < 1e-4
    assert peak[0] < 200 << 20, peak  # the frames themselves are ~60 MB as text, ~1 MB as numbers


@pytest.mark.parametrize("value", [5, 2.5, None, np.zeros(3), ["a.npz"], b"a.npz", True])
def test_api_misuse_is_one_clear_error_not_a_type_error(tmp_path, value):
    """A number, an array or a list where a path belongs is the package's ConfigError, naming
    what was expected (issue 20), in the readers and the writers alike."""
    from danceanyway.motion import write_motion

    with pytest.raises(ConfigError, match="expected a path to a motion file, got"):
        read_motion(value)
    with pytest.raises(ConfigError, match="expected a path to an output file, got"):
        write_motion(value, object())


@pytest.mark.parametrize("build, shape", [("ndarray", (2_000_000, 72)), ("ndarray", (10**12,)),
                                          ("_reconstruct", (2_000_000, 72))])
def test_a_pickle_that_declares_a_huge_array_is_refused_before_allocating(tmp_path, build, shape):
    """A few hundred bytes that declare gigabytes (issue 20: a 107-byte AIST++ pickle cost
    6.2 GB): every array must fit in what the file could hold."""
    if build == "ndarray":
        class Huge:
            def __reduce__(self):
                return (np.ndarray, (shape, np.dtype("float64")))
    else:
        from numpy._core.multiarray import _reconstruct

        class Huge:
            def __reduce__(self):
                return (_reconstruct, (np.ndarray, shape, b"b"))
    path = tmp_path / "huge.pkl"
    path.write_bytes(pickle.dumps({"smpl_poses": Huge(), "smpl_trans": np.zeros((3, 3))}, protocol=2))
    assert path.stat().st_size < 1000
    with peak_memory() as peak:
        with pytest.raises(MotionFormatError, match=r"huge.pkl: .*cannot come from a file of \d+ bytes"):
            read_motion(path, fps=60)
    assert peak[0] < 50 << 20


@pytest.mark.parametrize("kind", ["npz", "check"])
def test_complex_joints_are_one_line_without_numpy_noise(tmp_path, kind, recwarn):
    joints = still(4).astype(np.complex128) + 1j
    if kind == "check":
        with pytest.raises(MotionFormatError, match="joints: joint positions are complex numbers"):
            check_joints(joints)
    else:
        path = tmp_path / "c.npz"
        np.savez(path, joints=joints, fps=np.float64(30))
        with pytest.raises(MotionFormatError, match="c.npz.*complex numbers"):
            read_motion(path)
    assert not [w for w in recwarn if "Complex" in type(w.message).__name__]


@pytest.mark.parametrize("kind, value", [("pkl", 1e300), ("pkl", -1e5), ("pkl", 1e20), ("bvh", 1e308),
                                         ("bvh", -1e9), ("bvh", 1e7)])
def test_huge_angles_are_one_line_without_numpy_warnings(tmp_path, kind, value, recwarn):
    """Issue 20: huge angles printed six RuntimeWarnings before the error, or passed silently."""
    from danceanyway.motion.formats.bvh import bvh_text

    rotations, root = np.zeros((5, 24, 3)), np.tile([0.0, 0.9, 0.0], (5, 1))
    path = tmp_path / f"huge.{kind}"
    if kind == "pkl":
        poses = rotations.reshape(5, 72).copy()
        poses[2, 7] = value
        path.write_bytes(pickle.dumps({"smpl_poses": poses, "smpl_trans": root, "smpl_scaling": np.ones(1)}))
    else:
        lines = bvh_text(rotations=rotations, root=root, fps=30).splitlines()
        row = lines.index("MOTION") + 4
        cells = lines[row].split()
        cells[9] = repr(value)
        lines[row] = " ".join(cells)
        path.write_text("\n".join(lines) + "\n")
    with pytest.raises(MotionFormatError, match=rf"huge.{kind}: .* reach .* (radians|degrees); no rotation is beyond"):
        read_motion(path)
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]
