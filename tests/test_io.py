"""Atomic file output (danceanyway/io.py): a live writer's temporary file is kept, and a file that
appears while writing is never replaced.

What a killed run leaves behind, seen from the command line, is in test_faults.py.
"""

from __future__ import annotations

import pytest


def test_a_live_writers_temp_file_is_kept(tmp_path):
    from danceanyway.io import atomic_path, remove_stale_temps

    with atomic_path(tmp_path / "x.npz") as tmp:
        tmp.write_bytes(b"being written")
        assert remove_stale_temps(tmp_path) == [] and tmp.exists()
    assert (tmp_path / "x.npz").read_bytes() == b"being written"


def test_a_file_that_appears_while_writing_is_not_replaced(tmp_path):
    from danceanyway.errors import OutputExistsError
    from danceanyway.io import atomic_path

    target = tmp_path / "x.txt"
    with pytest.raises(OutputExistsError, match="x.txt: already exists"):
        with atomic_path(target, overwrite=False) as tmp:
            tmp.write_text("ours")
            target.write_text("theirs")  # another process wins the race
    assert target.read_text() == "theirs" and sorted(p.name for p in tmp_path.iterdir()) == ["x.txt"]
