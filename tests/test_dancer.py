"""danceanyway.Dancer: one session that loads the model once and dances songs whole or as a stream.

The stream's contract: its pieces, joined, are the dance ``.dance`` returns, bit for bit; each
piece is a Dance of its own span. The tiny random model is the hard case for that (its wrists
whip, so the wrist limit runs many rounds near every piece's end); the bundled model is the
one users stream.
"""

from __future__ import annotations

import numpy as np
import pytest

from danceanyway.errors import AudioError, CheckpointError, ConfigError

from fixtures.audio import click_track

FIELDS = ("joints", "bones", "root", "rotations", "beat_times")


@pytest.fixture(scope="module")
def songs(tmp_path_factory):
    root = tmp_path_factory.mktemp("dancer")
    return {"a": click_track(root / "a.wav", seconds=32.0), "b": click_track(root / "b.wav", seconds=4.0, bpm=100.0),
            "root": root}


@pytest.fixture(scope="module")
def tiny(tiny_model):
    from danceanyway import Dancer

    return Dancer(tiny_model, "cpu")


def _assert_same_dance(joined, dance):
    for name in FIELDS:
        a, b = getattr(joined, name), getattr(dance, name)
        assert a.dtype == b.dtype and a.shape == b.shape, name
        assert np.array_equal(a, b), f"{name}: differs by up to {np.abs(a - b).max():.3g}"
    assert joined.fps == dance.fps and joined.model_fps == dance.model_fps
    assert joined.metadata == dance.metadata


@pytest.mark.parametrize("options", [dict(seed=0), dict(seed=3, fps=60, travel="predictor"),
                                     dict(seed=1, fps=10, start=1.5, end=29.0)])
def test_the_pieces_of_a_stream_join_to_the_dance_bit_for_bit(tiny, songs, options):
    from danceanyway.dancer import join_pieces

    pieces = list(tiny.stream(songs["a"], **options))
    dance = tiny.dance(songs["a"], **options)
    assert len(pieces) >= 2
    firsts = [p.metadata["piece"]["first"] for p in pieces]
    assert firsts[0] == 0 and [p.metadata["piece"]["index"] for p in pieces] == list(range(len(pieces)))
    assert np.array_equal(np.diff(firsts), [p.bones.shape[0] for p in pieces[:-1]])  # contiguous spans
    _assert_same_dance(join_pieces(pieces), dance)


def test_the_bundled_model_streams_the_dance_it_dances(songs):
    from danceanyway import Dancer
    from danceanyway.dancer import join_pieces

    dancer = Dancer(device="cpu")
    pieces = list(dancer.stream(songs["a"], seed=2, genre="krump"))
    _assert_same_dance(join_pieces(pieces), dancer.dance(songs["a"], seed=2, genre="krump"))


def test_a_piece_is_a_dance_of_its_own_span(tiny, songs, tmp_path):
    from danceanyway.motion import read_motion

    first, second, *_ = tiny.stream(songs["a"], seed=0, fps=30)
    assert first.duration == pytest.approx(7.0)  # the first four windows' settled frames
    assert first.joints.shape == (210, 24, 3) and first.rotations.shape == (210, 24, 3)
    assert second.metadata["piece"]["start"] == pytest.approx(7.0)
    assert second.metadata["start"] == pytest.approx(7.0) and second.metadata["duration"] == second.duration
    assert np.all((second.beat_times >= 0) & (second.beat_times < second.duration))
    saved = read_motion(second.save(tmp_path / "piece.npz"))
    np.testing.assert_array_equal(saved.joints, second.joints)


def test_one_dancer_dances_many_songs_as_generate_does(tiny, tiny_model, songs):
    from danceanyway.dancer import generate

    take = tiny.take(seed=4, fps=30)
    for song in (songs["a"], songs["b"]):
        _assert_same_dance(take.dance(song), generate(song, checkpoint=tiny_model, device="cpu", seed=4))


def test_bad_arguments_are_one_line_before_any_piece(tiny, songs, tmp_path):
    from danceanyway import Dancer

    with pytest.raises(CheckpointError, match="missing.pt: checkpoint not found"):
        Dancer(tmp_path / "missing.pt")
    with pytest.raises(ConfigError, match="fps=25"):
        tiny.take(fps=25)
    with pytest.raises(ConfigError, match="genre"):
        tiny.stream(songs["a"], genre="polka")
    with pytest.raises(AudioError, match="nothing.wav: music file not found"):
        tiny.stream(tmp_path / "nothing.wav")  # at the call, not at the first piece
    with pytest.raises(AudioError, match="is a folder"):
        tiny.dance(songs["root"])


def test_the_dancer_is_in_the_package_root():
    import danceanyway

    assert {"Dancer", "generate"} <= set(dir(danceanyway))
    from danceanyway.dancer import Dancer

    assert danceanyway.Dancer is Dancer
