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


@pytest.mark.parametrize("theirs", [".x.npz.swp", ".x.npz.sha256", ".x.npz.abc12345.npz", ".x.npz.dancetmp-",
                                    ".x.npz.dancetmp-AB", ".x.npz.dancetmp-abc", ".other.npz.dancetmp-abc12345.npz",
                                    # issue 33: a prefix and 8 characters matched, whatever followed
                                    ".x.npz.dancetmp-abcdefgh.npz.keep", ".x.npz.dancetmp-abcdefgh.bvh",
                                    ".x.npz.dancetmp-abcdefghi.npz", ".x.npz.dancetmp-ABCDEFGH.npz"])
def test_the_sweep_removes_only_its_own_temp_files(tmp_path, theirs):
    """A killed writer's temporary file goes; whatever else a user keeps beside the output stays,
    files and folders alike, even where the name is close to ours (rsync's care)."""
    from danceanyway.io import TEMP_MARK, atomic_write_bytes, own_temp

    stale = tmp_path / f".x.npz.{TEMP_MARK}k3j9_q0z.npz"
    stale.write_bytes(b"left by a SIGKILL")
    (tmp_path / theirs).write_bytes(b"the user's")
    (tmp_path / f"{theirs}.d").mkdir()
    (tmp_path / f".x.npz.{TEMP_MARK}abcdefgh.dir").mkdir()  # a folder is never a temp file
    assert own_temp(stale, name="x.npz") and not own_temp(tmp_path / theirs, name="x.npz")
    atomic_write_bytes(tmp_path / "x.npz", b"new")
    assert not stale.exists() and (tmp_path / theirs).read_bytes() == b"the user's"
    assert (tmp_path / f"{theirs}.d").is_dir() and (tmp_path / f".x.npz.{TEMP_MARK}abcdefgh.dir").is_dir()
    assert (tmp_path / "x.npz").read_bytes() == b"new"


_NAME_CHARACTERS = "abcXYZ019 _-.~é"
_RANDOM_CHARACTERS = "abcdefghijklmnopqrstuvwxyz0123456789_"  # tempfile's


def _writer_could_make(base: str, name: str) -> bool:
    """Whether the writer could name a temporary file of ``name`` ``base`` (its rule, restated)."""
    from pathlib import Path

    from danceanyway.io import TEMP_MARK, TEMP_SUFFIXES

    lead = f".{name}.{TEMP_MARK}"
    rest = base[len(lead):]
    return (base.startswith(lead) and len(rest) >= 8 and all(c in _RANDOM_CHARACTERS for c in rest[:8])
            and rest[8:] in (Path(name).suffix, *TEMP_SUFFIXES))


def test_the_sweep_matches_exactly_the_names_the_writer_makes(tmp_path):
    """A seeded generator: destinations of many names and suffixes, the temporary names the
    writer really gives them, and those names mutated (a character added, dropped or changed,
    another suffix, ``.keep`` after it): the sweep removes a stale file exactly when the writer
    could have named it, so the writer's own are all found and a user's near-misses all stay."""
    import random

    from danceanyway.io import atomic_path, own_temp, remove_stale_temps

    rng = random.Random(33)
    folder = tmp_path / "out"
    for case in range(30):
        stem = "".join(rng.choice(_NAME_CHARACTERS) for _ in range(rng.randint(1, 12))).strip(".") or "d"
        name = stem + rng.choice([".npz", ".bvh", ".pkl", "", ".tar.gz", ".PNG", ".mp4"])
        suffix = rng.choice([None, None, ".png", ".mp4"])
        with atomic_path(folder / name, suffix=suffix) as tmp:
            real = tmp.name
        assert own_temp(real, name=name) and own_temp(real) and _writer_could_make(real, name), real
        mutants = {real + rng.choice(["~", ".keep", "x", ".npz"]), real[:-1], real.upper(),
                   real.replace(".dancetmp-", ".dancetmp-" + rng.choice(_RANDOM_CHARACTERS), 1),
                   real[: len(real) - len(tmp.suffix)] + rng.choice([".bvh", ".npzz", "", ".png.tmp"])}
        at = real.index(".dancetmp-") + len(".dancetmp-") + rng.randrange(8)
        mutants.add(real[:at] + rng.choice("ABC-.~") + real[at + 1:])
        for base in sorted(mutants | {real}):
            (folder / base).write_bytes(b"a stale temporary file, or a user's")
        removed = {p.name for p in remove_stale_temps(folder, name=name)}
        expected = {base for base in mutants | {real} if _writer_could_make(base, name)}
        assert real in expected and removed == expected, (name, removed ^ expected)
        for base in mutants - expected:
            assert (folder / base).exists() and not own_temp(base, name=name) and not own_temp(base)
            (folder / base).unlink()
        assert {p.name for p in folder.iterdir()} == {name}
        (folder / name).unlink()


