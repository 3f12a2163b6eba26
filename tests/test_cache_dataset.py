"""Preprocessing cache (prepare, resume, interruption), the clip dataset and `danceanyway prepare`."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
import torch

from danceanyway import audio
from danceanyway import skeleton as sk
from danceanyway.cli import main
from danceanyway.config import AudioConfig, ClipConfig
from danceanyway.data import (
    ClipDataset, count_clips, load_entry, prepare_cache, read_cache_index,
)
from danceanyway.motion import read_motion
from danceanyway.data import cache as cache_mod
from danceanyway.errors import DatasetError
from danceanyway.io import TEMP_MARK

from fixtures.aist import EXPECTED_FRAMES, IGNORED, MUSIC_SECONDS, SPLITS, write_tiny_aist

ALL = [s for split in ("train", "val", "test") for s in SPLITS[split]]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return write_tiny_aist(tmp_path_factory.mktemp("tiny"))


@pytest.fixture(scope="module")
def cache(tiny, tmp_path_factory):
    aist, music = tiny
    out = tmp_path_factory.mktemp("cache") / "c"
    report = prepare_cache(out, {"aist": aist, "music": music}, progress=False)
    return out, report


def count_calls(monkeypatch):
    calls = []
    real = cache_mod.load_features

    def counting(path, **kw):
        calls.append(path)
        return real(path, **kw)

    monkeypatch.setattr(cache_mod, "load_features", counting)
    return calls


def hidden_files(out):
    return sorted(p.name for p in out.rglob(".*"))


# --- prepare ---------------------------------------------------------------------------------

def test_index_contents(cache):
    out, report = cache
    assert report.written == ALL and report.skipped == []
    index = read_cache_index(out)
    assert index == report.index
    assert index["format"] == "danceanyway-cache" and index["version"] == 1
    assert index["audio_config"] == AudioConfig().to_dict()
    assert index["splits"] == SPLITS  # as listed, ignored sequences included
    assert index["ignore"] == sorted(IGNORED)
    for seq, expected in EXPECTED_FRAMES.items():
        entry = index["sequences"][seq]
        assert entry["frames"] == expected == min(entry["motion_frames"], entry["audio_frames"])
        assert entry["music"] == seq.split("_")[4]
        assert entry["audio_frames"] == int(MUSIC_SECONDS[entry["music"]] * 10)  # n // hop


def test_entry_matches_motion_oracle(tiny, cache):
    aist, _ = tiny
    out, _ = cache
    seq = "gPO_sFM_cAll_d10_mPO1_ch02"  # audio (70 frames) shorter than motion (80)
    entry = load_entry(out / "seqs" / f"{seq}.npz", audio_config=AudioConfig())
    m = read_motion(aist / "motions" / f"{seq}.pkl")
    T = EXPECTED_FRAMES[seq]
    joints = sk.forward_kinematics(m.rotations[::6][:T], m.trans[::6][:T], add_j0=True)
    bones, root = sk.joints_to_bones(joints)
    assert entry["bones"].dtype == np.float32 and entry["bones"].shape == (T, 23, 3)
    np.testing.assert_allclose(entry["bones"], bones, atol=1e-6)
    np.testing.assert_allclose(entry["root"], m.trans[::6][:T] + sk.SMPL_J0, atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(entry["bones"], axis=-1), 1.0, atol=1e-5)
    assert entry["mfcc"].shape == (T, 60) and entry["chroma"].shape == (T, 12)
    assert entry["onset"].shape == (T,) and entry["beats"].dtype == np.int64
    # the features are the song's own, cropped: same as extracting the whole song
    feats = audio.load_features(tiny[1] / "mPO1.wav", config=AudioConfig())
    np.testing.assert_allclose(entry["mfcc"], feats.mfcc[:T], rtol=1e-5, atol=1e-4)
    np.testing.assert_array_equal(entry["beats"], feats.beats[feats.beats < T])
    # 90 BPM click track: one beat every 60 / 90 s = 6.67 frames
    assert np.median(np.diff(entry["beats"])) == pytest.approx(6.67, abs=1.0)


def test_rerun_skips_everything(tiny, cache, monkeypatch):
    aist, music = tiny
    out, _ = cache
    mtimes = {p.name: p.stat().st_mtime_ns for p in (out / "seqs").iterdir()}
    calls = count_calls(monkeypatch)
    report = prepare_cache(out, {"aist": aist, "music": music}, progress=False)
    assert report.written == [] and report.skipped == ALL
    assert calls == []  # no audio re-extracted
    assert {p.name: p.stat().st_mtime_ns for p in (out / "seqs").iterdir()} == mtimes


def test_features_once_per_song(tiny, tmp_path, monkeypatch):
    aist, music = tiny
    calls = count_calls(monkeypatch)
    report = prepare_cache(tmp_path / "c", {"aist": aist, "music": music}, progress=False)
    assert report.written == ALL
    # 5 sequences, 4 songs: the train and val sequences on mBR0 share one extraction
    assert sorted(p.name for p in calls) == ["mBR0.wav", "mHO5.wav", "mLO2.wav", "mPO1.wav"]


def test_interruption_leaves_no_partial_entry(tiny, tmp_path, monkeypatch):
    aist, music = tiny
    out = tmp_path / "c"
    calls = count_calls(monkeypatch)
    real_savez = np.savez
    writes = []

    def interrupted(fh, **arrays):  # np.savez into an entry's temporary file
        if writes:  # the second entry dies half-way through its temp file
            fh.write(b"PK\x03\x04 half an npz")
            raise KeyboardInterrupt
        writes.append(fh.name)
        real_savez(fh, **arrays)

    monkeypatch.setattr(np, "savez", interrupted)
    with pytest.raises(KeyboardInterrupt):
        prepare_cache(out, {"aist": aist, "music": music}, progress=False)
    assert sorted(p.name for p in (out / "seqs").iterdir()) == [f"{ALL[0]}.npz"]
    assert not (out / "index.json").exists()
    assert hidden_files(out) == []

    monkeypatch.setattr(np, "savez", real_savez)
    calls.clear()
    report = prepare_cache(out, {"aist": aist, "music": music}, progress=False)
    assert report.skipped == [ALL[0]] and report.written == ALL[1:]
    # only the songs of the 4 missing entries are extracted
    assert sorted(p.name for p in calls) == ["mBR0.wav", "mHO5.wav", "mLO2.wav", "mPO1.wav"]
    assert hidden_files(out) == []
    assert read_cache_index(out)["sequences"].keys() == set(ALL)


def test_damaged_entry_and_stale_temp_are_repaired(tiny, cache, tmp_path):
    aist, music = tiny
    out = tmp_path / "c"
    shutil.copytree(cache[0], out)
    victim = out / "seqs" / f"{ALL[1]}.npz"
    victim.write_bytes(victim.read_bytes()[:100])  # truncated by something outside this package
    stale = out / "seqs" / f".{ALL[2]}.npz.{TEMP_MARK}abc12345.npz"
    stale.write_bytes(b"left by a killed run")
    notes = out / "seqs" / ".notes.txt"  # the user's: kept
    notes.write_text("mine")
    with pytest.raises(DatasetError, match=f"{ALL[1]}.npz: unreadable cache entry"):
        load_entry(victim, audio_config=AudioConfig())
    report = prepare_cache(out, {"aist": aist, "music": music}, progress=False)
    assert report.written == [ALL[1]]
    assert hidden_files(out) == [".notes.txt"]
    assert load_entry(victim, audio_config=AudioConfig())["bones"].shape == (EXPECTED_FRAMES[ALL[1]], 23, 3)


def test_other_audio_config_is_refused(tiny, cache, tmp_path):
    aist, music = tiny
    out = tmp_path / "c"
    shutil.copytree(cache[0], out)
    other = AudioConfig(n_mfcc=13)
    with pytest.raises(DatasetError, match="c: prepared with audio config .*use a new --out folder"):
        prepare_cache(out, {"aist": aist, "music": music}, audio_config=other, progress=False)
    (out / "index.json").unlink()  # entries carry their config too
    with pytest.raises(DatasetError, match=f"{ALL[0]}.npz: prepared with a different audio config"):
        prepare_cache(out, {"aist": aist, "music": music}, audio_config=other, progress=False)
    with pytest.raises(DatasetError, match="prepared with audio config"):
        load_entry(out / "seqs" / f"{ALL[0]}.npz", audio_config=other)


def test_missing_music_fails_before_any_work(tiny, tmp_path):
    aist, _ = tiny
    (tmp_path / "music").mkdir()
    with pytest.raises(DatasetError, match="mBR0.wav: music file of sequence"):
        prepare_cache(tmp_path / "c", {"aist": aist, "music": tmp_path / "music"}, progress=False)
    assert not (tmp_path / "c").exists()


def test_read_cache_index_errors(tmp_path):
    with pytest.raises(DatasetError, match="nope: cache folder not found"):
        read_cache_index(tmp_path / "nope")
    with pytest.raises(DatasetError, match="index.json: not found"):
        read_cache_index(tmp_path)
    (tmp_path / "index.json").write_text("{not json")
    with pytest.raises(DatasetError, match="index.json: not valid JSON"):
        read_cache_index(tmp_path)
    (tmp_path / "index.json").write_text(json.dumps({"format": "something-else"}))
    with pytest.raises(DatasetError, match="index.json: format is 'something-else', expected 'danceanyway-cache'"):
        read_cache_index(tmp_path)
    (tmp_path / "index.json").write_text(json.dumps({"format": "danceanyway-cache", "version": 9}))
    with pytest.raises(DatasetError, match="index.json: cache version 9"):
        read_cache_index(tmp_path)
    (tmp_path / "index.json").write_text(json.dumps({"format": "danceanyway-cache", "version": 1}))
    with pytest.raises(DatasetError, match="index.json: missing key 'audio_config'"):
        read_cache_index(tmp_path)


def test_load_entry_shape_errors(cache, tmp_path):
    entry = dict(np.load(cache[0] / "seqs" / f"{ALL[0]}.npz"))
    bad = dict(entry, chroma=entry["chroma"][:, :5])
    np.savez(tmp_path / "chroma.npz", **bad)
    with pytest.raises(DatasetError, match=r"chroma.npz: chroma has shape \(81, 5\), expected \(81, 12\)"):
        load_entry(tmp_path / "chroma.npz", audio_config=AudioConfig())
    bad = dict(entry, beats=np.array([3, 81]))
    np.savez(tmp_path / "beats.npz", **bad)
    with pytest.raises(DatasetError, match=r"beats.npz: beats must lie in \[0, 81\)"):
        load_entry(tmp_path / "beats.npz", audio_config=AudioConfig())
    del entry["onset"]
    np.savez(tmp_path / "lack.npz", **entry)
    with pytest.raises(DatasetError, match=r"lack.npz: cache entry lacks arrays \['onset'\]"):
        load_entry(tmp_path / "lack.npz", audio_config=AudioConfig())


# --- dataset ---------------------------------------------------------------------------------

def test_clip_counts():
    clip = ClipConfig()
    assert [count_clips(n, clip=clip) for n in (69, 70, 74, 75, 81, 90)] == [0, 1, 1, 2, 3, 5]


def test_dataset_items(cache):
    out, _ = cache
    ds = ClipDataset(out, "train")
    train = [s for s in SPLITS["train"] if s not in IGNORED]
    assert ds.sequences == train and ds.skipped == []
    # floor((T - 70) / 5) + 1 clips per sequence: T = 81 -> 3, T = 70 -> 1
    assert len(ds) == 3 + 1
    assert [(ds[i]["seq"], ds[i]["start"]) for i in range(len(ds))] == [
        (train[0], 0), (train[0], 5), (train[0], 10), (train[1], 0)]
    item = ds[2]
    for key, shape, dtype in [
        ("bones", (70, 23, 3), torch.float32), ("root", (70, 3), torch.float32),
        ("mfcc", (70, 60), torch.float32), ("chroma", (70, 12), torch.float32),
        ("onset", (70,), torch.float32), ("beat_frames", (20,), torch.int64),
        ("beat_mask", (20,), torch.bool), ("seed_beat_mask", (20,), torch.bool),
    ]:
        assert item[key].shape == shape and item[key].dtype == dtype, key
    entry = load_entry(out / "seqs" / f"{train[0]}.npz", audio_config=AudioConfig())
    np.testing.assert_array_equal(item["bones"].numpy(), entry["bones"][10:80])
    np.testing.assert_array_equal(item["mfcc"].numpy(), entry["mfcc"][10:80])
    item["bones"].zero_()  # items are copies: the cache in memory is untouched
    assert ds[2]["bones"].abs().sum() > 0


def test_beat_slots_consistent_with_beats(cache):
    out, _ = cache
    clip = ClipConfig()
    ds = ClipDataset(out, "val")
    assert len(ds) == count_clips(EXPECTED_FRAMES[SPLITS["val"][0]], clip=clip) == 5
    beats = load_entry(out / "seqs" / f"{SPLITS['val'][0]}.npz", audio_config=AudioConfig())["beats"]
    for i in range(len(ds)):
        item = ds[i]
        start, frames = item["start"], item["beat_frames"].numpy()
        mask, seed = item["beat_mask"].numpy(), item["seed_beat_mask"].numpy()
        window = beats[(beats >= start) & (beats < start + clip.clip_frames)] - start
        assert set(frames[mask]) <= set(window)
        assert np.all(frames[~mask] == 0) and not np.any(seed & ~mask)
        assert np.all(frames[seed] < clip.seed_frames)
        assert np.all(frames[mask & ~seed] >= clip.seed_frames)
        in_seed = window[window < clip.seed_frames]
        assert sorted(frames[seed]) == sorted(in_seed[-clip.seed_beats:])  # the last |B_S| seed beats


def test_dataset_skips_short_and_selects(cache):
    out, _ = cache
    test = ClipDataset(out, "test")
    assert len(test) == 0 and test.skipped == SPLITS["test"]  # T = 50 < 70
    small = ClipDataset(out, "train", clip=ClipConfig(clip_frames=40, seed_frames=10, stride_frames=20))
    assert len(small) == sum(count_clips(EXPECTED_FRAMES[s], clip=small.clip) for s in small.sequences)
    chosen = ClipDataset(out, "train", sequences=[IGNORED[0]])  # explicit: the ignore list does not apply
    assert chosen.sequences == [IGNORED[0]] and len(chosen) == 3
    with pytest.raises(DatasetError, match=r"index.json: sequences \['gXX_nope'\] are not in the cache"):
        ClipDataset(out, "train", sequences=["gXX_nope"])
    with pytest.raises(DatasetError, match="split 'dev': expected one of"):
        ClipDataset(out, "dev")
    batch = next(iter(torch.utils.data.DataLoader(ClipDataset(out, "train"), batch_size=3)))
    assert batch["bones"].shape == (3, 70, 23, 3) and batch["beat_mask"].shape == (3, 20)
    assert batch["start"].tolist() == [0, 5, 10] and len(batch["seq"]) == 3


# --- CLI -------------------------------------------------------------------------------------

def test_cli_prepare(tiny, cache, tmp_path, capsys):
    aist, music = tiny
    out = tmp_path / "c"
    shutil.copytree(cache[0], out)  # resumes: nothing to extract
    assert main(["prepare", "--aist", str(aist), "--music", str(music), "--out", str(out), "--quiet"]) == 0
    line = capsys.readouterr().out.strip()
    assert "train 2 seqs 15.1 s 4 clips" in line
    assert "val 1 seqs 9.0 s 5 clips" in line and "test 1 seqs 5.0 s 0 clips" in line
    assert "(0 written, 5 already cached)" in line

    assert main(["prepare", "--aist", str(tmp_path / "nope"), "--music", str(music),
                 "--out", str(tmp_path / "d"), "--quiet"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nope: AIST++ folder not found" in err[0]
