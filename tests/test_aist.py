"""AIST++ reader: names, motion pickles, downsampling, splits, ignore list, music files."""

from __future__ import annotations

import os
import pickle

import numpy as np
import pytest

from aist_fixtures import (
    EXPECTED_FRAMES, IGNORED, MOTION_FRAMES, POSES_AS_24x3, SCALING, SPLITS, make_motion,
    write_tiny_aist,
)
from danceanyway import skeleton as sk
from danceanyway.data import (
    AistDataset, downsample_motion, load_motion, motion_to_bones, parse_sequence_name,
    tempo_from_music_id,
)
from danceanyway.errors import DatasetError, MotionFormatError


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return write_tiny_aist(tmp_path_factory.mktemp("tiny"))


def dump(path, obj):
    with open(path, "wb") as fh:
        pickle.dump(obj, fh)
    return path


# --- names -----------------------------------------------------------------------------------

def test_parse_sequence_name_fields():
    name = parse_sequence_name("gBR_sBM_cAll_d04_mBR0_ch01")
    assert tuple(name) == ("gBR", "sBM", "cAll", "d04", "mBR0", "ch01")
    assert name.music_id == "mBR0" and name.dancer == "d04"
    assert parse_sequence_name("gHO_sFM_c01_d19_mHO5_ch21.pkl").music_id == "mHO5"


@pytest.mark.parametrize("bad, match", [
    ("gBR_sBM_cAll_d04_mBR0", "gBR_sBM_cAll_d04_mBR0.*6 '_'-separated fields"),
    ("gBR_sBM_cAll_d04_BR0_ch01", "field music_id is 'BR0'"),
    ("xBR_sBM_cAll_d04_mBR0_ch01", "field genre is 'xBR'"),
])
def test_parse_sequence_name_errors(bad, match):
    with pytest.raises(DatasetError, match=match):
        parse_sequence_name(bad)


def test_tempo_from_music_id():
    assert tempo_from_music_id("mHO5") == 135.0  # 110 + 5 * 5
    assert tempo_from_music_id("mHO0") == 110.0
    assert tempo_from_music_id("mBR0") == 80.0  # 80 + 10 * 0
    assert tempo_from_music_id("mKR2") == 100.0
    assert tempo_from_music_id("mWA9") == 170.0
    with pytest.raises(DatasetError, match="music id 'BR0'"):
        tempo_from_music_id("BR0")


# --- motion files ----------------------------------------------------------------------------

def test_load_motion_values(tmp_path):
    data = make_motion(13, seed=3)
    m = load_motion(dump(tmp_path / "a.pkl", data))
    assert m.poses.shape == (13, 24, 3) and m.poses.dtype == np.float64
    assert m.trans.shape == (13, 3) and m.trans.dtype == np.float64
    assert m.fps == 60 and m.n_frames == 13
    assert m.scaling == pytest.approx(SCALING)
    np.testing.assert_allclose(m.trans, data["smpl_trans"].astype(np.float64) / SCALING, rtol=1e-12)
    np.testing.assert_array_equal(m.poses.reshape(13, 72), data["smpl_poses"].astype(np.float64))
    # (N, 24, 3) storage gives the same motion
    data3 = dict(data, smpl_poses=data["smpl_poses"].reshape(13, 24, 3))
    m3 = load_motion(dump(tmp_path / "b.pkl", data3))
    np.testing.assert_array_equal(m3.poses, m.poses)


