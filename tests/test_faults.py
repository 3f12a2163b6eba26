"""The fault suite (issue 12): bad inputs, signals and OS faults, each one line and nothing left.

- A generated corpus of bad inputs (audio, checkpoints, seed motions, metric folders, dataset
  folders): exit 1, exactly one line on stderr, no traceback, no file in the output folder.
- SIGINT and SIGTERM at each phase of ``generate`` and of ``train``: exit 130 / 143 within 10 s,
  nothing partial, and the next run is clean.
- OS faults (a read-only folder, an output path under a file, a full disk): one line per song,
  the other songs still tried, no traceback.
"""

from __future__ import annotations

import errno
import json
import os
import pickle
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from danceanyway.cli import main
from danceanyway.io import TEMP_MARK

from fixtures.audio import click_track
from fixtures.cli import REPO
from fixtures.dwm import write_dataset
from fixtures.models import make_model_file
from fixtures.pickles import RunsCode
from fixtures.training import tiny_cache

EVIL = RunsCode(os.system, "echo pwned > /dev/null")  # unpickled, it would run a shell command


def _one_line(capsys, argv: list) -> tuple[int, list[str]]:
    rc = main([str(a) for a in argv])
    err = capsys.readouterr().err
    return rc, [line for line in err.splitlines() if line.strip() and ": warning: " not in line]