def test_a_writer_cannot_give_a_temporary_file_a_suffix_the_sweep_would_not_know(tmp_path):
    from danceanyway.io import atomic_path

    with pytest.raises(ValueError, match=r"temporary suffix '\.jpg' is neither x\.npz's"):
        with atomic_path(tmp_path / "x.npz", suffix=".jpg"):
            pass
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("mode", [0o600, 0o640, 0o755, 0o444])
def test_overwriting_keeps_the_mode_of_the_file_it_replaces(tmp_path, mode):
    import os
    import stat

    from danceanyway.io import atomic_write_bytes

    target = tmp_path / "x.bvh"
    target.write_bytes(b"old")
    os.chmod(target, mode)
    atomic_write_bytes(target, b"new")
    assert target.read_bytes() == b"new" and stat.S_IMODE(target.stat().st_mode) == mode
    fresh = tmp_path / "fresh.bvh"
    atomic_write_bytes(fresh, b"x")
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(fresh.stat().st_mode) == 0o666 & ~umask


@pytest.mark.parametrize("failure", ["package error", "os error", "os error, second name"])
def test_errors_while_writing_name_the_destination_not_its_temp_file(tmp_path, failure):
    """Issue 20: hidden temp names (.d.npz.dancetmp-XXXX.npz) appeared in place of the destination."""
    import errno

    from danceanyway.errors import MotionFormatError
    from danceanyway.io import TEMP_MARK, atomic_files

    finals = [tmp_path / "d.npz", tmp_path / "sub" / "d.bvh"]
    with pytest.raises((MotionFormatError, OSError)) as err:
        with atomic_files(finals) as temps:
            if failure == "package error":
                raise MotionFormatError(f"{temps[1]}: metadata lacks ['seed'] (in {temps[1].name})")
            if failure == "os error":
                raise OSError(errno.ENOSPC, "No space left on device", str(temps[0]))
            raise OSError(errno.EXDEV, "Invalid cross-device link", str(temps[0]), None, str(temps[1]))
    text = str(err.value)
    assert TEMP_MARK not in text, text
    assert str(finals[1] if failure == "package error" else finals[0]) in text
    if failure == "os error, second name":
        assert err.value.filename2 == str(finals[1])


def test_a_new_folder_is_removed_on_bad_input_and_kept_on_an_interruption(tmp_path):
    from danceanyway.errors import DatasetError
    from danceanyway.io import removed_if_new_on_error

    def fill(folder, error):
        with removed_if_new_on_error(folder) as out:
            out.mkdir(parents=True, exist_ok=True)
            (out / "part.npz").write_bytes(b"x")
            raise error

    with pytest.raises(DatasetError):
        fill(tmp_path / "new", DatasetError("bad input"))
    assert not (tmp_path / "new").exists()
    with pytest.raises(KeyboardInterrupt):
        fill(tmp_path / "stopped", KeyboardInterrupt())
    assert (tmp_path / "stopped" / "part.npz").exists()  # resumable, not thrown away
    (tmp_path / "old").mkdir()
    with pytest.raises(DatasetError):
        fill(tmp_path / "old", DatasetError("bad input"))
    assert (tmp_path / "old" / "part.npz").exists()
