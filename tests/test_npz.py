"""The dance npz (motion/formats/npz.py): its layout, a round trip, and what it refuses."""

from __future__ import annotations

import json

import numpy as np
import pytest

from danceanyway.errors import MotionFormatError, OutputExistsError


def test_npz_layout_round_trip_and_errors(tmp_path):
    from danceanyway.motion.formats.npz import read_npz, write_npz

    meta = {"fps": 30, "model_fps": 10, "duration": 0.2, "checkpoint_sha256": "ab", "seed": 3,
            "package_version": "0.1.0", "music": "song.wav"}
    args = dict(joints=np.zeros((6, 24, 3)), bones=np.ones((2, 23, 3)), root=np.zeros((2, 3)),
                beat_times=np.array([0.5]), metadata=meta)
    path = write_npz(tmp_path / "d.npz", **args)
    with np.load(path) as raw:  # plain arrays only: readable without allow_pickle
        assert sorted(raw.files) == ["beat_times", "bones", "joints", "metadata", "root"]
        assert json.loads(str(raw["metadata"]))["seed"] == 3
    back = read_npz(path)
    assert back["joints"].shape == (6, 24, 3) and back["metadata"] == meta
    with pytest.raises(OutputExistsError, match="d.npz: already exists"):
        write_npz(path, **args)
    with pytest.raises(MotionFormatError, match=r"metadata lacks \['seed'\]"):
        write_npz(tmp_path / "e.npz", **{**args, "metadata": {k: v for k, v in meta.items() if k != "seed"}})
    with pytest.raises(MotionFormatError, match=r"root has shape \(3, 3\); expected \(2, 3\)"):
        write_npz(tmp_path / "f.npz", **{**args, "root": np.zeros((3, 3))})
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(MotionFormatError, match="other.npz: not a danceanyway dance"):
        read_npz(tmp_path / "other.npz")