def _model_variant(src: Path, dst: Path, change) -> Path:
    payload = torch.load(src, map_location="cpu", weights_only=True)
    change(payload)
    torch.save(payload, dst)
    return dst


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    root = tmp_path_factory.mktemp("faults")
    model = make_model_file(root / "tiny.pt")
    song = click_track(root / "song.wav", seconds=2.5)
    c: dict[str, Path] = {"root": root, "model": model, "song": song}
    # audio
    (root / "text.wav").write_text("this is not audio")
    (root / "empty.wav").write_bytes(b"")
    (root / "half.wav").write_bytes(song.read_bytes()[:30])
    (root / "a_folder.wav").mkdir()
    # checkpoints
    (root / "random.pt").write_bytes(os.urandom(256))
    (root / "truncated.pt").write_bytes(model.read_bytes()[: model.stat().st_size // 2])

    def nan_weights(p):
        name = next(iter(p["state_dict"]))
        p["state_dict"][name] = torch.full_like(p["state_dict"][name], float("nan"))

    def huge_hop(p):
        p["audio_config"] = {**p["audio_config"], "hop_length": 10**9}

    def float_hop(p):
        p["audio_config"] = {**p["audio_config"], "hop_length": 1e9}

    _model_variant(model, root / "nan.pt", nan_weights)
    _model_variant(model, root / "hop.pt", huge_hop)
    _model_variant(model, root / "hopf.pt", float_hop)
    _model_variant(model, root / "version.pt", lambda p: p.update(format_version="1"))
    _model_variant(model, root / "partial.pt", lambda p: p.update(stages=["bps"]))
    _model_variant(model, root / "train.pt", lambda p: p.update(kind="train"))
    (root / "evil.pt").write_bytes(pickle.dumps({"format": "danceanyway", "x": EVIL}))
    # seed motions
    joints = np.zeros((30, 24, 3), np.float32)
    meta = {"fps": 30, "model_fps": "ten", "duration": 1, "checkpoint_sha256": None, "seed": 0,
            "package_version": "0", "music": None}
    np.savez(root / "seed_fps.npz", joints=joints, bones=np.ones((10, 23, 3), np.float32),
             root=np.zeros((10, 3), np.float32), beat_times=np.zeros(0), metadata=np.array(json.dumps(meta)))
    bones = np.full((10, 23, 3), np.nan, np.float32)
    np.savez(root / "seed_nan.npz", joints=joints, bones=bones, root=np.zeros((10, 3), np.float32),
             beat_times=np.zeros(0), metadata=np.array(json.dumps({**meta, "model_fps": 10})))
    (root / "seed_evil.pkl").write_bytes(pickle.dumps({"smpl_poses": EVIL}))
    (root / "seed.bvh").write_text("HIERARCHY\nROOT hips\n{")
    (root / "seed.txt").write_text("hello")
    # metric folders
    gt = root / "gt"
    gt.mkdir()
    rng = np.random.default_rng(0)
    for i in range(3):
        np.savez(gt / f"m{i}.npz", joints=rng.normal(size=(40, 24, 3)) * 0.1, fps=np.array(60.0))
    for name, payload in (("strings", {"pred_position": np.array([["a"] * 72] * 5)}),
                          ("evil", {"pred_position": EVIL})):
        folder = root / f"pred_{name}"
        folder.mkdir()
        np.savez(folder / "ok.npz", joints=rng.normal(size=(40, 24, 3)) * 0.1, fps=np.array(60.0))
        (folder / "bad.pkl").write_bytes(pickle.dumps(payload))
    (root / "pred_empty").mkdir()
    # dataset folders
    aist = root / "aist"
    (aist / "motions").mkdir(parents=True)
    dwm = root / "dwm"
    write_dataset(dwm, names=("DANCE_C_1", "DANCE_C_2"), seconds=4.0)
    seq = dwm / "DANCE_C_1"
    (seq / "skeletons.json").write_text('{"length": 3, "center": [[0, 0')
    c.update(aist=aist, dwm=dwm, bad_seq=seq)
    return c


def _cases(c: dict) -> list[tuple[str, list, str]]:
    r, ck = c["root"], ["--checkpoint", c["model"]]
    gen = ["generate", "--format", "npz,bvh", "--quiet"]
    return [
        ("audio: text", [*gen, r / "text.wav", *ck], "text.wav"),
        ("audio: empty", [*gen, r / "empty.wav", *ck], "empty.wav"),
        ("audio: truncated", [*gen, r / "half.wav", *ck], "half.wav"),
        ("audio: a folder", [*gen, r / "a_folder.wav", *ck], "a_folder.wav: is a folder"),
        ("audio: missing", [*gen, r / "none.wav", *ck], "none.wav: music file not found"),
        ("ckpt: random bytes", [*gen, c["song"], "--checkpoint", r / "random.pt"], "random.pt: not a readable"),
        ("ckpt: truncated", [*gen, c["song"], "--checkpoint", r / "truncated.pt"], "truncated.pt: not a readable"),
        ("ckpt: NaN weights", [*gen, c["song"], "--checkpoint", r / "nan.pt"], "contain NaN"),
        ("ckpt: hop 10**9", [*gen, c["song"], "--checkpoint", r / "hop.pt"], "more than 384000 Hz"),
        ("ckpt: hop 1e9", [*gen, c["song"], "--checkpoint", r / "hopf.pt"], "hopf.pt"),
        ("ckpt: version '1'", [*gen, c["song"], "--checkpoint", r / "version.pt"], "is not a positive integer"),
        ("ckpt: untrained stages", [*gen, c["song"], "--checkpoint", r / "partial.pt"], "rps, traj not trained"),
        ("ckpt: training kind", [*gen, c["song"], "--checkpoint", r / "train.pt"], "expected a model file"),
        ("ckpt: code in pickle", [*gen, c["song"], "--checkpoint", r / "evil.pt"], "evil.pt"),
        ("seed: model_fps 'ten'", [*gen, c["song"], *ck, "--seed-motion", r / "seed_fps.npz"], "'model_fps'"),
        ("seed: NaN bones", [*gen, c["song"], *ck, "--seed-motion", r / "seed_nan.npz"], "bones contain NaN"),
        ("seed: code in pickle", [*gen, c["song"], *ck, "--seed-motion", r / "seed_evil.pkl"], "refusing to load"),
        ("seed: broken bvh", [*gen, c["song"], *ck, "--seed-motion", r / "seed.bvh"], "seed.bvh"),
        ("seed: unknown kind", [*gen, c["song"], *ck, "--seed-motion", r / "seed.txt"], "unknown seed motion format"),
        ("metrics: string arrays", ["metrics", "--gt", r / "gt", "--pred", r / "pred_strings"], "bad.pkl"),
        ("metrics: code in pickle", ["metrics", "--gt", r / "gt", "--pred", r / "pred_evil"], "refusing to load"),
        ("metrics: empty folder", ["metrics", "--gt", r / "gt", "--pred", r / "pred_empty"], "motion folder is empty"),
        ("dataset: AIST++ without splits", ["prepare", "--aist", c["aist"], "--music", r, "--quiet"], "splits"),
        ("dataset: DWM truncated JSON", ["prepare", "--dwm", c["dwm"], "--quiet"],
         f"{c['bad_seq'].name}: skeletons.json is not valid JSON"),
    ]


CASE_IDS = [case[0] for case in _cases({"root": Path("r"), "model": "m", "song": "s", "aist": "a",
                                         "dwm": "d", "bad_seq": Path("x")})]


@pytest.mark.parametrize("index", range(len(CASE_IDS)), ids=CASE_IDS)
def test_bad_input_is_one_line_and_leaves_nothing(corpus, tmp_path, capsys, index):
    name, argv, expected = _cases(corpus)[index]
    out = tmp_path / "out"
    argv = [*argv, "-o" if argv[0] == "generate" else "--out", out] if argv[0] in ("generate", "prepare") else argv
    rc, lines = _one_line(capsys, argv)
    assert rc == 1, (name, lines)
    assert len(lines) == 1 and "Traceback" not in lines[0], (name, lines)
    assert lines[0].startswith(f"danceanyway {argv[0]}: error: ") and expected in lines[0], (name, lines)
    assert not out.exists() or [p.name for p in out.rglob("*")] == [], (name, list(out.rglob("*")))


def test_a_pickle_that_runs_code_never_runs_it(corpus, tmp_path, capsys, monkeypatch):
    ran = []
    monkeypatch.setattr(os, "system", lambda *a: ran.append(a))
    for argv in (["metrics", "--gt", corpus["root"] / "gt", "--pred", corpus["root"] / "pred_evil"],
                 ["generate", corpus["song"], "--checkpoint", corpus["model"], "-o", tmp_path,
                  "--seed-motion", corpus["root"] / "seed_evil.pkl", "--quiet"]):
        assert _one_line(capsys, argv)[0] == 1
    assert ran == []


# ----------------------------------------------------------------------------- signals

_DRIVER = textwrap.dedent('''
    import dataclasses, os, signal, sys, time
    phase, signame, argv = sys.argv[1], sys.argv[2], sys.argv[3:]
    sig = getattr(signal, signame)

    def fire():
        print(f"FIRED {time.time()}", file=sys.stderr, flush=True)
        os.kill(os.getpid(), sig)

    def after(fn, count=1):
        calls = [0]
        def wrapped(*a, **k):
            out = fn(*a, **k)
            calls[0] += 1
            if calls[0] == count:
                fire()
            return out
        return wrapped

    from danceanyway import pipeline
    from danceanyway.models import DanceAnyWayModel
    from danceanyway.motion.formats import registry
    from danceanyway.training import loop, stages
    if phase == "features":
        pipeline.song_features = after(pipeline.song_features)
    elif phase == "networks":
        DanceAnyWayModel.window_step = after(DanceAnyWayModel.window_step)
    elif phase.startswith("writer-"):
        fmt = registry()[phase[7:]]
        registry()[fmt.name] = dataclasses.replace(fmt, write=after(fmt.write))
    elif phase == "mp4-frames":  # the video's third frame (its only matplotlib drawing)
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        FigureCanvasAgg.draw = after(FigureCanvasAgg.draw, count=3)
    elif phase == "train-step":
        stages.BPSTrainer.train_step = after(stages.BPSTrainer.train_step, count=2)
    elif phase == "train-validate":
        loop.StageTrainer.validate = after(loop.StageTrainer.validate)
    elif phase == "train-save":
        loop.save_train_state = after(loop.save_train_state)
    from danceanyway.cli import main
    sys.exit(main(argv))
''')


def _run_driver(phase: str, signame: str, argv: list, tmp_path: Path) -> tuple[int, float, str]:
    """Run the command with a signal at ``phase``; returns (status, seconds from signal to exit, stderr)."""
    driver = tmp_path / "driver.py"
    driver.write_text(_DRIVER)
    env = {**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, str(driver), phase, signame, *map(str, argv)],
                          capture_output=True, text=True, timeout=120, env=env)
    ended = time.time()
    fired = [float(line.split()[1]) for line in proc.stderr.splitlines() if line.startswith("FIRED ")]
    assert fired, f"the signal never fired: {proc.stderr}"
    return proc.returncode, ended - fired[0], proc.stderr


GENERATE_PHASES = ["features", "networks", "writer-npz", "writer-bvh", "writer-pkl", "mp4-frames"]


@pytest.mark.slow
@pytest.mark.parametrize("signame, code", [("SIGINT", 130), ("SIGTERM", 143)])
@pytest.mark.parametrize("phase", GENERATE_PHASES)
def test_a_signal_in_generate_stops_cleanly(corpus, tmp_path, phase, signame, code):
    out = tmp_path / "out"
    argv = ["generate", corpus["song"], "--checkpoint", corpus["model"], "-o", out,
            "--format", "npz,bvh,pkl,mp4", "--quiet"]
    rc, seconds, err = _run_driver(phase, signame, argv, tmp_path)
    assert rc == code, err
    assert "Traceback" not in err and err.strip().splitlines()[-1].endswith(
        "interrupted" if code == 130 else "terminated"), err
    assert seconds < 10  # from the signal to the exit
    assert not out.exists() or list(out.iterdir()) == [], list(out.iterdir())
    assert main([str(a) for a in argv]) == 0  # the next run is clean
    assert sorted(p.name for p in out.iterdir()) == ["song.bvh", "song.mp4", "song.npz", "song.pkl"]


@pytest.fixture(scope="module")
def tiny_train_cache(tmp_path_factory):
    return tiny_cache(tmp_path_factory)


@pytest.mark.slow
@pytest.mark.parametrize("signame, code", [("SIGINT", 130), ("SIGTERM", 143)])
@pytest.mark.parametrize("phase", ["train-step", "train-validate", "train-save"])
def test_a_signal_in_train_stops_cleanly(tiny_train_cache, tmp_path, phase, signame, code):
    run = tmp_path / "run"
    argv = ["train", "--data", tiny_train_cache, "--out", run, "--stage", "bps", "--preset", "tiny",
            "--epochs", "2", "--device", "cpu", "--quiet"]
    rc, seconds, err = _run_driver(phase, signame, argv, tmp_path)
    assert rc == code, err
    assert "Traceback" not in err
    assert seconds < 10  # from the signal to the exit
    hidden = [p for p in run.rglob(".*")]
    assert hidden == []  # no temporary file left
    assert main([str(a) for a in argv] + ["--resume"]) == 0  # the next run finishes it
    assert (run / "model.pt").is_file()


# ----------------------------------------------------------------------------- OS faults

def _two_songs(corpus, tmp_path):
    b = click_track(tmp_path / "b.wav", seconds=2.0, bpm=100)
    return [corpus["song"], b]


def test_a_full_disk_fails_each_song_in_one_line(corpus, tmp_path, capsys, monkeypatch):
    import dataclasses

    from danceanyway.motion.formats import registry

    calls = []

    def full(path, dance):
        calls.append(path)
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setitem(registry(), "npz", dataclasses.replace(registry()["npz"], write=full))
    out = tmp_path / "out"
    rc, lines = _one_line(capsys, ["generate", *_two_songs(corpus, tmp_path), "--checkpoint", corpus["model"],
                                   "-o", out, "--format", "npz", "--quiet"])
    assert rc == 1 and len(calls) == 2  # the second song was still tried
    assert len(lines) == 3 and all("No space left on device" in line for line in lines), lines
    assert lines[2].startswith(f"0 of 2 songs danced; failed: {corpus['song']} (")
    assert list(out.iterdir()) == []


def test_a_read_only_folder_fails_each_song_in_one_line(corpus, tmp_path, capsys, monkeypatch):
    import tempfile

    from danceanyway import io

    out = tmp_path / "ro"
    out.mkdir()
    real = tempfile.mkstemp

    def refuse(*args, dir=None, **kwargs):
        if dir is not None and Path(dir) == out:
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(dir))
        return real(*args, dir=dir, **kwargs)

    monkeypatch.setattr(io.tempfile, "mkstemp", refuse)
    rc, lines = _one_line(capsys, ["generate", *_two_songs(corpus, tmp_path), "--checkpoint", corpus["model"],
                                   "-o", out, "--format", "npz", "--quiet"])
    assert rc == 1 and len(lines) == 3, lines
    assert lines[0] == f"danceanyway generate: error: {out}: Permission denied"
    assert lines[2].startswith("0 of 2 songs danced")
    assert list(out.iterdir()) == []


