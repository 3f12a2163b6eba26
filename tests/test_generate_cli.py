"""``danceanyway generate`` / ``demo``: outputs, one-line errors, no partial output."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from danceanyway.cli import main

from fixtures.audio import click_track


@pytest.fixture(scope="module")
def env(tmp_path_factory, tiny_model):
    root = tmp_path_factory.mktemp("cli")
    songs = {"a": {"seconds": 2.5}, "b": {"seconds": 3.0, "bpm": 100}}
    return {"model": tiny_model, **{k: click_track(root / f"{k}.wav", **kw) for k, kw in songs.items()}}


def run_cli(capsys, *argv) -> tuple[int, str, str]:
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def error_lines(err: str) -> list[str]:
    return [line for line in err.splitlines() if ": warning: " not in line]


def test_generate_writes_the_requested_formats(env, tmp_path, capsys):
    out = tmp_path / "out"
    rc, stdout, err = run_cli(capsys, "generate", env["a"], "-o", out, "--checkpoint", env["model"],
                              "--format", "npz,bvh,pkl", "--fps", "60", "--quiet")
    assert rc == 0, err
    assert sorted(p.name for p in out.iterdir()) == ["a.bvh", "a.npz", "a.pkl"]  # no temp files left
    with np.load(out / "a.npz") as data:
        assert data["joints"].shape == (150, 24, 3) and data["bones"].shape == (25, 23, 3)
    assert stdout == ""


def test_generate_seed_and_overwrite(env, tmp_path, capsys):
    args = ["generate", env["a"], "-o", tmp_path, "--checkpoint", env["model"], "--format", "npz",
            "--seed", "4", "--seed-pose", "idle", "--quiet"]
    assert run_cli(capsys, *args)[0] == 0
    first = np.load(tmp_path / "a.npz")["joints"]
    rc, _, err = run_cli(capsys, *args)
    assert rc == 1 and error_lines(err) == [
        f"danceanyway generate: error: {tmp_path / 'a.npz'}: already exists (pass --overwrite to replace it)"
    ]
    np.testing.assert_array_equal(np.load(tmp_path / "a.npz")["joints"], first)  # untouched
    assert run_cli(capsys, *args, "--overwrite", "--seed", "5")[0] == 0
    assert np.abs(np.load(tmp_path / "a.npz")["joints"] - first).max() > 1e-4


def _bad_inputs(tmp_path: Path, env: dict) -> list[tuple[list, str]]:
    text = tmp_path / "notes.wav"
    text.write_text("this is not audio")
    empty = tmp_path / "empty.wav"
    empty.write_bytes(b"")
    bad_seed = tmp_path / "seed.pkl"
    bad_seed.write_bytes(b"\x80\x04garbage")
    bad_ckpt = tmp_path / "broken.pt"
    bad_ckpt.write_bytes(b"nope")
    ck = ["--checkpoint", env["model"]]
    return [
        ([tmp_path / "missing.wav", *ck], "missing.wav: music file not found"),
        ([text, *ck], "notes.wav"),
        ([empty, *ck], "empty.wav"),
        ([env["a"], *ck, "--seed-motion", bad_seed], "seed.pkl"),
        ([env["a"], *ck, "--start", "2", "--end", "1"], "start=2.0, end=1.0: expected start < end"),
        ([env["a"], *ck, "--start", "9"], "a.wav: start=9 s, end=2.5 s do not select"),
        ([env["a"], "--checkpoint", bad_ckpt], "broken.pt: not a readable checkpoint"),
        ([env["a"], *ck, "--format", "npz,fbx"], "--format 'npz,fbx'"),
        ([env["a"], *ck], "a.npz: already exists"),  # the out folder below holds a.npz
    ]


def test_each_bad_input_is_one_line_and_no_files(env, tmp_path, capsys):
    cases = _bad_inputs(tmp_path, env)
    for i, (args, expected) in enumerate(cases):
        out = tmp_path / f"out{i}"
        out.mkdir()
        existing = i == len(cases) - 1
        if existing:
            (out / "a.npz").write_bytes(b"old")
        rc, _, err = run_cli(capsys, "generate", "-o", out, "--format", "npz,bvh", "--quiet", *args)
        lines = error_lines(err)
        assert rc == 1, (args, err)
        assert len(lines) == 1 and lines[0].startswith("danceanyway generate: error: "), (args, err)
        assert expected in lines[0], (expected, lines[0])
        assert sorted(p.name for p in out.iterdir()) == (["a.npz"] if existing else []), args
    assert (tmp_path / f"out{len(cases) - 1}" / "a.npz").read_bytes() == b"old"


def test_several_songs_one_bad(env, tmp_path, capsys):
    bad = tmp_path / "c.wav"
    bad.write_text("not audio")
    rc, _, err = run_cli(capsys, "generate", env["a"], bad, env["b"], "-o", tmp_path / "o",
                         "--checkpoint", env["model"], "--format", "npz", "--quiet")
    assert rc == 1
    lines = error_lines(err)
    assert len(lines) == 2 and "c.wav" in lines[0]
    assert lines[1].startswith(f"2 of 3 songs danced; failed: {bad} (")
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["a.npz", "b.npz"]


def test_a_failing_format_leaves_no_output_for_that_song(env, tmp_path, capsys, monkeypatch):
    import dataclasses

    from danceanyway.errors import MotionFormatError
    from danceanyway.motion.formats import registry

    def failing_write(path, dance):
        path.write_bytes(b"half a file")
        raise MotionFormatError(f"{path}: simulated writer failure")

    monkeypatch.setitem(registry(), "bvh", dataclasses.replace(registry()["bvh"], write=failing_write))
    rc, _, err = run_cli(capsys, "generate", env["a"], "-o", tmp_path, "--checkpoint", env["model"],
                         "--format", "npz,bvh", "--quiet")
    assert rc == 1 and "simulated writer failure" in err
    assert list(tmp_path.iterdir()) == []


def test_demo_reports_missing_assets(tmp_path, capsys, monkeypatch):
    from danceanyway import model_file

    monkeypatch.setattr(model_file, "BUNDLED_CHECKPOINT", tmp_path / "demo.pt")
    rc, _, err = run_cli(capsys, "demo", "-o", tmp_path)
    assert rc == 1 and error_lines(err) == [
        f"danceanyway demo: error: {tmp_path / 'demo.pt'}: the bundled model is missing from this "
        f"installation (reinstall danceanyway, or use `danceanyway generate --checkpoint MODEL.pt SONG`)"
    ]


def test_demo_dances_to_the_bundled_song(env, tmp_path, capsys, monkeypatch):
    from danceanyway import model_file

    monkeypatch.setattr(model_file, "BUNDLED_CHECKPOINT", env["model"])
    monkeypatch.setattr(model_file, "BUNDLED_SONG", env["b"])
    rc, stdout, err = run_cli(capsys, "demo", "-o", tmp_path, "--format", "npz")
    assert rc == 0, err
    assert (tmp_path / "b.npz").is_file() and "b.npz" in stdout


@pytest.mark.slow
def test_generate_mp4(env, tmp_path, capsys):
    rc, _, err = run_cli(capsys, "generate", env["a"], "-o", tmp_path, "--checkpoint", env["model"],
                         "--format", "mp4", "--quiet")
    assert rc == 0, err
    video = tmp_path / "a.mp4"
    assert video.is_file() and video.stat().st_size > 1000


def _counting(monkeypatch, module, name: str, calls: dict[str, int]) -> None:
    """Count the calls of ``module.name`` in ``calls[name]`` (the real function still runs)."""
    real = getattr(module, name)

    def counted(*args, **kwargs):
        calls[name] = calls.get(name, 0) + 1
        return real(*args, **kwargs)

    monkeypatch.setattr(module, name, counted)


def test_many_songs_are_checked_once_each_and_the_options_once(env, tmp_path, capsys, monkeypatch):
    """The walk of docs/design/pipeline.md: each input is checked where it enters, once."""
    from danceanyway import dancer, inputs, model_file

    calls: dict[str, int] = {}
    for name in ("check_model_options", "check_take_options", "check_music", "load_seed", "bank_seed"):
        _counting(monkeypatch, dancer, name, calls)
    _counting(monkeypatch, inputs, "check_music", calls)  # the batch's door
    _counting(monkeypatch, inputs, "resolve_device", calls)
    _counting(monkeypatch, model_file, "resolve_device", calls)
    rc, _, err = run_cli(capsys, "generate", env["a"], env["b"], "-o", tmp_path, "--checkpoint",
                         env["model"], "--format", "npz", "--quiet", "--device", "cpu")
    assert rc == 0, err
    # the options once, each song's path once (in the batch's plan); the bank's window is drawn
    # for each song (no seed file to read)
    assert calls == {"check_model_options": 1, "resolve_device": 1, "check_take_options": 1, "check_music": 2,
                     "bank_seed": 2}


def test_the_library_door_checks_once(env, capsys, monkeypatch):
    from danceanyway import dancer, inputs, model_file
    from danceanyway.dancer import generate

    calls: dict[str, int] = {}
    for name in ("check_model_options", "check_take_options", "check_music"):
        _counting(monkeypatch, dancer, name, calls)
    _counting(monkeypatch, inputs, "resolve_device", calls)
    _counting(monkeypatch, model_file, "resolve_device", calls)
    generate(env["a"], checkpoint=env["model"], device="cpu", seed_motion="idle")
    assert calls == {"check_model_options": 1, "resolve_device": 1, "check_take_options": 1, "check_music": 1}


def test_device_accepts_cuda_n(env, tmp_path, capsys):
    """`--device cuda:1` passes the CLI (the library's rule, devices.resolve_device), and is
    refused, in one line, only where that GPU is absent."""
    import torch

    rc, _, err = run_cli(capsys, "generate", env["a"], "-o", tmp_path, "--checkpoint", env["model"],
                         "--format", "npz", "--quiet", "--device", "cuda:1")
    if torch.cuda.device_count() >= 2:
        assert rc == 0, err
    else:
        assert rc == 1 and "invalid choice" not in err
        assert error_lines(err) == ["danceanyway generate: error: device='cuda:1': " + (
            "CUDA is not available on this machine (use cpu or auto)" if not torch.cuda.is_available()
            else f"only {torch.cuda.device_count()} CUDA device(s) present")]
        assert list(tmp_path.iterdir()) == []
    rc, _, err = run_cli(capsys, "generate", env["a"], "-o", tmp_path, "--device", "tpu")
    assert rc == 1 and error_lines(err) == [
        "danceanyway generate: error: device='tpu': expected auto, cpu, cuda or cuda:N"]


@pytest.mark.parametrize("count", [4, 40])
def test_a_batch_where_every_song_fails_ends_with_a_short_summary(env, tmp_path, capsys, count):
    """Each failure is its own line; the summary names the inputs as given (two share a name
    here) and spells out three reasons, however many failed (issue 20)."""
    songs = []
    for k in range(count):
        folder = tmp_path / f"d{k % 2}"
        folder.mkdir(exist_ok=True)
        song = folder / f"s{k // 2}.wav"
        song.write_text("not audio " * 200)
        songs.append(song)
    rc, _, err = run_cli(capsys, "generate", *songs, "-o", tmp_path / "o", "--checkpoint", env["model"],
                         "--format", "npz", "--quiet")
    lines = error_lines(err)
    assert rc == 1 and len(lines) == count + 1
    summary = lines[-1]
    assert summary.startswith(f"0 of {count} songs danced; failed: {songs[0]} (") and f"{songs[1]} (" in summary
    assert summary.endswith(f"; and {count - 3} more (each on its line above)") and len(summary) < 1000
