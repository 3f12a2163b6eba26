"""Procedural dataset: AIST++ layout, determinism, physics of the dances, beats of the music."""

from __future__ import annotations

import json
import pickle
import re
from pathlib import Path

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter1d
from scipy.signal import argrelextrema

from danceanyway.cli import main
from danceanyway.data.synth import write_example_song, write_synthetic_dataset
from danceanyway.data.synth_dance import (
    GENRES, KNEE_RANGE, MOVES, generate_dance, key_to_pose, plan_moves,
)
from danceanyway.data.synth_music import aist_music_bpm, synthesize_song
from danceanyway.errors import ConfigError, OutputExistsError
from danceanyway.skeleton import PARENTS, REST_OFFSETS, forward_kinematics

NAME_RE = re.compile(r"^g([A-Z]{2})_s(BM|FM)_cAll_d(\d\d)_m([A-Z]{2})([0-5])_ch(\d\d)$")
SEQ, SECONDS, SEED = 3, 8, 3


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("synth") / "ds"
    write_synthetic_dataset(out, sequences=SEQ, seconds=SECONDS, seed=SEED, progress=False)
    return out


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _load(root: Path, name: str) -> dict:
    with open(root / "motions" / f"{name}.pkl", "rb") as fh:
        return pickle.load(fh)


def _joints(motion: dict) -> np.ndarray:
    poses = motion["smpl_poses"].reshape(-1, 24, 3).astype(np.float64)
    trans = motion["smpl_trans"].astype(np.float64) / float(motion["smpl_scaling"][0])
    return forward_kinematics(poses, trans, add_j0=True)


def _names(root: Path) -> list[str]:
    return sorted(p.stem for p in (root / "motions").glob("*.pkl"))


def test_layout_is_exactly_aist(dataset):
    names = _names(dataset)
    assert len(names) == SEQ
    music = {NAME_RE.match(n).group(4) + NAME_RE.match(n).group(5) for n in names}
    expected = ({f"motions/{n}.pkl" for n in names} | {f"wav/m{m}.wav" for m in music}
                | {f"splits/crossmodal_{s}.txt" for s in ("train", "val", "test")}
                | {"ignore_list.txt", "synth.json"})
    assert set(_files(dataset)) == expected
    splits = {s: (dataset / "splits" / f"crossmodal_{s}.txt").read_text().split() for s in ("train", "val", "test")}
    assert sorted(sum(splits.values(), [])) == names  # a partition of the sequences
    assert all(len(v) >= 1 for v in splits.values())


def test_names_parse_and_tempo_follows_the_music_id(dataset):
    info = json.loads((dataset / "synth.json").read_text())
    for name in _names(dataset):
        m = NAME_RE.match(name)
        assert m is not None, name
        assert m.group(1) == m.group(4)  # dance genre = music genre, as in AIST++
        assert f"g{m.group(1)}" in GENRES
        mid = f"m{m.group(4)}{m.group(5)}"
        d = int(m.group(5))
        assert info["music"][mid]["bpm"] == (110 + 5 * d if m.group(4) == "HO" else 80 + 10 * d)
    assert aist_music_bpm("mHO2") == 120.0 and aist_music_bpm("mBR5") == 130.0


def test_motion_file_contents(dataset):
    for name in _names(dataset):
        motion = _load(dataset, name)
        assert set(motion) == {"smpl_poses", "smpl_trans", "smpl_scaling", "smpl_loss"}
        assert motion["smpl_poses"].shape == (SECONDS * 60, 72) and motion["smpl_poses"].dtype == np.float32
        assert motion["smpl_trans"].shape == (SECONDS * 60, 3) and motion["smpl_trans"].dtype == np.float32
        assert motion["smpl_scaling"].shape == (1,) and 90 <= motion["smpl_scaling"][0] <= 100
        # AIST++ stores scaled translations: metres x ~95.
        assert np.abs(motion["smpl_trans"][:, 1]).max() > 20