@pytest.mark.parametrize("content, message", [
    (b"hello", "not a zip of .npy arrays"),
    (b"\x80\x04K\x01.", "not a zip of .npy arrays"),  # a real pickle, named .npz
    ("objects", "it holds arrays of Python objects"),
])
def test_an_npz_that_would_need_unpickling_says_so_without_numpys_advice(tmp_path, content, message):
    """numpy's message advises loading such a file with allow_pickle; ours says why we do not."""
    import zipfile

    from danceanyway.errors import MotionFormatError
    from danceanyway.motion import read_motion

    path = tmp_path / "x.npz"
    if content == "objects":
        np.save(tmp_path / "joints.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
        with zipfile.ZipFile(path, "w") as z:
            z.write(tmp_path / "joints.npy", "joints.npy")
    else:
        path.write_bytes(content)
    with pytest.raises(MotionFormatError, match=rf"x.npz: cannot read npz: {message}") as err:
        read_motion(path, fps=30)
    assert "allow_pickle" not in str(err.value) and "pickle.load" not in str(err.value)


@pytest.mark.parametrize("metadata", ['{"fps": ' + "9" * 5000 + "}", "[" * 100_000 + "]" * 100_000,
                                      '{"fps": 1e400}', "{not json"])
def test_hostile_metadata_json_is_one_line(tmp_path, metadata):
    """A 5000-digit number, JSON nested 100k deep, an overflowing float: the package's error
    naming the file, not an internal ValueError, RecursionError or OverflowError."""
    from danceanyway.motion import read_motion

    path = tmp_path / "m.npz"
    np.savez(path, joints=np.zeros((3, 24, 3)), metadata=np.array(metadata))
    with pytest.raises(MotionFormatError, match="m.npz: "):
        read_motion(path)


@pytest.mark.parametrize("beats, frames", [(5_000_000, 900), (1000, 300), (200, 6)])
def test_more_beats_than_any_music_has_is_refused(tmp_path, beats, frames):
    """A dance npz declaring millions of beats (issue 20: 5M made the viewer page take 283 s to
    open) is refused in one line: no music has more than 8 beats a second."""
    from danceanyway.motion import read_motion
    from danceanyway.motion.formats.npz import write_npz

    meta = {"fps": 30, "model_fps": 30, "duration": frames / 30, "checkpoint_sha256": None, "seed": 0,
            "package_version": "0.1.0", "music": None}
    path = tmp_path / "d.npz"
    np.savez(path, joints=np.zeros((frames, 24, 3)), bones=np.ones((frames, 23, 3)), root=np.zeros((frames, 3)),
             beat_times=np.linspace(0, frames / 30, beats), metadata=np.array(json.dumps(meta)))
    with pytest.raises(MotionFormatError, match=rf"d.npz: beat_times holds {beats} beats for .* s of dance"):
        read_motion(path)
    with pytest.raises(MotionFormatError, match="more than 8 a second"):
        write_npz(tmp_path / "e.npz", joints=np.zeros((frames, 24, 3)), bones=np.ones((frames, 23, 3)),
                  root=np.zeros((frames, 3)), beat_times=np.linspace(0, 1, beats), metadata=meta)


def test_the_viewer_marks_only_the_beats_of_the_dance(tmp_path):
    from danceanyway.viewer import ViewerDance, build_page

    page = build_page([ViewerDance(label="d", joints=np.zeros((30, 24, 3)), fps=30.0,
                                   beat_times=np.arange(-5.0, 100.0, 0.5))], title="t")
    data = json.loads(page.split('<script id="dance-data" type="application/json">')[1].split("</script>")[0])
    assert data["beats"] == [0.0, 0.5, 1.0]


# ------------------------------------------------------------------------- what a member costs (issue 33)

def _npz_of(path, members: dict[str, tuple[dict, object]]) -> None:
    """An npz written member by member: name -> (.npy header, the data: bytes, or a count of
    zero bytes streamed in 4 MB pieces, so a huge member is never in memory)."""
    import zipfile

    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name, (header, data) in members.items():
            with archive.open(f"{name}.npy", "w", force_zip64=True) as member:
                np.lib.format.write_array_header_1_0(member, header)
                if isinstance(data, bytes):
                    member.write(data)
                else:
                    for start in range(0, data, 4 << 20):
                        member.write(bytes(min(4 << 20, data - start)))


def _header(shape, descr="<f4") -> dict:
    return {"descr": descr, "fortran_order": False, "shape": tuple(shape)}


def test_a_member_that_inflates_a_thousand_times_is_refused_before_it_is_read(tmp_path):
    """Issue 33 (6): a 445 KB npz whose joints inflate to 432 MB (the 4 GiB check was on the
    compressed size only)."""
    from danceanyway.motion import read_motion
    from fixtures.motion import peak_memory

    path = tmp_path / "bomb.npz"
    _npz_of(path, {"joints": (_header((1_500_000, 24, 3)), 432_000_000),
                   "fps": (_header((), "<f8"), np.float64(30).tobytes())})
    assert path.stat().st_size < 600_000
    with peak_memory() as peak:
        with pytest.raises(MotionFormatError, match=r"bomb\.npz: its 'joints' array inflates to 432\.0 MB from "
                                                    r"4\d\d\.\d KB \(over 100 times"):
            read_motion(path)
    assert peak[0] < 16 << 20, peak


def test_a_header_declaring_more_than_the_member_holds_is_refused_before_allocating(tmp_path):
    from danceanyway.motion import read_motion
    from fixtures.motion import peak_memory

    path = tmp_path / "liar.npz"
    _npz_of(path, {"joints": (_header((10 ** 9, 24, 3)), bytes(288)), "fps": (_header((), "<f8"), np.float64(30).tobytes())})
    with peak_memory() as peak:
        with pytest.raises(MotionFormatError, match=r"liar\.npz: its 'joints' array declares shape "
                                                    r"\(1000000000, 24, 3\) of float32 \(288000000000 bytes\) but holds 288"):
            read_motion(path)
    assert peak[0] < 8 << 20, peak


def test_members_are_read_exactly_when_their_sizes_are_honest(tmp_path, monkeypatch):
    """A seeded generator: arrays of every compressibility (from noise to zeros) and headers
    declaring a few frames more or fewer than they hold, under a 5x inflation limit: an array
    is read, unchanged, exactly when it inflates at most 5x and holds what it declares."""
    import zipfile

    from danceanyway.motion import read_motion
    from danceanyway.motion.formats import npz

    monkeypatch.setattr(npz, "MAX_INFLATE_RATIO", 5)
    monkeypatch.setattr(npz, "INFLATE_ALLOWANCE", 0)
    rng = np.random.default_rng(33)
    outcomes = {"read": 0, "inflates": 0, "declares": 0}
    for case in range(60):
        frames = int(rng.integers(2, 200))
        joints = rng.normal(size=(frames, 24, 3)).astype("<f4")
        joints[rng.random(frames) < rng.random()] = 0.0  # from none to nearly all frames zero
        lie = int(rng.integers(-2, 3)) if rng.random() < 0.3 else 0
        path = tmp_path / f"m{case}.npz"
        _npz_of(path, {"joints": (_header((frames + lie, 24, 3)), joints.tobytes()),
                       "fps": (_header((), "<f8"), np.float64(30).tobytes())})
        with zipfile.ZipFile(path) as archive:
            inflates = any(i.file_size > 5 * i.compress_size for i in archive.infolist())
        try:
            motion = read_motion(path)
        except MotionFormatError as err:
            kind = "inflates" if "inflates to" in str(err) else "declares" if "declares shape" in str(err) else str(err)
            assert kind == ("inflates" if inflates else "declares") and (inflates or lie > 0), (case, str(err))
            outcomes[kind] += 1
            continue
        assert not inflates and lie <= 0, case
        np.testing.assert_array_equal(motion.joints, joints[:frames + lie].astype(np.float64))
        outcomes["read"] += 1
    assert min(outcomes.values()) >= 5, outcomes
