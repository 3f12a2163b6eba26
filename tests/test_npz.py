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