def test_load_motion_errors(tmp_path):
    good = make_motion(6, seed=0)
    with pytest.raises(MotionFormatError, match="missing.pkl: motion file not found"):
        load_motion(tmp_path / "missing.pkl")

    whole = pickle.dumps(good)
    (tmp_path / "trunc.pkl").write_bytes(whole[: len(whole) // 2])
    with pytest.raises(MotionFormatError, match="trunc.pkl: not a readable .*truncated or corrupt"):
        load_motion(tmp_path / "trunc.pkl")
    (tmp_path / "junk.pkl").write_bytes(b"\x00\x01 this is not a pickle")
    with pytest.raises(MotionFormatError, match="junk.pkl: not a readable"):
        load_motion(tmp_path / "junk.pkl")

    kp = dump(tmp_path / "kp.pkl", {"keypoints3d": np.zeros((6, 17, 3)),
                                    "keypoints3d_optim": np.zeros((6, 17, 3))})
    with pytest.raises(MotionFormatError, match="kp.pkl: this is an AIST\\+\\+ keypoints3d file, "
                                                "not a motion file"):
        load_motion(kp)
    with pytest.raises(MotionFormatError, match=r"other.pkl: missing keys \['smpl_trans'"):
        load_motion(dump(tmp_path / "other.pkl", {"smpl_poses": good["smpl_poses"]}))
    with pytest.raises(MotionFormatError, match="list.pkl: expected a dict"):
        load_motion(dump(tmp_path / "list.pkl", [1, 2, 3]))

    bad_poses = dict(good, smpl_poses=np.zeros((6, 70), np.float32))
    with pytest.raises(MotionFormatError, match=r"poses.pkl: smpl_poses has shape \(6, 70\)"):
        load_motion(dump(tmp_path / "poses.pkl", bad_poses))
    bad_trans = dict(good, smpl_trans=np.zeros((5, 3), np.float32))
    with pytest.raises(MotionFormatError, match=r"trans.pkl: smpl_trans has shape \(5, 3\), expected \(6, 3\)"):
        load_motion(dump(tmp_path / "trans.pkl", bad_trans))
    nan = dict(good, smpl_trans=good["smpl_trans"].copy())
    nan["smpl_trans"][2, 1] = np.nan
    with pytest.raises(MotionFormatError, match="nan.pkl: smpl_trans has 1 non-finite"):
        load_motion(dump(tmp_path / "nan.pkl", nan))
    zero = dict(good, smpl_scaling=np.array([0.0]))
    with pytest.raises(MotionFormatError, match="scale.pkl: smpl_scaling is \\[0.0\\], expected one positive"):
        load_motion(dump(tmp_path / "scale.pkl", zero))


class _Evil:
    def __reduce__(self):
        return (os.system, ("echo pwned",))


def test_load_motion_refuses_code_in_pickles(tmp_path):
    path = dump(tmp_path / "evil.pkl", {"smpl_poses": _Evil()})
    with pytest.raises(MotionFormatError, match="evil.pkl: .*refusing to load"):
        load_motion(path)


# --- downsampling and bones ------------------------------------------------------------------

def test_downsample_keeps_every_sixth_frame_from_zero(tmp_path):
    data = make_motion(485, seed=1)
    m = load_motion(dump(tmp_path / "m.pkl", data))
    d = downsample_motion(m, fps=10)
    assert d.fps == 10 and d.n_frames == 81  # ceil(485 / 6)
    np.testing.assert_array_equal(d.poses, m.poses[0::6])
    np.testing.assert_array_equal(d.trans[40], m.trans[240])  # frame i at 10 fps = time i / 10 s
    with pytest.raises(DatasetError, match="fps=7: the motion's 60 fps must be an integer multiple"):
        downsample_motion(m, fps=7)


def test_motion_to_bones_zero_pose_is_rest_skeleton(tmp_path):
    data = make_motion(4, seed=2)
    data["smpl_poses"][:] = 0.0
    m = load_motion(dump(tmp_path / "rest.pkl", data))
    bones, root = motion_to_bones(m)
    rest = sk.REST_OFFSETS[1:] / np.linalg.norm(sk.REST_OFFSETS[1:], axis=-1, keepdims=True)
    np.testing.assert_allclose(bones, np.broadcast_to(rest, (4, 23, 3)), atol=1e-12)
    # SMPL places the pelvis at trans + J0 (trans in metres = smpl_trans / smpl_scaling)
    np.testing.assert_allclose(root, data["smpl_trans"] / SCALING + sk.SMPL_J0, rtol=1e-6)


def test_motion_to_bones_global_rotation(tmp_path):
    # 90 degrees about +y maps +x to -z and +z to +x: every bone turns the same way
    data = make_motion(2, seed=4)
    data["smpl_poses"][:] = 0.0
    data["smpl_poses"][:, 1] = np.pi / 2
    bones, _ = motion_to_bones(load_motion(dump(tmp_path / "turn.pkl", data)))
    rest = sk.REST_OFFSETS[1:] / np.linalg.norm(sk.REST_OFFSETS[1:], axis=-1, keepdims=True)
    expected = np.stack([rest[:, 2], rest[:, 1], -rest[:, 0]], axis=-1)
    np.testing.assert_allclose(bones[0], expected, atol=1e-6)


# --- dataset folder --------------------------------------------------------------------------

def test_splits_and_ignore_list(tiny):
    aist, music = tiny
    ds = AistDataset(aist, music)
    assert ds.ignore_list == sorted(IGNORED)  # trailing space stripped, blank lines dropped
    assert ds.sequences("train") == [s for s in SPLITS["train"] if s not in IGNORED]
    assert ds.sequences("train", drop_ignored=False) == SPLITS["train"]
    assert ds.sequences("val") == SPLITS["val"]
    assert ds.sequences("test") == SPLITS["test"]  # the file has no final newline
    seq = SPLITS["val"][0]
    assert ds.music_path(seq) == music / "mBR0.wav"
    assert ds.music_id(seq) == "mBR0"
    m = ds.load_motion(POSES_AS_24x3)
    assert m.poses.shape == (MOTION_FRAMES[POSES_AS_24x3], 24, 3)
    assert downsample_motion(m, fps=10).n_frames == 80
    assert set(EXPECTED_FRAMES) == set(MOTION_FRAMES)


def test_dataset_errors(tiny, tmp_path):
    aist, music = tiny
    with pytest.raises(DatasetError, match="nowhere: AIST\\+\\+ folder not found"):
        AistDataset(tmp_path / "nowhere", music)
    (tmp_path / "empty").mkdir()
    with pytest.raises(DatasetError, match="motions: missing"):
        AistDataset(tmp_path / "empty", music)
    with pytest.raises(DatasetError, match="nomusic: music folder not found"):
        AistDataset(aist, tmp_path / "nomusic")
    ds = AistDataset(aist, music)
    with pytest.raises(DatasetError, match="split 'dev': expected one of"):
        ds.sequences("dev")

    (tmp_path / "music").mkdir()
    with pytest.raises(DatasetError, match="mBR0.wav: music file of sequence gBR_sBM_cAll_d05_mBR0_ch04 not found"):
        AistDataset(aist, tmp_path / "music").music_path(SPLITS["val"][0])


def test_split_listing_missing_motion(tiny, tmp_path):
    aist, music = tiny
    root = tmp_path / "broken"
    (root / "motions").mkdir(parents=True)
    (root / "splits").mkdir()
    seq = SPLITS["val"][0]
    (root / "motions" / f"{seq}.pkl").write_bytes((aist / "motions" / f"{seq}.pkl").read_bytes())
    (root / "splits" / "crossmodal_val.txt").write_text(f"{seq}\ngPO_sBM_cAll_d11_mPO3_ch07\n")
    (root / "splits" / "crossmodal_test.txt").write_text("not_a_sequence\n")
    ds = AistDataset(root, music)
    assert ds.ignore_list == []  # no ignore_list.txt: nothing ignored
    with pytest.raises(DatasetError, match="crossmodal_val.txt: lists sequence gPO_sBM_cAll_d11_mPO3_ch07 but"):
        ds.sequences("val")
    with pytest.raises(DatasetError, match="crossmodal_test.txt: sequence name 'not_a_sequence'"):
        ds.sequences("test")
    with pytest.raises(DatasetError, match="crossmodal_train.txt: split file not found"):
        ds.sequences("train")
