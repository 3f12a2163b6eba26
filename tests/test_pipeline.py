"""Music -> dance: upsampling, seeds, the npz layout and the generate pipeline end to end.

The model is the real DanceAnyWayModel at the tiny preset with random weights (what is tested
is the pipeline, not the dance quality); songs are synthetic click tracks.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from danceanyway.errors import (
    AudioError, CheckpointError, ConfigError, MotionFormatError, OutputExistsError,
)
from danceanyway.skeleton import (
    PARENTS, REST_BONE_LENGTHS, bones_to_joints, forward_kinematics, joints_to_bones,
)

SR = 15360  # AudioConfig().sample_rate: no resampling in tests


# --------------------------------------------------------------------------------------------
# Helpers shared with test_generate_cli.py


def click_track(path: Path, *, seconds: float, bpm: float = 120.0, sr: int = SR) -> Path:
    """A decaying 1 kHz click on every beat (first at 0.25 s), plus faint noise."""
    import soundfile as sf

    t = np.arange(int(seconds * sr)) / sr
    y = 0.001 * np.random.default_rng(0).standard_normal(t.size)
    click = np.sin(2 * np.pi * 1000 * t[: int(0.05 * sr)]) * np.exp(-t[: int(0.05 * sr)] * 80)
    for onset in np.arange(0.25, seconds, 60.0 / bpm):
        i = int(onset * sr)
        seg = y[i:i + click.size]
        seg += 0.8 * click[: seg.size]
    sf.write(path, y.astype(np.float32), sr)
    return path


def make_model_file(path: Path, *, seed_bank_size: int = 3) -> Path:
    """A tiny random-initialised model file with a seed bank of idle poses swaying their arms."""
    import torch

    from danceanyway.checkpoint import save_checkpoint
    from danceanyway.config import AudioConfig, ClipConfig, ModelConfig
    from danceanyway.models import DanceAnyWayModel
    from danceanyway.seeds import idle_seed

    torch.manual_seed(0)
    model = DanceAnyWayModel(ModelConfig.preset("tiny"))
    clip = ClipConfig()
    base = idle_seed(seed_frames=clip.seed_frames)
    bones = np.repeat(base.bones[None], seed_bank_size, axis=0).astype(np.float64)
    for i in range(seed_bank_size):  # distinct entries: different arm swings
        phase = np.linspace(0, np.pi, clip.seed_frames) * (i + 1) * 0.2
        bones[i, :, 17, 1] += 0.3 * np.sin(phase)
    bones /= np.linalg.norm(bones, axis=-1, keepdims=True)
    payload = model.model_payload(
        audio_config=AudioConfig(), clip_config=clip, stages=("bps", "rps", "traj"),
        seed_bank={
            "bones": torch.tensor(bones, dtype=torch.float32),
            "root": torch.tensor(np.repeat(base.root[None], seed_bank_size, 0), dtype=torch.float32),
        },
    )
    save_checkpoint(path, payload)
    return path


@pytest.fixture(scope="module")
def assets(tmp_path_factory):
    root = tmp_path_factory.mktemp("pipeline")
    return {
        "model": make_model_file(root / "tiny.pt"),
        "short": click_track(root / "short.wav", seconds=3.0),
        "long": click_track(root / "long.wav", seconds=25.0),
        "root": root,
    }


@pytest.fixture(scope="module")
def loaded(assets):
    from danceanyway.pipeline import load_model

    return load_model(assets["model"], device="cpu")


@pytest.fixture(scope="module")
def short30(assets, loaded):
    from danceanyway.pipeline import generate

    return generate(assets["short"], model=loaded, fps=30, seed=1)


@pytest.fixture(scope="module")
def long10(assets, loaded):
    from danceanyway.pipeline import generate

    return generate(assets["long"], model=loaded, fps=10, seed=0)


def bone_lengths(joints: np.ndarray) -> np.ndarray:
    return np.linalg.norm(joints[..., 1:, :] - joints[..., list(PARENTS[1:]), :], axis=-1)


# --------------------------------------------------------------------------------------------
# Upsampling


def _spinning_bones(n: int, *, step: float) -> np.ndarray:
    """Every bone, laid horizontal, turns about y at ``step`` radians per frame: a great circle."""
    from danceanyway.skeleton import REST_OFFSETS

    rest = REST_OFFSETS[1:] * np.array([1.0, 0.0, 1.0])
    rest /= np.linalg.norm(rest, axis=-1, keepdims=True)
    angles = np.arange(n) * step
    c, s = np.cos(angles), np.sin(angles)
    rot = np.zeros((n, 3, 3))
    rot[:, 0, 0], rot[:, 0, 2], rot[:, 1, 1], rot[:, 2, 0], rot[:, 2, 2] = c, s, 1, -s, c
    return np.einsum("nij,kj->nki", rot, rest)


@pytest.mark.parametrize("factor", [3, 6])
def test_upsample_bones_is_slerp_and_keeps_lengths(factor):
    from danceanyway.upsample import upsample_bones, upsample_root

    bones = _spinning_bones(8, step=0.3)
    up = upsample_bones(bones, factor=factor)
    assert up.shape == (8 * factor, 23, 3)
    np.testing.assert_array_equal(up[::factor], bones)  # model frames pass through
    # Constant angular speed: slerp lands exactly on the intermediate angles.
    expected = _spinning_bones(7 * factor + 1, step=0.3 / factor)
    np.testing.assert_allclose(up[: 7 * factor + 1], expected, atol=1e-9)
    np.testing.assert_allclose(up[7 * factor + 1:], np.repeat(bones[-1:], factor - 1, 0))
    root = np.linspace([0, 1, 0], [0.7, 1.1, -0.35], 8)
    joints = bones_to_joints(up, upsample_root(root, factor=factor))
    np.testing.assert_allclose(bone_lengths(joints), np.broadcast_to(REST_BONE_LENGTHS, (8 * factor, 23)), atol=1e-6)


@pytest.mark.parametrize("method", ["cubic", "linear"])
def test_upsample_root_passes_through_and_is_exact_on_lines(method):
    from danceanyway.upsample import upsample_root

    root = np.linspace([0.0, 0.9, 0.0], [1.0, 0.9, 2.0], 10)
    up = upsample_root(root, factor=3, method=method)
    np.testing.assert_array_equal(up[::3], root)
    np.testing.assert_allclose(up[:28], np.linspace(root[0], root[-1], 28), atol=1e-12)
    wiggly = np.random.default_rng(0).normal(size=(12, 3))
    np.testing.assert_array_equal(upsample_root(wiggly, factor=6, method=method)[::6], wiggly)


def test_upsample_rejects_bad_rates():
    from danceanyway.upsample import upsample_factor, upsample_root

    assert upsample_factor(model_fps=10, fps=60) == 6
    with pytest.raises(ConfigError, match="fps=25: expected a positive multiple of the model rate 10"):
        upsample_factor(model_fps=10, fps=25)
    with pytest.raises(ConfigError, match="method='quintic'"):
        upsample_root(np.zeros((3, 3)), factor=3, method="quintic")


# --------------------------------------------------------------------------------------------
# Seeds


def test_idle_seed_stands_on_the_floor_with_lowered_arms():
    from danceanyway.seeds import idle_seed
    from danceanyway.skeleton import JOINT_INDEX

    seed = idle_seed(seed_frames=20)
    assert seed.bones.shape == (20, 23, 3) and seed.root.shape == (20, 3)
    joints = bones_to_joints(seed.bones, seed.root)
    assert abs(joints[..., 1].min()) < 1e-6  # lowest joint on the floor
    np.testing.assert_allclose(np.diff(joints, axis=0), 0.0)  # held still
    for side in ("left", "right"):
        assert joints[0, JOINT_INDEX[f"{side}_wrist"], 1] < joints[0, JOINT_INDEX[f"{side}_shoulder"], 1] - 0.3


def _moving_poses(n: int) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(n)[:, None]
    poses = np.zeros((n, 24, 3))
    poses[:, 18] = np.hstack([0 * t, 0 * t, 0.8 * np.sin(t / 7.0)])  # left elbow swings
    poses[:, 4] = np.hstack([0.5 * np.sin(t / 11.0), 0 * t, 0 * t])  # left knee
    trans = np.hstack([0.01 * t, 0.9 + 0 * t, 0.005 * t])
    return poses, trans


def test_seed_from_aist_pkl_matches_its_60fps_frames(tmp_path):
    from danceanyway.motion.formats.pkl import write_aist_pkl
    from danceanyway.seeds import load_seed

    poses, root = _moving_poses(150)
    path = write_aist_pkl(tmp_path / "m.pkl", rotations=poses, root=root, scaling=93.0)
    seed = load_seed(path, seed_frames=20, model_fps=10)
    bones, pelvis = joints_to_bones(forward_kinematics(poses[::6][:20], root[::6][:20]))
    np.testing.assert_allclose(seed.bones, bones, atol=1e-5)
    np.testing.assert_allclose(seed.root[:, 1], pelvis[:, 1], atol=1e-5)
    np.testing.assert_allclose(seed.root[:, [0, 2]], pelvis[:, [0, 2]] - pelvis[0, [0, 2]], atol=1e-5)
    assert seed.source == str(path)


def test_seed_from_bvh_and_npz_round_trip(tmp_path):
    from danceanyway.motion.formats.bvh import write_bvh
    from danceanyway.motion.formats.npz import write_npz
    from danceanyway.seeds import load_seed

    poses, root = _moving_poses(70)  # 30 fps -> 23 model frames
    bvh = write_bvh(tmp_path / "m.bvh", rotations=poses, root=root, fps=30)
    seed = load_seed(bvh, seed_frames=20, model_fps=10)
    bones, _ = joints_to_bones(forward_kinematics(poses[::3][:20], root[::3][:20]))
    np.testing.assert_allclose(seed.bones, bones, atol=1e-4)

    joints10 = forward_kinematics(poses[::3], root[::3])
    b10, r10 = joints_to_bones(joints10)
    meta = {"fps": 10, "model_fps": 10, "duration": 2.4, "checkpoint_sha256": None, "seed": 0,
            "package_version": "0", "music": None}
    npz = write_npz(tmp_path / "d.npz", joints=joints10, bones=b10, root=r10,
                    beat_times=np.zeros(0), metadata=meta)
    seed = load_seed(npz, seed_frames=20, model_fps=10)
    np.testing.assert_allclose(seed.bones, b10[:20], atol=1e-5)


def test_short_seed_motion_is_padded_at_the_front(tmp_path):
    from danceanyway.seeds import seed_from_joints

    poses, root = _moving_poses(5)
    joints = forward_kinematics(poses, root)
    seed = seed_from_joints(joints, fps=10, seed_frames=20, model_fps=10, source="x")
    bones, _ = joints_to_bones(joints)
    np.testing.assert_allclose(seed.bones[-5:], bones, atol=1e-6)  # ends on the motion's end
    np.testing.assert_allclose(seed.bones[:15], np.repeat(bones[:1], 15, 0), atol=1e-6)


def test_seed_bank_draw_is_deterministic_and_validated():
    from danceanyway.seeds import bank_seed, idle_seed

    base = idle_seed(seed_frames=20)
    bank = {"bones": np.stack([base.bones] * 5), "root": np.stack([base.root + i for i in range(5)])}
    picks = {bank_seed(bank, seed=s, seed_frames=20).source for s in range(30)}
    assert len(picks) > 1
    assert bank_seed(bank, seed=7, seed_frames=20).source == bank_seed(bank, seed=7, seed_frames=20).source
    with pytest.raises(CheckpointError, match=r"seed_bank has bones \(5, 20, 23, 3\).*expected \(S, 10, 23, 3\)"):
        bank_seed(bank, seed=0, seed_frames=10)


def test_bad_seed_files_name_the_file(tmp_path):
    import pickle

    from danceanyway.seeds import load_seed

    with pytest.raises(MotionFormatError, match="nope.pkl: seed motion file not found"):
        load_seed(tmp_path / "nope.pkl", seed_frames=20, model_fps=10)
    kp = tmp_path / "kp.pkl"
    kp.write_bytes(pickle.dumps({"keypoints3d": np.zeros((3, 17, 3))}))
    with pytest.raises(MotionFormatError, match="kp.pkl: this is an AIST\\+\\+ keypoints3d file"):
        load_seed(kp, seed_frames=20, model_fps=10)
    txt = tmp_path / "motion.txt"
    txt.write_text("hello")
    with pytest.raises(MotionFormatError, match="motion.txt: unknown seed motion format '.txt'"):
        load_seed(txt, seed_frames=20, model_fps=10)
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip")
    with pytest.raises(MotionFormatError, match="junk.npz: cannot read npz"):
        load_seed(junk, seed_frames=20, model_fps=10)
    bvh = tmp_path / "broken.bvh"
    bvh.write_text("HIERARCHY\nROOT hips\n{")
    with pytest.raises(MotionFormatError, match="broken.bvh"):
        load_seed(bvh, seed_frames=20, model_fps=10)
    from danceanyway.seeds import seed_from_joints

    with pytest.raises(MotionFormatError, match="x: joint positions contain NaN"):
        seed_from_joints(np.full((3, 24, 3), np.nan), fps=10, seed_frames=20, model_fps=10, source="x")


# --------------------------------------------------------------------------------------------
# npz layout


def test_npz_layout_round_trip_and_errors(tmp_path):
    from danceanyway.motion.formats.npz import read_npz, write_npz

    meta = {"fps": 30, "model_fps": 10, "duration": 0.2, "checkpoint_sha256": "ab", "seed": 3,
            "package_version": "0.1.0", "music": "song.wav"}
    args = dict(joints=np.zeros((6, 24, 3)), bones=np.ones((2, 23, 3)), root=np.zeros((2, 3)),
                beat_times=np.array([0.5]), metadata=meta)
    path = write_npz(tmp_path / "d.npz", **args)
    with np.load(path) as raw:  # plain arrays only: readable without allow_pickle
        assert sorted(raw.files) == ["beat_times", "bones", "joints", "metadata", "root"]
        assert json.loads(str(raw["metadata"]))["seed"] == 3
    back = read_npz(path)
    assert back["joints"].shape == (6, 24, 3) and back["metadata"] == meta
    with pytest.raises(OutputExistsError, match="d.npz: already exists"):
        write_npz(path, **args)
    with pytest.raises(MotionFormatError, match=r"metadata lacks \['seed'\]"):
        write_npz(tmp_path / "e.npz", **{**args, "metadata": {k: v for k, v in meta.items() if k != "seed"}})
    with pytest.raises(MotionFormatError, match=r"root has shape \(3, 3\); expected \(2, 3\)"):
        write_npz(tmp_path / "f.npz", **{**args, "root": np.zeros((3, 3))})
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(MotionFormatError, match="other.npz: not a danceanyway dance"):
        read_npz(tmp_path / "other.npz")


# --------------------------------------------------------------------------------------------
# generate


def test_dance_shapes_at_every_fps(assets, loaded, short30):
    from danceanyway.pipeline import generate

    d10 = generate(assets["short"], model=loaded, fps=10, seed=1)
    d60 = generate(assets["short"], model=loaded, fps=60, seed=1)
    for dance, fps in ((d10, 10), (short30, 30), (d60, 60)):
        assert dance.fps == fps and dance.model_fps == 10
        assert dance.bones.shape == (30, 23, 3) and dance.root.shape == (30, 3)
        assert dance.joints.shape == (30 * fps // 10, 24, 3)
        assert dance.rotations.shape == dance.joints.shape
        assert dance.metadata["fps"] == fps and dance.metadata["duration"] == pytest.approx(3.0)
        np.testing.assert_allclose(bone_lengths(dance.joints), np.broadcast_to(REST_BONE_LENGTHS, dance.joints.shape[:1] + (23,)), atol=1e-5)
        assert dance.joints[..., 1].min() > -1e-5  # feet never below the floor
    # Same seed: same model-rate dance at every output rate, and it is the 10 fps output.
    np.testing.assert_array_equal(d10.bones, d60.bones)
    np.testing.assert_allclose(d60.joints[::6], d10.joints, atol=1e-5)
    np.testing.assert_allclose(short30.joints[::3], bones_to_joints(short30.bones, short30.root), atol=1e-5)
    # The rotations drive the same skeleton.
    np.testing.assert_allclose(forward_kinematics(d60.rotations, d60.joints[:, 0]), d60.joints, atol=1e-5)


def test_short_song_starts_with_the_seed_and_beats_are_saved(short30, loaded):
    from danceanyway.seeds import bank_seed

    seed = bank_seed(loaded.seed_bank, seed=1, seed_frames=20)
    assert short30.metadata["windows"] == 1 and short30.metadata["seed_motion"] == seed.source
    np.testing.assert_allclose(short30.bones[:20], seed.bones, atol=1e-4)
    # Click track at 120 BPM from 0.25 s: beats every 0.5 s.
    assert short30.metadata["beats"] == "detected"
    assert len(short30.beat_times) >= 4
    np.testing.assert_allclose(np.diff(short30.beat_times), 0.5, atol=0.11)


def test_long_song_chains_windows_without_jumps(long10):
    assert long10.metadata["windows"] == 5  # 250 frames: 70 + 4 * 50 (last one cropped)
    assert long10.bones.shape == (250, 23, 3)
    boundary = np.array([20 + 50 * w - 1 for w in range(1, 5)])  # step: last seed -> first new frame
    inside = np.setdiff1d(np.arange(20, 249), boundary)
    # The pose (joints relative to the pelvis) and the root trajectory, each continuous.
    pose = long10.joints - long10.joints[:, :1]
    speed = np.linalg.norm(np.diff(pose, axis=0), axis=-1).mean(axis=-1)
    assert speed[boundary].max() <= 1.5 * np.percentile(speed[inside], 99)
    root_step = np.linalg.norm(np.diff(long10.root, axis=0), axis=-1)
    assert root_step[boundary].max() <= 1.5 * np.percentile(root_step[inside], 99) + 1e-6


def test_same_seed_same_dance_other_seed_other_dance(assets, loaded, short30):
    from danceanyway.pipeline import generate

    again = generate(assets["short"], model=loaded, fps=30, seed=1)
    np.testing.assert_array_equal(again.joints, short30.joints)
    other = generate(assets["short"], model=loaded, fps=30, seed=2, seed_motion="idle")
    idle = generate(assets["short"], model=loaded, fps=30, seed=3, seed_motion="idle")
    assert np.abs(other.joints[60:] - idle.joints[60:]).max() > 1e-3  # noise differs after the seed
    np.testing.assert_allclose(other.bones[:20], idle.bones[:20], atol=1e-6)  # same idle seed


def test_start_end_select_part_of_the_song(assets, loaded):
    from danceanyway.pipeline import generate

    dance = generate(assets["long"], model=loaded, fps=10, start=10.0, end=12.5, seed_motion="idle")
    assert dance.bones.shape[0] == 25
    assert dance.metadata["start"] == pytest.approx(10.0) and dance.metadata["end"] == pytest.approx(12.5)
    assert dance.beat_times.min() >= 0 and dance.beat_times.max() < 2.5
    with pytest.raises(ConfigError, match=r"long.wav: start=30 s, end=25 s do not select.*<= 25.000 s"):
        generate(assets["long"], model=loaded, start=30.0)
    with pytest.raises(ConfigError, match=r"start=5.0, end=2.0: expected start < end"):
        generate(assets["long"], model=loaded, start=5.0, end=2.0)
    with pytest.raises(ConfigError, match=r"start=-1.0: expected seconds >= 0"):
        generate(assets["long"], model=loaded, start=-1.0)


def test_silent_music_dances_on_a_grid_with_a_warning(tmp_path, loaded):
    import soundfile as sf

    from danceanyway.pipeline import generate

    path = tmp_path / "silence.wav"
    sf.write(path, np.zeros(SR * 3, dtype=np.float32), SR)
    with pytest.warns(UserWarning, match="silence.wav: no beats detected.*120 BPM grid"):
        dance = generate(path, model=loaded, fps=10, seed_motion="idle")
    assert dance.metadata["beats"] == "grid"
    np.testing.assert_allclose(dance.beat_times, [0.0, 0.5, 1.0, 1.5, 2.0, 2.5])
    assert np.isfinite(dance.joints).all()


def test_saved_files_reproduce_the_joints(tmp_path, short30):
    import pickle

    from danceanyway.motion.formats.bvh import bvh_forward_kinematics, read_bvh
    from danceanyway.motion.formats.npz import read_npz
    from danceanyway.skeleton import JOINT_NAMES

    npz = read_npz(short30.save(tmp_path / "d.npz"))
    np.testing.assert_allclose(npz["joints"], short30.joints)
    for key in ("fps", "model_fps", "duration", "checkpoint_sha256", "seed", "package_version", "music"):
        assert npz["metadata"][key] == short30.metadata[key]
    assert len(npz["metadata"]["checkpoint_sha256"]) == 64

    bvh = read_bvh(short30.save(tmp_path / "d.bvh"))
    order = [bvh.names.index(n) for n in JOINT_NAMES]
    joints = bvh_forward_kinematics(bvh)[:, order] / 100.0
    assert abs(bvh.frame_time - 1 / 30) < 1e-6
    assert np.abs(joints - short30.joints).max() < 1e-3  # 1 mm

    with open(short30.save(tmp_path / "d.pkl"), "rb") as fh:
        smpl = pickle.load(fh)
    poses = np.asarray(smpl["smpl_poses"]).reshape(-1, 24, 3)
    trans = np.asarray(smpl["smpl_trans"]) / np.asarray(smpl["smpl_scaling"]).reshape(-1)[0]
    pkl_joints = forward_kinematics(poses, trans, add_j0=True)
    # AIST++ pickles are 60 fps whatever the dance's rate: every other frame is a 30 fps frame
    assert pkl_joints.shape[0] == 2 * short30.joints.shape[0]
    assert np.abs(pkl_joints[::2] - short30.joints).max() < 1e-2  # 1 cm

    with pytest.raises(OutputExistsError, match="d.npz: already exists"):
        short30.save(tmp_path / "d.npz")
    short30.save(tmp_path / "d.npz", overwrite=True)
    with pytest.raises(ConfigError, match=r"d.fbx: unknown output format '.fbx'"):
        short30.save(tmp_path / "d.fbx")


def test_check_inputs_names_the_argument(assets, loaded, tmp_path):
    from danceanyway.pipeline import generate

    song = assets["short"]
    with pytest.raises(AudioError, match="missing.wav: music file not found"):
        generate(tmp_path / "missing.wav", model=loaded)
    with pytest.raises(ConfigError, match=r"fps=0: expected a positive integer"):
        generate(song, model=loaded, fps=0)
    with pytest.raises(ConfigError, match=r"fps=25: expected a positive multiple of the model rate 10"):
        generate(song, model=loaded, fps=25)
    with pytest.raises(ConfigError, match=r"seed=-1: expected an integer"):
        generate(song, model=loaded, seed=-1)
    with pytest.raises(ConfigError, match=r"device='tpu'"):
        generate(song, model=loaded, device="tpu")
    with pytest.raises(CheckpointError, match="none.pt: checkpoint not found"):
        generate(song, checkpoint=tmp_path / "none.pt")
    with pytest.raises(ConfigError, match="checkpoint and model: pass one"):
        generate(song, checkpoint=assets["model"], model=loaded)
    with pytest.raises(MotionFormatError, match="gone.bvh: seed motion file not found"):
        generate(song, model=loaded, seed_motion=tmp_path / "gone.bvh")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"garbage")
    with pytest.raises(CheckpointError, match="bad.pt: not a readable checkpoint"):
        generate(song, checkpoint=bad)
    with pytest.raises(ConfigError, match="travel='wings': expected one of feet, predictor"):
        generate(song, model=loaded, travel="wings")


def test_travel_from_the_feet_or_the_predictor(assets, loaded, long10):
    from danceanyway.floor import FLOOR_SOFT_RADIUS, feet_travel
    from danceanyway.pipeline import generate

    assert long10.metadata["travel"] == "feet"
    feet = feet_travel(long10.bones.astype(np.float64), start=long10.root[0, [0, 2]])
    path = long10.root[:, [0, 2]].astype(np.float64)
    # The stance foot's path, step for step, until the floor's edge turns it (same step lengths).
    inside = np.linalg.norm(feet - feet[0], axis=-1) < FLOOR_SOFT_RADIUS
    first_out = int(np.argmin(inside)) if not inside.all() else len(inside)
    np.testing.assert_allclose(path[:first_out], feet[:first_out], atol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(np.diff(path, axis=0), axis=-1),
                               np.linalg.norm(np.diff(feet, axis=0), axis=-1), atol=1e-5)
    predicted = generate(assets["long"], model=loaded, fps=10, seed=0, travel="predictor")
    assert predicted.metadata["travel"] == "predictor"
    np.testing.assert_allclose(predicted.root[:, 1], long10.root[:, 1], atol=1e-5)  # heights: the predictor's
    assert np.abs(predicted.root[:, [0, 2]] - long10.root[:, [0, 2]]).max() > 1e-3


def test_a_start_later_in_the_song_meets_the_same_noise(assets, loaded):
    """The noise is a field over the song's time: a dance of [5, 25) s and one of [10, 25) s get the
    same noise at the same song second (the dances still differ: their seeds and windows do)."""
    import dataclasses

    from danceanyway.pipeline import generate

    calls = []
    real = loaded.model.window_step

    class Recording:
        def __getattr__(self, name):
            return getattr(loaded.model, name)

        def window_step(self, **kwargs):
            calls.append(kwargs["noise"][0].clone())
            return real(**kwargs)

    spy = dataclasses.replace(loaded, model=Recording())
    generate(assets["long"], model=spy, fps=10, seed=5, start=5.0)
    first_run = calls[:]
    calls.clear()
    generate(assets["long"], model=spy, fps=10, seed=5, start=10.0)
    # Run 1's window 1 starts at song frame 50 + 50 = 100; run 2's window 0 at song frame 100.
    np.testing.assert_array_equal(first_run[1].numpy(), calls[0].numpy())


def test_training_checkpoint_is_refused(tmp_path):
    from danceanyway.checkpoint import save_checkpoint
    from danceanyway.pipeline import load_model

    path = save_checkpoint(tmp_path / "train.pt", {"kind": "train", "model_config": {}, "state_dict": {}})
    with pytest.raises(CheckpointError, match="train.pt: kind='train', expected a model file"):
        load_model(path, device="cpu")


def test_window_plan_and_trajectory_chaining():
    from danceanyway.config import ClipConfig
    from danceanyway.pipeline import chain_trajectories, window_starts

    clip = ClipConfig()
    assert window_starts(30, clip=clip).tolist() == [0]
    assert window_starts(70, clip=clip).tolist() == [0]
    assert window_starts(71, clip=clip).tolist() == [0, 50]
    assert window_starts(250, clip=clip).tolist() == [0, 50, 100, 150, 200]
    # Each window walks +x at 1 cm/frame from its own origin: chained, the walk never restarts.
    local = np.zeros((3, 70, 3))
    local[:, :, 0] = np.arange(70) * 0.01
    local[:, :, 1] = 0.9
    root = chain_trajectories(local, starts=np.array([0, 50, 100]), clip=clip, total=170)
    np.testing.assert_allclose(root[:, 0], np.arange(170) * 0.01, atol=1e-12)
    np.testing.assert_allclose(root[:, 1], 0.9)


def test_no_bps_ablation_model_skips_bps(assets, loaded):
    import dataclasses

    from danceanyway.models import DanceAnyWayModel
    from danceanyway.pipeline import generate

    calls = []

    class Counting:
        def __init__(self, net):
            self.net = net

        def __call__(self, **kwargs):
            calls.append(kwargs["beat_mask"].clone())
            return self.net(**kwargs)

    class Wrapped:
        def __init__(self, model):
            self.cfg = model.cfg
            self.bps = lambda **kw: pytest.fail("BPS must not run for a no-bps model")
            self.rps = Counting(model.rps)
            self.traj = model.traj

        def to(self, device):
            return self

        def eval(self):
            return self

        def window_step(self, **kwargs):
            return DanceAnyWayModel.window_step(self, **kwargs)

    ablated = dataclasses.replace(loaded, model=Wrapped(loaded.model), ablation="no-bps")
    dance = generate(assets["short"], model=ablated, fps=10, seed_motion="idle")
    assert dance.metadata["ablation"] == "no-bps" and len(calls) == 1
    assert not calls[0][0, 3:].any()  # only seed beat slots are visible to RPS