def test_an_output_path_under_a_file_is_refused_before_any_work(corpus, tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("mine")
    rc, lines = _one_line(capsys, ["generate", corpus["song"], "--checkpoint", corpus["model"],
                                   "-o", afile / "sub", "--quiet"])
    assert rc == 1 and lines == [f"danceanyway generate: error: -o {afile / 'sub'}: {afile} is a file, not a folder"]
    rc, lines = _one_line(capsys, ["train", "--data", tmp_path, "--out", afile, "--quiet"])
    assert rc == 1 and len(lines) == 1 and "Traceback" not in lines[0], lines
    assert afile.read_text() == "mine"


def test_debug_shows_the_traceback(corpus, tmp_path, capsys, monkeypatch):
    argv = ["generate", str(corpus["root"] / "text.wav"), "--checkpoint", str(corpus["model"]), "-o", str(tmp_path)]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("\n") == 1
    assert main([*argv, "--debug"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("Traceback") and err.splitlines()[-1].startswith("danceanyway generate: error: ")
    monkeypatch.setenv("DANCEANYWAY_DEBUG", "1")
    assert main(argv) == 1 and "Traceback" in capsys.readouterr().err


def test_stale_temp_files_of_a_killed_run_are_removed_by_the_next(corpus, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    stale = out / f".song.npz.{TEMP_MARK}abc12345.npz"
    stale.write_bytes(b"left by a SIGKILL")
    theirs = [".song.npz.swp", ".song.npz.sha256", ".song.npz.abc12345.npz", f".song.npz.{TEMP_MARK}x"]
    for name in theirs:  # the user's, even where the name looks like ours
        (out / name).write_bytes(b"the user's")
    (out / ".song.npz.d").mkdir()  # a user's hidden folder
    assert main(["generate", str(corpus["song"]), "--checkpoint", str(corpus["model"]), "-o", str(out),
                 "--format", "npz", "--quiet"]) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(["song.npz", ".song.npz.d", *theirs])
    assert all((out / name).read_bytes() == b"the user's" for name in theirs)


def test_metrics_counts_each_dance_once(tmp_path, capsys):
    from danceanyway.metrics import evaluate_folders
    from danceanyway.motion.formats.pkl import write_aist_pkl
    from danceanyway.skeleton import forward_kinematics

    rng = np.random.default_rng(1)
    gt, pred = tmp_path / "gt", tmp_path / "pred"
    gt.mkdir()
    pred.mkdir()
    for i in range(3):
        rot = rng.normal(size=(60, 24, 3)) * 0.2
        root = np.tile([0.0, 0.9, 0.0], (60, 1)) + rng.normal(size=(60, 3)) * 0.01
        np.savez(gt / f"g{i}.npz", joints=forward_kinematics(rot, root), fps=np.array(60.0))
        np.savez(pred / f"d{i}.npz", joints=forward_kinematics(rot[::-1], root), fps=np.array(60.0))
    alone = evaluate_folders(gt, pred, max_seconds=None)
    for i in range(3):  # generate --format npz,pkl: the same dances again, as pickles
        write_aist_pkl(pred / f"d{i}.pkl", rotations=rng.normal(size=(60, 24, 3)), root=np.zeros((60, 3)))
    both = evaluate_folders(gt, pred, max_seconds=None)
    assert both == alone