def test_same_seed_gives_identical_bytes(dataset, tmp_path):
    again = tmp_path / "again"
    write_synthetic_dataset(again, sequences=SEQ, seconds=SECONDS, seed=SEED, progress=False)
    assert _files(again) == _files(dataset)
    other = tmp_path / "other"
    write_synthetic_dataset(other, sequences=SEQ, seconds=SECONDS, seed=SEED + 1, progress=False)
    assert _files(other) != _files(dataset)


def test_feet_on_floor_bones_rigid_dancer_in_arena(dataset):
    rest = np.linalg.norm(REST_OFFSETS[1:], axis=1)
    for name in _names(dataset):
        j = _joints(_load(dataset, name))
        feet = j[:, [7, 8, 10, 11], 1]
        assert feet.min() > -1e-3
        # The supporting foot touches the floor on most frames (all but flights).
        assert np.mean(feet.min(axis=1) < 1e-3) > 0.8
        lengths = np.linalg.norm(j[:, 1:] - j[:, list(PARENTS[1:])], axis=-1)
        np.testing.assert_allclose(lengths, np.broadcast_to(rest, lengths.shape), atol=1e-4)
        assert np.linalg.norm(j[:, 0, [0, 2]], axis=1).max() < 2.0


def test_joint_limits():
    rng = np.random.default_rng(0)
    d = generate_dance(beat_times=0.3 + 0.5 * np.arange(20), n_frames=600, genre="gBR", rng=rng)
    for knee in (4, 5):
        aa = d.poses[:, knee]
        # Knees rotate about their x axis only, forwards, within the limit (+ the on-beat bounce).
        assert np.abs(aa[:, 1:]).max() < 1e-9
        assert aa[:, 0].min() >= -1e-9 and np.rad2deg(aa[:, 0].max()) <= KNEE_RANGE[1] + 1e-6
    j = forward_kinematics(d.poses, d.pelvis)
    for sh, el, wr in ((16, 18, 20), (17, 19, 21)):
        upper, fore = j[:, el] - j[:, sh], j[:, wr] - j[:, el]
        cos = np.sum(upper * fore, -1) / np.linalg.norm(upper, axis=-1) / np.linalg.norm(fore, axis=-1)
        assert np.rad2deg(np.arccos(np.clip(cos, -1, 1))).max() < 160  # elbow flexion < 160 degrees


def test_music_beats_are_recovered_by_librosa(dataset):
    import librosa
    import soundfile as sf

    info = json.loads((dataset / "synth.json").read_text())
    for mid, meta in info["music"].items():
        y, sr = sf.read(dataset / "wav" / f"{mid}.wav", dtype="float32")
        assert sr == meta["sample_rate"] and len(y) == SECONDS * sr
        tempo, beats = librosa.beat.beat_track(y=y, sr=sr, hop_length=512, units="time")
        assert abs(float(np.atleast_1d(tempo)[0]) - meta["bpm"]) / meta["bpm"] < 0.03
        truth = np.array(meta["beat_times"])
        assert np.mean([np.abs(truth - b).min() for b in beats]) < 0.05
        np.testing.assert_allclose(np.diff(truth), 60.0 / meta["bpm"], atol=2e-6)  # stored to 1 us


def _speed_minima(joints: np.ndarray, fps: int) -> np.ndarray:
    speed = gaussian_filter1d(np.linalg.norm(np.diff(joints, axis=0), axis=-1).mean(axis=1), 2.0)
    return (argrelextrema(speed, np.less)[0] + 0.5) / fps


def test_dance_is_beat_aligned(dataset):
    info = json.loads((dataset / "synth.json").read_text())
    for name in _names(dataset):
        mid = name.split("_")[4]
        period = 60.0 / info["music"][mid]["bpm"]
        beats = np.array(info["music"][mid]["beat_times"])
        beats = beats[(beats > 0.3) & (beats < SECONDS - 0.3)]
        minima = _speed_minima(_joints(_load(dataset, name)), 60)

        def mean_gap(b: np.ndarray) -> float:
            return float(np.mean([np.abs(minima - x).min() for x in b]) / period)

        assert mean_gap(beats) < 0.25
        # Oracle that it can fail: the off-beats (half a beat later) are far from the hits.
        assert mean_gap(beats + period / 2) > 0.3


