"""The batch driver (danceanyway/batch.py): outputs planned before any work, every input written in
every format, a failed input recorded in one line while the others go on.

The same driver seen from ``generate`` under OS faults (a full disk, a read-only folder) is in
test_faults.py.
"""

from __future__ import annotations

import errno
import os
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from danceanyway.batch import run_batch
from danceanyway.errors import ConfigError
from danceanyway.motion.formats.npz import read_npz


def tiny_dance(seed: int) -> SimpleNamespace:
    """A dance with the fields the npz writer takes (the ``seed`` tells the dances apart)."""
    meta = {"fps": 30, "model_fps": 10, "duration": 0.2, "checkpoint_sha256": None, "seed": seed,
            "package_version": "0", "music": None}
    return SimpleNamespace(joints=np.zeros((6, 24, 3)), fps=30, bones=np.ones((2, 23, 3)), root=np.zeros((2, 3)),
                           model_fps=10, beat_times=np.zeros(0), rotations=np.zeros((6, 24, 3)), metadata=meta)


def batch(inputs, out: Path, *, make=None, check=None, overwrite=False):
    """run_batch for songs named by their stem, writing npz; returns (result, order of calls).

    By default every song's dance is ``tiny_dance`` with the song's position as its seed."""
    calls = []

    def made(path: Path):
        calls.append(("make", path.name))
        return make(path) if make is not None else tiny_dance([str(p) for p in inputs].index(str(path)))

    def checked(path: Path):
        calls.append(("check", path.name))
        if check is not None:
            check(path)

    result = run_batch(inputs, out_dir=out, formats=["npz"], overwrite=overwrite, name_of=lambda p: p.stem,
                       check=checked, make=made,
                       on_error=lambda item, reason: calls.append(("error", Path(item).name)),
                       on_done=lambda item, outputs, dance, seconds: calls.append(("done", Path(item).name)))
    return result, calls


def test_every_input_is_written_after_all_are_checked(tmp_path):
    out = tmp_path / "out"
    result, calls = batch(["a.wav", "b.wav"], out)
    assert calls == [("check", "a.wav"), ("check", "b.wav"), ("make", "a.wav"), ("done", "a.wav"),
                     ("make", "b.wav"), ("done", "b.wav")]
    assert [(item, [p.name for p in outputs]) for item, outputs, _, _ in result.done] == [
        ("a.wav", ["a.npz"]), ("b.wav", ["b.npz"])]
    assert result.failed == []
    assert read_npz(out / "a.npz")["metadata"]["seed"] != read_npz(out / "b.npz")["metadata"]["seed"]


def test_outputs_are_planned_before_any_work(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "old.npz").write_bytes(b"mine")
    inputs = ["x/song.wav", "y/song.wav", "old.wav", "bad.wav"]

    def check(path):
        if path.name == "bad.wav":
            raise ConfigError(f"{path}: not a song")

    result, calls = batch(inputs, out, check=check)
    assert [c for c in calls if c[0] == "make"] == [("make", "song.wav")]  # only the first song.wav
    assert result.failed == [
        ("y/song.wav", f"y/song.wav: its output {out / 'song.npz'} is also the output of x/song.wav"),
        ("old.wav", f"{out / 'old.npz'}: already exists (pass --overwrite to replace it)"),
        ("bad.wav", "bad.wav: not a song"),
    ]
    assert (out / "old.npz").read_bytes() == b"mine"
    result, _ = batch(["old.wav"], out, overwrite=True)
    assert result.failed == [] and read_npz(out / "old.npz")["joints"].shape == (6, 24, 3)


def test_a_failed_input_is_one_line_and_the_others_go_on(tmp_path):
    out = tmp_path / "out"

    def make(path):
        if path.name == "full.wav":
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(out / "full.npz"))
        if path.name == "odd.wav":
            raise ConfigError("odd.wav: cannot dance to this")
        return tiny_dance(0)

    def check(path):
        if path.name == "late.wav":
            raise ConfigError("late.wav: refused")

    result, calls = batch(["full.wav", "ok.wav", "odd.wav", "late.wav"], out, check=check, make=make)
    assert [item for item, *_ in result.done] == ["ok.wav"]
    # In input order, though late.wav failed first (in the plan, before any dance was made).
    assert result.failed == [("full.wav", f"{out / 'full.npz'}: No space left on device"),
                             ("odd.wav", "odd.wav: cannot dance to this"), ("late.wav", "late.wav: refused")]
    assert [c for c in calls if c[0] == "error"] == [("error", "late.wav"), ("error", "full.wav"),
                                                    ("error", "odd.wav")]
    assert sorted(p.name for p in out.iterdir()) == ["ok.npz"]


def test_convert_reports_a_batch_as_generate_does(tmp_path, capsys):
    """One line per failure, a line per motion done, and the summary line (convert printed none)."""
    from danceanyway.cli import main
    from fixtures.characters import moving_dance

    good = moving_dance(frames=30, fps=30).save(tmp_path / "good.npz")
    missing = tmp_path / "missing.npz"
    assert main(["convert", str(good), str(missing), "-o", str(tmp_path / "out"), "--format", "npz"]) == 1
    out, err = capsys.readouterr()
    assert out.splitlines()[0].startswith(f"{good} -> {tmp_path / 'out' / 'good.npz'}")
    lines = err.splitlines()
    assert lines[0].startswith(f"danceanyway convert: error: {missing}: motion not found")
    assert lines[1].startswith(f"1 of 2 motions converted; failed: {missing} (motion not found")
    assert (tmp_path / "out" / "good.npz").is_file() and not (tmp_path / "out" / "missing.npz").exists()
