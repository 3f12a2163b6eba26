"""AIST++ dataset: names, downsampling, bones, splits, ignore list, music files (its pickles: test_motion)."""

from __future__ import annotations

import os

import numpy as np
import pytest

from danceanyway import skeleton as sk
from danceanyway.data import AistDataset, downsample_motion, motion_to_bones, parse_sequence_name
from danceanyway.errors import DatasetError
from danceanyway.motion import read_motion

from fixtures.aist import (
    EXPECTED_FRAMES, IGNORED, MOTION_FRAMES, POSES_AS_24x3, SCALING, SPLITS, make_motion,
    write_tiny_aist,
)
from fixtures.pickles import dump


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return write_tiny_aist(tmp_path_factory.mktemp("tiny"))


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


# --- downsampling and bones ------------------------------------------------------------------

def test_downsample_keeps_every_sixth_frame_from_zero(tmp_path):
    data = make_motion(485, seed=1)
    m = read_motion(dump(tmp_path / "m.pkl", data))
    d = downsample_motion(m, fps=10)
    assert d.fps == 10 and d.n_frames == 81  # ceil(485 / 6)
    np.testing.assert_array_equal(d.rotations, m.rotations[0::6])
    np.testing.assert_array_equal(d.trans[40], m.trans[240])  # frame i at 10 fps = time i / 10 s
    with pytest.raises(DatasetError, match="fps=7: the motion's 60 fps must be an integer multiple"):
        downsample_motion(m, fps=7)


def test_motion_to_bones_zero_pose_is_rest_skeleton(tmp_path):
    data = make_motion(4, seed=2)
    data["smpl_poses"][:] = 0.0
    m = read_motion(dump(tmp_path / "rest.pkl", data))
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
    bones, _ = motion_to_bones(read_motion(dump(tmp_path / "turn.pkl", data)))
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
    assert m.rotations.shape == (MOTION_FRAMES[POSES_AS_24x3], 24, 3)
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
