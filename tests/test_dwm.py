"""Dance with Melody: reader, SMPL joints, split, prepare --dwm, convert, evaluate --dwm, faults."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from fixtures.aist import SPLITS, write_tiny_aist
from fixtures.cli import run_cli
from fixtures.dwm import START, joints_to_markers, procedural_joints, write_dataset, write_sequence
from fixtures.models import make_model_file

DWM_SHARED = Path(__file__).resolve().parents[2] / "shared" / "datasets" / "dance-with-melody"


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("dwm") / "dwm"
    return root, write_dataset(root)


def test_markers_map_back_to_the_smpl_joints():
    from danceanyway.motion.formats.dwm import markers_to_joints
    from danceanyway.skeleton import JOINT_INDEX

    joints, _ = procedural_joints(seconds=4, seed=1)
    rebuilt = markers_to_joints(joints_to_markers(joints))
    measured = [JOINT_INDEX[f"{s}_{p}"] for s in ("left", "right")
                for p in ("hip", "knee", "ankle", "foot", "shoulder", "elbow", "wrist")]
    assert np.abs(rebuilt[:, measured] - joints[:, measured]).max() < 1e-9
    # Constructed joints land near SMPL's own: pelvis within 1 cm, hands (the forearm extended)
    # within 3 cm, spine, neck and collars within 6 cm.
    err = np.linalg.norm(rebuilt - joints, axis=-1).max(axis=0)
    assert err[JOINT_INDEX["pelvis"]] < 0.01
    for name in ("left_hand", "right_hand"):
        assert err[JOINT_INDEX[name]] < 0.03, name
    for name in ("spine1", "spine2", "spine3", "neck", "left_collar", "right_collar"):
        assert err[JOINT_INDEX[name]] < 0.06, name


def test_reader_units_center_and_alignment(dataset):
    from danceanyway.motion.formats.dwm import read_sequence

    root, made = dataset
    seq = read_sequence(root / "DANCE_W_1")
    assert seq.n_frames == made["DANCE_W_1"]["frames"] and seq.genre == "W"
    assert seq.music_start == START / 25
    assert np.abs(seq.markers - made["DANCE_W_1"]["markers"]).max() < 1e-4  # cm rounding, in m


def test_split_is_stratified_and_deterministic(dataset, tmp_path):
    from danceanyway.data.dwm import DwmDataset, split_for_genre

    root, _ = dataset
    a, b = DwmDataset(root), DwmDataset(root)
    splits = {s: a.sequences(s) for s in ("train", "val", "test")}
    assert splits == {s: b.sequences(s) for s in splits}
    assert sorted(sum(splits.values(), [])) == sorted(a.names)
    for genre in ("C", "W"):  # every genre with two or more sequences is tested
        assert any(n.startswith(f"DANCE_{genre}_") for n in splits["test"])
    # One genre's split does not depend on the other genres' sequences.
    names = [f"DANCE_W_{i}" for i in range(1, 27)]
    part = split_for_genre(names)
    assert (len(part["test"]), len(part["val"]), len(part["train"])) == (4, 3, 19)
    assert split_for_genre(list(reversed(names))) == part


def test_prepare_dwm_makes_the_training_cache(dataset, tmp_path):
    from danceanyway.config import AudioConfig
    from danceanyway.data import ClipDataset, load_entry, read_cache_index
    from danceanyway.skeleton import bones_to_joints

    root, made = dataset
    out = tmp_path / "cache"
    proc = run_cli("prepare", "--dwm", str(root), "--out", str(out), "--quiet")
    assert proc.returncode == 0, proc.stderr
    index = read_cache_index(out)
    assert sorted(sum(index["splits"].values(), [])) == sorted(made)
    for name, info in made.items():
        entry = load_entry(out / "seqs" / f"{name}.npz", audio_config=AudioConfig())
        assert int(entry["motion_frames"]) == math.floor(info["frames"] * 10 / 25)
        assert entry["bones"].shape[0] == index["sequences"][name]["frames"] <= int(entry["motion_frames"])
        assert np.allclose(np.linalg.norm(entry["bones"], axis=-1), 1.0, atol=1e-5)
        joints = bones_to_joints(entry["bones"].astype(np.float64), entry["root"].astype(np.float64))
        assert abs(np.percentile(joints[..., 1].min(axis=-1), 10)) < 0.03  # feet on the floor
    assert len(ClipDataset(out, "train")) > 0
    # Rerunning resumes: nothing is rebuilt.
    again = run_cli("prepare", "--dwm", str(root), "--out", str(out))
    assert again.returncode == 0 and "0 written, 5 already cached" in again.stdout


@pytest.mark.parametrize("fps", [10, 30, 60])
def test_convert_writes_every_format_at_the_exact_frame_count(dataset, tmp_path, fps):
    from danceanyway.motion.formats.npz import read_npz
    from danceanyway.motion import read_motion

    root, made = dataset
    out = tmp_path / "out"
    proc = run_cli("convert", str(root / "DANCE_C_1"), "-o", str(out), "--format", "npz,bvh,pkl",
                   "--fps", str(fps), "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in out.iterdir()) == ["DANCE_C_1.bvh", "DANCE_C_1.npz", "DANCE_C_1.pkl"]
    dance = read_npz(out / "DANCE_C_1.npz")
    n = made["DANCE_C_1"]["frames"]
    assert dance["joints"].shape == (math.floor(n / 25 * fps), 24, 3)
    # Over the floor the pelvis follows the lower-spine marker up to a constant offset (a few cm);
    # in height it stands on its legs (issue 32): never below the floor, and on it but for the
    # procedural break dancer's hops (rises shorter than 0.8 s are kept as flights).
    from danceanyway.metrics.grounding import on_floor_share

    markers = made["DANCE_C_1"]["markers"]
    t = np.arange(dance["joints"].shape[0]) * 25 / fps
    lower = np.stack([np.interp(t, np.arange(n), markers[:, 2, k]) for k in (0, 2)], axis=1)
    d = dance["joints"][:, 0, [0, 2]] - lower
    assert np.linalg.norm(d - d.mean(axis=0), axis=-1).max() < 0.03
    assert dance["joints"][..., 1].min() > -1e-4
    assert on_floor_share(dance["joints"], tol=0.005) >= 0.75
    # The other exports re-read to the same joints.
    for ext in ("bvh", "pkl"):
        again = read_motion(out / f"DANCE_C_1.{ext}")
        assert again.joints.shape[1:] == (24, 3)
    bvh = read_motion(out / "DANCE_C_1.bvh")
    assert np.abs(bvh.joints - dance["joints"]).max() < 1e-4


def test_convert_reads_every_source_kind(dataset, tmp_path):
    root, _ = dataset
    first = tmp_path / "a"
    assert run_cli("convert", str(root / "DANCE_W_2"), "-o", str(first), "--quiet").returncode == 0
    second = tmp_path / "b"
    proc = run_cli("convert", str(first / "DANCE_W_2.npz"), "-o", str(second), "--format", "npz", "--quiet")
    assert proc.returncode == 0, proc.stderr
    proc = run_cli("convert", str(first / "DANCE_W_2.bvh"), str(first / "DANCE_W_2.pkl"), "-o",
                   str(tmp_path / "c"), "--format", "bvh", "--quiet")
    # Both would write c/DANCE_W_2.bvh: the second is refused by name, the first converts.
    assert proc.returncode == 1 and "also the output of" in proc.stderr
    assert (tmp_path / "c" / "DANCE_W_2.bvh").exists()
    # Existing outputs are never replaced without --overwrite.
    again = run_cli("convert", str(root / "DANCE_W_2"), "-o", str(first), "--quiet")
    assert again.returncode == 1 and "already exists" in again.stderr
    assert len(again.stderr.strip().splitlines()) == 1


def test_a_dwm_folder_seeds_generation(dataset):
    from danceanyway.seeds import load_seed

    root, _ = dataset
    seed = load_seed(root / "DANCE_W_3", seed_frames=20, model_fps=10)
    assert seed.bones.shape == (20, 23, 3) and seed.root.shape == (20, 3)
    assert seed.root[0, 0] == 0 and seed.root[0, 2] == 0


def _break(folder, fault):
    if fault in ("audio.mp3", "config.json", "skeletons.json"):
        (folder / fault).unlink()
        return fault
    skel = json.loads((folder / "skeletons.json").read_text())
    if fault == "truncated":
        text = (folder / "skeletons.json").read_text()
        (folder / "skeletons.json").write_text(text[: len(text) // 2])
        return "not valid JSON"
    if fault == "markers":
        skel["skeletons"] = [frame[:22] for frame in skel["skeletons"]]
        message = "22 markers per frame, expected 23"
    elif fault == "nan":
        skel["skeletons"][5][3][1] = float("nan")
        message = "non-finite coordinates"
    elif fault == "length":
        skel["length"] = len(skel["skeletons"])
        cfg = json.loads((folder / "config.json").read_text())
        cfg["end_position"] = cfg["start_position"] + 2 * skel["length"]
        (folder / "config.json").write_text(json.dumps(cfg))
        message = "far from end - start"
    (folder / "skeletons.json").write_text(json.dumps(skel).replace("NaN", "NaN"))
    return message


@pytest.mark.parametrize("fault", ["audio.mp3", "config.json", "skeletons.json", "truncated",
                                   "markers", "nan", "length"])
def test_a_bad_sequence_gets_one_line_and_no_cache(dataset, tmp_path, fault, capsys):
    """In process (``cli.main``, the commands' one error path; test_faults runs the corpus as a
    user's shell would)."""
    from danceanyway.cli import main

    root, _ = dataset
    broken = tmp_path / "dwm"
    shutil.copytree(root, broken)
    message = _break(broken / "DANCE_W_2", fault)
    out = tmp_path / "cache"
    assert main(["prepare", "--dwm", str(broken), "--out", str(out), "--quiet"]) == 1
    stderr = capsys.readouterr().err
    err = stderr.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in stderr, stderr
    assert "DANCE_W_2" in err[0] and message in err[0], err[0]
    assert not (out / "index.json").exists() and not (out / "seqs").exists()  # nothing written
    # convert names the same problem in one line.
    assert main(["convert", str(broken / "DANCE_W_2"), "-o", str(tmp_path / "o")]) == 1
    stderr = capsys.readouterr().err
    assert "DANCE_W_2" in stderr and len(stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def test_evaluate_dwm_runs_the_protocol_on_the_test_split(dataset, tmp_path):
    root, _ = dataset
    model = make_model_file(tmp_path / "tiny.pt")
    out = tmp_path / "report"
    proc = run_cli("evaluate", "--dwm", str(root), "--checkpoint", str(model), "--out", str(out),
                   "--seconds", "4", "--device", "cpu", "--quiet")
    assert proc.returncode == 0, proc.stderr
    report = json.loads((out / "report.json").read_text())
    from danceanyway.data.dwm import DwmDataset

    assert sorted(report["per_sequence"]) == DwmDataset(root).sequences("test")
    assert report["protocol"]["n_reference"] == 5 and report["protocol"]["dataset"] == "dance-with-melody"
    assert report["gt"]["div_k"] is not None and report["pred"]["fid_k"] is not None


def test_prepare_takes_aist_and_dwm_into_one_cache(dataset, tmp_path):
    from danceanyway.data import read_cache_index
    from danceanyway.data.dwm import DwmDataset

    root, made = dataset
    aist, music = write_tiny_aist(tmp_path / "aist")
    out = tmp_path / "both"
    proc = run_cli("prepare", "--aist", str(aist), "--music", str(music), "--dwm", str(root),
                   "--out", str(out), "--quiet")
    assert proc.returncode == 0, proc.stderr
    index = read_cache_index(out)
    dwm = DwmDataset(root)
    for split in ("train", "val", "test"):
        assert index["splits"][split] == SPLITS[split] + dwm.sequences(split)
    assert set(made) <= set(index["sequences"])
    # Without any dataset, one line says what to pass.
    none = run_cli("prepare", "--out", str(tmp_path / "none"))
    assert none.returncode == 1 and "no dataset given" in none.stderr


@pytest.mark.parametrize("config", ['{"start_position": 1' + "0" * 400 + ', "end_position": 99}',
                                    '{"start_position": ' + "9" * 5000 + ', "end_position": 99}',
                                    '{"start_position": ' + "[" * 100_000 + "]" * 100_000 + "}",
                                    '{"start_position": NaN, "end_position": 99}'])
def test_a_hostile_config_json_is_one_line(tmp_path, config):
    from danceanyway.errors import DatasetError
    from danceanyway.motion.formats.dwm import read_sequence

    folder = tmp_path / "DANCE_C_1"
    write_sequence(folder, seconds=2.0)
    (folder / "config.json").write_text(config)
    with pytest.raises(DatasetError, match="DANCE_C_1: config.json (is not valid JSON|needs an integer)"):
        read_sequence(folder)


@pytest.mark.skipif(not DWM_SHARED.is_dir(), reason="the shared Dance-with-Melody data is not here")
def test_every_real_sequence_stands_on_the_floor():
    """The real dancers as ``convert`` writes them: a foot within 3 cm of the floor in nearly every
    frame of every sequence (with a fixed floor, in 9-53 % of frames: the markers put the pelvis
    higher above the feet than SMPL's legs reach, and the capture's vertical drifts)."""
    from danceanyway.metrics.grounding import on_floor_share
    from danceanyway.motion import motion_bones, read_motion
    from danceanyway.skeleton import bones_to_joints

    folders = sorted(DWM_SHARED.glob("DANCE_*"))
    assert len(folders) == 36
    for folder in folders:
        bones, root = motion_bones(read_motion(folder), fps=10)
        assert on_floor_share(bones_to_joints(bones, root)) >= 0.98, folder.name
