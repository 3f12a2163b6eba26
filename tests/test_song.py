"""danceanyway.song: a song padded to whole windows with its features, made here or ahead in a
forked worker (FeaturesAhead) while the model loads. Ahead or not, the numbers are the same.

A worker is forked only from a process with one thread and no torch (a command as it starts),
which this test process is not: the tests of the worker run in a fresh interpreter."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import danceanyway.song as song_module
from danceanyway.config import AudioConfig, ClipConfig
from danceanyway.errors import AudioError
from danceanyway.song import FeaturesAhead, song_audio

from fixtures.audio import click_track


def _cpus() -> list:
    return list(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else list(range(os.cpu_count() or 1))


needs_fork = pytest.mark.skipif(not sys.platform.startswith("linux") or len(_cpus()) < 2,
                                reason="a worker runs ahead only on Linux, with 2+ CPUs")
SPAN = dict(start=0.5, end=9.0)


@pytest.fixture(scope="module")
def songs(tmp_path_factory):
    root = tmp_path_factory.mktemp("song")
    bad = root / "bad.wav"
    bad.write_bytes(b"not audio")
    return {"a": click_track(root / "a.wav", seconds=10.0), "b": click_track(root / "b.wav", seconds=9.5, bpm=100.0),
            "bad": bad}


def _fresh(code: str) -> str:
    """Run ``code`` in a fresh interpreter (no torch, one thread); its stdout."""
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


@needs_fork
def test_features_made_ahead_are_the_ones_made_here(songs):
    """Every field of both songs, bit for bit; each result taken once; None for another model's
    configs, a file the worker could not read and a song it was not given (the caller then makes
    it, and so raises or warns itself, as without the worker)."""
    out = _fresh(f'''
        import json, dataclasses, numpy as np
        from danceanyway.config import AudioConfig, ClipConfig
        from danceanyway.song import FeaturesAhead, can_run_ahead, song_audio
        a, b, bad = {str(songs["a"])!r}, {str(songs["b"])!r}, {str(songs["bad"])!r}
        configs = dict(audio=AudioConfig(), clip=ClipConfig())
        span = dict(start=0.5, end=9.0)
        result = {{"can": can_run_ahead()}}
        with FeaturesAhead([a, b, bad, a], **span) as ahead:
            result["running"] = ahead._pool is not None
            got = {{name: ahead.get(name, **configs) for name in (a, b)}}
            result["again"] = ahead.get(a, **configs) is None
            result["bad"] = ahead.get(bad, **configs) is None
            result["not given"] = ahead.get(a + ".other", **configs) is None
        with FeaturesAhead([a], **span) as ahead:
            result["other configs"] = ahead.get(a, audio=AudioConfig(fps=20, hop_length=768), clip=ClipConfig()) is None
        def same(x, y):
            return ((x.i0, x.first, x.n, x.total) == (y.i0, y.first, y.n, y.total) and np.array_equal(x.starts, y.starts)
                    and all(np.array_equal(getattr(x.feats, f.name), getattr(y.feats, f.name)) for f in dataclasses.fields(x.feats)))
        result["same"] = [same(got[name], song_audio(name, **configs, **span)) for name in (a, b)]
        print(json.dumps(result))
    ''')
    assert json.loads(out.splitlines()[-1]) == {"can": True, "running": True, "again": True, "bad": True,
                                                "not given": True, "other configs": True, "same": [True, True]}
    with pytest.raises(AudioError, match="bad.wav: not a readable audio file"):
        song_audio(songs["bad"], audio=AudioConfig(), clip=ClipConfig(), **SPAN)


def test_nothing_runs_ahead_from_a_process_with_torch(songs):
    """This process has torch (and its threads): a fork could inherit a lock held; nothing runs."""
    import torch  # noqa: F401

    assert not song_module.can_run_ahead()
    with FeaturesAhead([songs["a"]], **SPAN) as ahead:
        assert ahead._pool is None
        assert ahead.get(songs["a"], audio=AudioConfig(), clip=ClipConfig()) is None


@needs_fork
def test_closing_stops_the_worker_and_a_stopped_command_leaves_none(songs):
    out = _fresh(f'''
        from danceanyway.song import FeaturesAhead, start_worker, stop_worker
        import danceanyway.song as s
        ahead = FeaturesAhead([{str(songs["a"])!r}] * 3, start=0.5, end=9.0)
        workers = list(ahead._pool._pool)
        ahead.close()
        print(all(not w.is_alive() for w in workers))
        start_worker()
        early = list(s._WORKER._pool)
        stop_worker()  # a command that stopped before its dance (a usage mistake)
        print(s._WORKER is None and all(not w.is_alive() for w in early))
    ''')
    assert out.split() == ["True", "True"]


@needs_fork
def test_generate_writes_the_same_dance_with_and_without_the_worker(songs, tiny_model, tmp_path):
    args = ["generate", str(songs["a"]), "--checkpoint", str(tiny_model), "--format", "npz", "--quiet",
            "--device", "cpu", "--start", "0.5", "--end", "9"]
    runs = {}
    for name, ahead in (("ahead", True), ("here", False)):
        out = _fresh(f'''
            import sys
            import danceanyway.song as s
            if not {ahead}:
                s.can_run_ahead = lambda: False
            taken = []
            get = s.FeaturesAhead.get
            s.FeaturesAhead.get = lambda self, *a, **k: taken.append(get(self, *a, **k)) or taken[-1]
            from danceanyway.cli import main
            rc = main({[*args, "-o", str(tmp_path / name)]!r})
            print(rc, [t is not None for t in taken])
        ''')
        runs[name] = out.splitlines()[-1]
    assert runs == {"ahead": "0 [True]", "here": "0 [False]"}  # the dance used the worker's features
    ahead, here = (np.load(tmp_path / d / "a.npz") for d in ("ahead", "here"))
    for name in ("joints", "bones", "root", "beat_times"):
        np.testing.assert_array_equal(ahead[name], here[name])


@needs_fork
def test_a_command_that_stops_early_stops_its_worker_quietly(songs, tmp_path):
    """A usage mistake after the worker was forked: one line, exit 2, no trace from the worker
    (it is stopped with SIGTERM, which it takes as the default does, not as the command's)."""
    proc = subprocess.run([sys.executable, "-m", "danceanyway", "generate", str(songs["a"]), "--fps", "7",
                           "-o", str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.splitlines() == [
        "danceanyway generate: error: argument --fps: invalid choice: 7 (choose from 10, 30, 60) "
        "(see 'danceanyway generate --help')"]
    assert not (tmp_path / "out").exists()