def test_vocabulary_and_genres_differ():
    assert len(MOVES) >= 12 and len(GENRES) >= 4
    for move in MOVES.values():
        assert 1 <= move.beats <= 2 and all(0 <= k.phase < move.beats for k in move.keys)
        for k in move.keys:  # mirroring twice is the identity, and it really swaps sides
            np.testing.assert_allclose(key_to_pose(k.mirrored().mirrored()), key_to_pose(k), atol=1e-12)

    def freq(genre: str) -> dict[str, float]:
        plan = plan_moves(n_beats=4000, genre=genre, rng=np.random.default_rng(1))
        names = [n for n, _ in plan]
        return {m: names.count(m) / len(names) for m in MOVES}

    br, po = freq("gBR"), freq("gPO")
    assert br["jump"] > 2 * po["jump"] and po["arm_wave"] > 2 * br["arm_wave"]
    assert 0.5 * sum(abs(br[m] - po[m]) for m in MOVES) > 0.2  # total variation distance
    # Mirroring: a left kick lifts the left foot, its mirror the right one.
    kick = MOVES["kick_front"].keys[0]
    for key, up, down in ((kick, 10, 11), (kick.mirrored(), 11, 10)):
        j = forward_kinematics(key_to_pose(key), np.zeros(3))
        assert j[up, 1] > j[down, 1] + 0.3


def test_same_rng_same_dance_and_song():
    a = synthesize_song(bpm=100, seconds=3, rng=np.random.default_rng(5))
    b = synthesize_song(bpm=100, seconds=3, rng=np.random.default_rng(5))
    assert np.array_equal(a.waveform, b.waveform) and len(a.waveform) == 3 * 22050
    assert a.waveform.dtype == np.float32 and np.abs(a.waveform).max() <= 0.9
    d1 = generate_dance(beat_times=a.beat_times, n_frames=120, genre="gHO", rng=np.random.default_rng(2))
    d2 = generate_dance(beat_times=a.beat_times, n_frames=120, genre="gHO", rng=np.random.default_rng(2))
    assert np.array_equal(d1.poses, d2.poses) and np.array_equal(d1.pelvis, d2.pelvis)


def test_destination_rules(tmp_path):
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    with pytest.raises(OutputExistsError, match="not a synthetic dataset"):
        write_synthetic_dataset(foreign, sequences=3, seconds=2, seed=0, progress=False)
    write_synthetic_dataset(foreign, sequences=3, seconds=2, seed=0, overwrite=True, progress=False)
    assert (foreign / "notes.txt").read_text() == "mine" and len(_names(foreign)) == 3

    ours = tmp_path / "ours"
    write_synthetic_dataset(ours, sequences=6, seconds=2, seed=0, progress=False)
    (ours / "motions" / "user_file.pkl").write_bytes(b"x")
    write_synthetic_dataset(ours, sequences=6, seconds=2, seed=0, progress=False)  # the same again: allowed
    with pytest.raises(OutputExistsError, match="holds another synthetic dataset .seed 0, 6 sequences of 2 s.; "
                                                "pass --overwrite"):
        write_synthetic_dataset(ours, sequences=3, seconds=2, seed=1, progress=False)
    assert len(_names(ours)) == 7  # nothing was deleted
    write_synthetic_dataset(ours, sequences=3, seconds=2, seed=1, overwrite=True, progress=False)
    info = json.loads((ours / "synth.json").read_text())
    listed = {Path(f).stem for f in info["files"] if f.startswith("motions/")}
    assert set(_names(ours)) == listed | {"user_file"}  # stale synth files gone, user file kept

    a_file = tmp_path / "file"
    a_file.write_text("x")
    with pytest.raises(OutputExistsError, match="not a folder"):
        write_synthetic_dataset(a_file, sequences=3, seconds=2, seed=0, progress=False)


