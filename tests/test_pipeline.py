"""Music -> dance: the generate pipeline end to end.

Upsampling, seeds and the npz layout have their own files (test_upsample.py, test_seeds.py,
test_npz.py).

The model is the real DanceAnyWayModel at the tiny preset with random weights (what is tested
is the pipeline, not the dance quality); songs are synthetic click tracks.
"""

from __future__ import annotations

import numpy as np
import pytest

from danceanyway.errors import (
    AudioError, CheckpointError, ConfigError, MotionFormatError, OutputExistsError,
)
from danceanyway.skeleton import REST_BONE_LENGTHS, forward_kinematics

from fixtures.audio import SR, click_track
from fixtures.motion import bone_lengths


@pytest.fixture(scope="module")
def assets(tmp_path_factory, tiny_model):
    root = tmp_path_factory.mktemp("pipeline")
    return {
        "model": tiny_model,
        "short": click_track(root / "short.wav", seconds=3.0),
        "long": click_track(root / "long.wav", seconds=25.0),
        "root": root,
    }


@pytest.fixture(scope="module")
def loaded(assets):
    from danceanyway.model_file import load_model

    return load_model(assets["model"], device="cpu")


@pytest.fixture(scope="module")
def short30(assets, loaded):
    from danceanyway.dancer import generate

    return generate(assets["short"], model=loaded, fps=30, seed=1)


@pytest.fixture(scope="module")
def long10(assets, loaded):
    from danceanyway.dancer import generate

    return generate(assets["long"], model=loaded, fps=10, seed=0)


def test_dance_shapes_at_every_fps(assets, loaded, short30):
    from danceanyway.dancer import generate
    from danceanyway.upsample import output_motion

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
    # The saved model-rate motion is the dance before grounding: output_motion makes the joints.
    joints30, _ = output_motion(short30.bones.astype(np.float64), short30.root.astype(np.float64), factor=3,
                                model_fps=10)
    np.testing.assert_allclose(short30.joints, joints30, atol=1e-5)
    # The rotations drive the same skeleton.
    np.testing.assert_allclose(forward_kinematics(d60.rotations, d60.joints[:, 0]), d60.joints, atol=1e-5)


def test_short_song_starts_with_the_seed_and_beats_are_saved(assets, short30, loaded):
    from danceanyway.pipeline import song_key
    from danceanyway.seeds import bank_seed

    # the bank's window for this song and seed
    seed = bank_seed(loaded.seed_bank, seed=1, seed_frames=20, song_key=song_key(assets["short"]))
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
    from danceanyway.dancer import generate

    again = generate(assets["short"], model=loaded, fps=30, seed=1)
    np.testing.assert_array_equal(again.joints, short30.joints)
    other = generate(assets["short"], model=loaded, fps=30, seed=2, seed_motion="idle")
    idle = generate(assets["short"], model=loaded, fps=30, seed=3, seed_motion="idle")
    assert np.abs(other.joints[60:] - idle.joints[60:]).max() > 1e-3  # noise differs after the seed
    np.testing.assert_allclose(other.bones[:20], idle.bones[:20], atol=1e-6)  # same idle seed


def test_start_end_select_part_of_the_song(assets, loaded):
    from danceanyway.dancer import generate

    dance = generate(assets["long"], model=loaded, fps=10, start=10.0, end=12.5, seed_motion="idle")
    assert dance.bones.shape[0] == 25
    assert dance.metadata["start"] == pytest.approx(10.0) and dance.metadata["end"] == pytest.approx(12.5)
    assert dance.beat_times.min() >= 0 and dance.beat_times.max() < 2.5
    with pytest.raises(AudioError, match=r"long.wav: start=30 s, end=25 s do not select.*<= 25.000 s"):
        generate(assets["long"], model=loaded, start=30.0)
    with pytest.raises(ConfigError, match=r"start=5.0, end=2.0: expected start < end"):
        generate(assets["long"], model=loaded, start=5.0, end=2.0)
    with pytest.raises(ConfigError, match=r"start=-1.0: expected seconds >= 0"):
        generate(assets["long"], model=loaded, start=-1.0)


def test_silent_music_dances_on_a_grid_with_a_warning(tmp_path, loaded):
    import soundfile as sf

    from danceanyway.dancer import generate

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
    from danceanyway.dancer import generate

    song = assets["short"]
    with pytest.raises(AudioError, match="missing.wav: music file not found"):
        generate(tmp_path / "missing.wav", model=loaded)
    import danceanyway.pipeline as pipeline

    def unreadable(path):
        raise PermissionError(13, "Permission denied", str(path))

    with pytest.MonkeyPatch.context() as mp:  # a file that exists but cannot be read (root reads any)
        mp.setattr(pipeline, "file_sha256", unreadable)
        with pytest.raises(AudioError, match=r"short\.wav: cannot read the music file \(Permission denied\)"):
            generate(song, model=loaded)
    for fps in (0, 25, 20, 10**6):  # the CLI's rates only: 10**6 fps would ask for gigabytes
        with pytest.raises(ConfigError, match=rf"fps={fps}: expected one of 10, 30, 60"):
            generate(song, model=loaded, fps=fps)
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
    for model, kind in (("x", "str"), (5, "int"), ({"model": loaded}, "dict")):
        with pytest.raises(ConfigError, match=rf"^model: got a {kind}, expected a LoadedModel"):
            generate(song, model=model)


def test_travel_from_the_feet_or_the_predictor(assets, loaded, monkeypatch):
    from danceanyway import floor, pipeline
    from danceanyway.floor import FLOOR_SOFT_RADIUS, feet_travel
    from danceanyway.dancer import generate

    # Without the take's turn and the turn back (tests/test_choreography.py), the path is the feet's.
    monkeypatch.setattr(pipeline, "take_turns", lambda key, *, frames, fps: np.zeros(frames))
    monkeypatch.setattr(floor, "HOME_TURN", 0.0)
    long10 = generate(assets["long"], model=loaded, fps=10, seed=0)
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

    from danceanyway.dancer import generate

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
    from danceanyway.model_file import load_model

    path = save_checkpoint(tmp_path / "train.pt", {"kind": "train", "model_config": {}, "state_dict": {}})
    with pytest.raises(CheckpointError, match="train.pt: kind='train', expected a model file"):
        load_model(path, device="cpu")


def test_window_plan_and_trajectory_chaining():
    from danceanyway.config import ClipConfig
    from danceanyway.windows import chain_trajectories, window_starts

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
    from danceanyway.dancer import generate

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
