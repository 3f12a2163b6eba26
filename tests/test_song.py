"""danceanyway.song: a song padded to whole windows with its features, made here or ahead in a
worker process (FeaturesAhead) while the model loads. Ahead or not, the numbers are the same."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import danceanyway.song as song_module
from danceanyway.config import AudioConfig, ClipConfig
from danceanyway.errors import AudioError
from danceanyway.song import FeaturesAhead, can_run_ahead, song_audio

from fixtures.audio import click_track

needs_worker = pytest.mark.skipif(not can_run_ahead(), reason="FeaturesAhead runs a worker only with 2+ CPUs")
SPAN = dict(start=0.5, end=9.0)


@pytest.fixture(scope="module")
def songs(tmp_path_factory):
    root = tmp_path_factory.mktemp("song")
    bad = root / "bad.wav"
    bad.write_bytes(b"not audio")
    return {"a": click_track(root / "a.wav", seconds=10.0), "b": click_track(root / "b.wav", seconds=9.5, bpm=100.0),
            "bad": bad}


def _assert_same(a, b):
    assert (a.i0, a.first, a.n, a.total) == (b.i0, b.first, b.n, b.total)
    np.testing.assert_array_equal(a.starts, b.starts)
    for field in dataclasses.fields(a.feats):
        x, y = getattr(a.feats, field.name), getattr(b.feats, field.name)
        assert np.array_equal(x, y), field.name


@needs_worker
def test_features_made_ahead_are_the_ones_made_here(songs):
    configs = dict(audio=AudioConfig(), clip=ClipConfig())
    with FeaturesAhead([songs["a"], songs["b"]], **SPAN) as ahead:
        a, b = ahead.get(songs["a"], **configs), ahead.get(songs["b"], **configs)
        assert ahead.get(songs["a"], **configs) is None  # each song's result is taken once
    _assert_same(a, song_audio(songs["a"], **configs, **SPAN))
    _assert_same(b, song_audio(songs["b"], **configs, **SPAN))


@needs_worker
def test_a_song_ahead_is_none_where_the_caller_must_make_it_itself(songs):
    """Another model's configs, a file the worker could not read, a song it was not given: the
    caller computes it (and so raises or warns itself, as without the worker)."""
    configs = dict(audio=AudioConfig(), clip=ClipConfig())
    with FeaturesAhead([songs["a"], songs["bad"]], **SPAN) as ahead:
        assert ahead.get(songs["a"], audio=AudioConfig(fps=20, hop_length=768), clip=ClipConfig()) is None
        assert ahead.get(songs["bad"], **configs) is None
        assert ahead.get(songs["b"], **configs) is None
    with pytest.raises(AudioError, match="bad.wav: not a readable audio file"):
        song_audio(songs["bad"], **configs, **SPAN)


def test_nothing_runs_ahead_on_one_cpu(songs, monkeypatch):
    monkeypatch.setattr(song_module, "can_run_ahead", lambda: False)
    with FeaturesAhead([songs["a"]], **SPAN) as ahead:
        assert ahead._pool is None
        assert ahead.get(songs["a"], audio=AudioConfig(), clip=ClipConfig()) is None


@needs_worker
def test_closing_stops_the_worker(songs):
    ahead = FeaturesAhead([songs["a"]] * 3, **SPAN)
    workers = list(ahead._pool._pool)
    ahead.close()
    assert ahead._pool is None and all(not w.is_alive() for w in workers)


@needs_worker
def test_generate_writes_the_same_dance_with_and_without_the_worker(songs, tiny_model, tmp_path, monkeypatch):
    from danceanyway.cli import main

    taken = []
    get = FeaturesAhead.get
    monkeypatch.setattr(FeaturesAhead, "get", lambda self, *a, **k: taken.append(get(self, *a, **k)) or taken[-1])
    args = ["generate", str(songs["a"]), "--checkpoint", str(tiny_model), "--format", "npz", "--quiet",
            "--device", "cpu", "--start", "0.5", "--end", "9"]
    assert main([*args, "-o", str(tmp_path / "ahead")]) == 0
    assert len(taken) == 1 and taken[0] is not None  # the dance used the worker's features
    monkeypatch.setattr(song_module, "can_run_ahead", lambda: False)
    assert main([*args, "-o", str(tmp_path / "here")]) == 0
    ahead, here = (np.load(tmp_path / d / "a.npz") for d in ("ahead", "here"))
    for name in ("joints", "bones", "root", "beat_times"):
        np.testing.assert_array_equal(ahead[name], here[name])


def test_the_worker_is_forked_only_from_a_process_with_one_thread_and_no_torch():
    """A command starts it before torch (fork: it starts at once); a process with torch or other
    threads, such as this one, spawns a fresh interpreter, so no lock is inherited held."""
    import subprocess
    import sys

    import torch  # noqa: F401  (this process has it, as a library user's would)

    fresh = subprocess.run([sys.executable, "-c", "import danceanyway.song as s; print(s._start_method())"],
                           capture_output=True, text=True, check=True).stdout.strip()
    if sys.platform.startswith("linux"):
        assert fresh == "fork"
    assert song_module._start_method() == "spawn"