@pytest.mark.parametrize("kwargs, match", [
    ({"sequences": 2}, "sequences must be"),
    ({"seconds": 1.0}, "seconds must be"),
    ({"seconds": 1e7}, "seconds must be from 2 to 3600"),  # 3.21 TiB asked for, before (issue 20)
    ({"seconds": 3601}, "seconds must be from 2 to 3600"),
    ({"sequences": 10**6}, "sequences must be at most 10000"),
    ({"seed": -1}, "seed must be"),
])
def test_writer_argument_errors(tmp_path, kwargs, match):
    args = {"sequences": 3, "seconds": 2.0, "seed": 0, **kwargs}
    with pytest.raises(ConfigError, match=match):
        write_synthetic_dataset(tmp_path / "x", progress=False, **args)


def test_generator_argument_errors():
    rng = np.random.default_rng(0)
    with pytest.raises(ConfigError, match="genre 'gXX'"):
        generate_dance(beat_times=np.arange(4.0), n_frames=10, genre="gXX", rng=rng)
    with pytest.raises(ConfigError, match="beat_times"):
        generate_dance(beat_times=np.array([1.0]), n_frames=10, genre="gBR", rng=rng)
    with pytest.raises(ConfigError, match="n_frames"):
        generate_dance(beat_times=np.arange(4.0), n_frames=0, genre="gBR", rng=rng)
    with pytest.raises(ConfigError, match="bpm must be"):
        synthesize_song(bpm=20, seconds=2, rng=rng)
    with pytest.raises(ConfigError, match="sample_rate must be"):
        synthesize_song(bpm=100, seconds=2, sample_rate=8000, rng=rng)
    with pytest.raises(ConfigError, match="seconds must be"):
        synthesize_song(bpm=100, seconds=0, rng=rng)
    with pytest.raises(ConfigError, match="music id 'BR0'"):
        aist_music_bpm("BR0")


def test_example_song(tmp_path):
    import soundfile as sf

    path = write_example_song(tmp_path / "song.wav", seconds=3, seed=0)
    y, sr = sf.read(path)
    assert sr == 22050 and len(y) == 3 * 22050 and np.abs(y).max() > 0.5
    assert write_example_song(tmp_path / "again.wav", seconds=3, seed=0).read_bytes() == path.read_bytes()


def test_cli(tmp_path, capsys):
    out = tmp_path / "cli"
    assert main(["synth-data", str(out), "--sequences", "3", "--seconds", "2", "--seed", "4", "--quiet"]) == 0
    assert "wrote 3 sequences" in capsys.readouterr().out and len(_names(out)) == 3
    assert main(["synth-data", str(out), "--sequences", "1", "--quiet"]) == 1
    assert "sequences must be" in capsys.readouterr().err


def test_the_aist_reader_loads_the_synthetic_dataset_unchanged(dataset):
    from danceanyway.data.aist import AistDataset, downsample_motion, motion_to_bones
    from danceanyway.skeleton import REST_BONE_LENGTHS, bones_to_joints

    reader = AistDataset(dataset, dataset / "wav")
    listed = []
    for split in ("train", "val", "test"):
        names = (dataset / "splits" / f"crossmodal_{split}.txt").read_text().split()
        seqs = reader.sequences(split, drop_ignored=False)
        assert seqs == names and seqs  # every split non-empty, in file order
        listed += seqs
    assert sorted(listed) == _names(dataset)
    for seq in listed:
        raw = _load(dataset, seq)
        motion = reader.load_motion(seq)
        assert motion.fps == 60 and motion.n_frames == SECONDS * 60
        np.testing.assert_allclose(motion.rotations.reshape(-1, 72), raw["smpl_poses"], atol=1e-6)
        np.testing.assert_allclose(motion.trans, raw["smpl_trans"] / raw["smpl_scaling"][0], rtol=1e-6)
        assert reader.music_path(seq).is_file()
        # model-rate bones rebuild the SMPL-model joints exactly (rest lengths, floor at y = 0)
        low = downsample_motion(motion, fps=10)
        bones, root = motion_to_bones(low)
        assert bones.shape == (SECONDS * 10, 23, 3)
        np.testing.assert_allclose(bones_to_joints(bones, root, lengths=REST_BONE_LENGTHS),
                                   _joints(raw)[::6], atol=1e-5)
