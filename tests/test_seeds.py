"""Seed motions: the idle pose, a seed bank draw, and seeds read from pkl, bvh and npz files."""

from __future__ import annotations

import numpy as np
import pytest

from danceanyway.errors import CheckpointError, MotionFormatError
from danceanyway.skeleton import bones_to_joints, forward_kinematics, joints_to_bones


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
    bad = [  # (file, bytes, what the one line says)
        ("kp.pkl", pickle.dumps({"keypoints3d": np.zeros((3, 17, 3))}),
         "kp.pkl: this is an AIST\\+\\+ keypoints3d file"),
        ("motion.txt", b"hello", "motion.txt: unknown seed motion format '.txt'"),
        ("junk.npz", b"not a zip", "junk.npz: cannot read npz"),
        ("broken.bvh", b"HIERARCHY\nROOT hips\n{", "broken.bvh"),
    ]
    for name, data, message in bad:
        (tmp_path / name).write_bytes(data)
        with pytest.raises(MotionFormatError, match=message):
            load_seed(tmp_path / name, seed_frames=20, model_fps=10)
    from danceanyway.seeds import seed_from_joints

    with pytest.raises(MotionFormatError, match="x: joint positions contain NaN"):
        seed_from_joints(np.full((3, 24, 3), np.nan), fps=10, seed_frames=20, model_fps=10, source="x")


def test_each_song_draws_its_own_seed_bank_window_and_keeps_it(tmp_path, capsys):
    """With one seed, two songs open with different windows of the bank (before, every song
    danced with seed 0 opened with the same 2 s); the same song always opens the same way, and
    a batch of songs gives each the window it gets alone."""
    import json

    from danceanyway import generate
    from danceanyway.cli import main
    from fixtures.audio import click_track
    from fixtures.models import make_model_file

    model = make_model_file(tmp_path / "bank8.pt", seed_bank_size=8)
    songs = [click_track(tmp_path / f"song{i}.wav", seconds=3.0, bpm=96 + 8 * i) for i in range(4)]
    alone = {s.stem: generate(s, checkpoint=model, seed=0).metadata["seed_motion"] for s in songs}
    assert len(set(alone.values())) > 1, alone
    assert generate(songs[0], checkpoint=model, seed=0).metadata["seed_motion"] == alone["song0"]
    # a copy of a song is the same song
    twin = tmp_path / "twin.wav"
    twin.write_bytes(songs[0].read_bytes())
    assert generate(twin, checkpoint=model, seed=0).metadata["seed_motion"] == alone["song0"]
    out = tmp_path / "out"
    code = main(["generate", *map(str, songs), "--checkpoint", str(model), "--format", "npz", "-o", str(out), "--quiet"])
    assert code == 0, capsys.readouterr().err
    for song in songs:
        with np.load(out / f"{song.stem}.npz") as npz:
            assert json.loads(str(npz["metadata"]))["seed_motion"] == alone[song.stem]


def test_two_songs_with_one_seed_are_two_takes_not_one(tmp_path, capsys):
    """A take's noise and clock phase are drawn from the seed and the song: the same music in
    two files (bytes differ, samples do not) and the same seed pose dance differently, and
    only the song's draws can make them differ; a batch dances each song as it does alone."""
    import soundfile as sf

    from danceanyway import generate
    from danceanyway.cli import main
    from danceanyway.windows import seed_phase, song_noise
    from fixtures.audio import click_track
    from fixtures.models import make_model_file

    model = make_model_file(tmp_path / "m.pt")
    song = click_track(tmp_path / "song.wav", seconds=8.0, bpm=110)
    y, sr = sf.read(song, dtype="float32")
    other = tmp_path / "other.wav"
    sf.write(other, y.astype(np.float64), sr, subtype="DOUBLE")  # the same samples, other bytes
    a, b = (generate(p, checkpoint=model, seed=0, seed_motion="idle") for p in (song, other))
    np.testing.assert_array_equal(a.beat_times, b.beat_times)  # the same music to the networks
    assert not np.allclose(a.bones, b.bones, atol=1e-3)
    assert not np.allclose(song_noise(0, first=0, frames=50, dim=4, song_key=1),
                           song_noise(0, first=0, frames=50, dim=4, song_key=2))
    assert len({seed_phase(0, period=3000, song_key=k) for k in range(20)}) > 15
    # the same file and seed are the same take, alone or in a batch
    np.testing.assert_array_equal(generate(song, checkpoint=model, seed=0, seed_motion="idle").bones, a.bones)
    out = tmp_path / "out"
    code = main(["generate", str(song), str(other), "--checkpoint", str(model), "--seed-pose", "idle",
                 "--format", "npz", "-o", str(out), "--quiet"])
    assert code == 0, capsys.readouterr().err
    for path, alone in ((song, a), (other, b)):
        with np.load(out / f"{path.stem}.npz") as npz:
            np.testing.assert_allclose(npz["bones"], alone.bones, atol=1e-6)
