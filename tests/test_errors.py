"""How errors are shown (danceanyway/errors.py): what a message echoes is escaped and cut, so a
crafted file or argument cannot write to the terminal (issue 33: ANSI escapes from a dance's
metadata printed raw on two lines, a 100 KB ``--genre`` echoed in full)."""

from __future__ import annotations

import json
import random
from pathlib import Path

import numpy as np
import pytest

from danceanyway.cli import main
from danceanyway.errors import MAX_LINE_CHARS, ConfigError, printable, shown

_PLAIN = "abcXYZ 019/._-:'\"\\é日本🙂"
_CONTROL = ["\x1b[31m", "\x1b]0;title\x07", "\n", "\r", "\t", "\x00", "\x7f", "\x85", "\x9b", "\u2028", "\u2029",
            "\u202e", "\u2066", "\x08", "\x1b[2J"]


def test_any_text_becomes_one_printable_line_of_bounded_length():
    """A seeded generator of texts: plain characters of many scripts, control characters, ANSI
    sequences, line and paragraph separators, bidi overrides, up to 5000 characters."""
    rng = random.Random(33)
    for _ in range(400):
        parts = [rng.choice(_CONTROL) if rng.random() < 0.2 else rng.choice(_PLAIN)
                 for _ in range(rng.choice([0, 1, 5, 50, 500, 5000]))]
        text = "".join(parts)
        line = printable(text)
        assert line.isprintable() and len(line) <= MAX_LINE_CHARS, repr(line[:80])
        assert len(line.splitlines()) <= 1 and "\x1b" not in line
        if text.isprintable() and len(text) <= MAX_LINE_CHARS:
            assert line == text  # what needs no escaping is shown as it is
        elif len(line) <= MAX_LINE_CHARS - 40:  # not cut: every printable character is kept, in order
            rest = iter(line)
            assert all(c in rest for c in text if c.isprintable())
    assert printable("a\x1b[31mred\nb") == "a\\x1b[31mred\\nb"
    assert printable("x" * 100_000, limit=100) == "x" * 60 + "... (99940 more characters)"


def test_a_value_is_echoed_as_its_cut_repr():
    assert shown("x" * 100) == "'" + "x" * 36 + "..."
    assert shown([1, 2]) == "[1, 2]" and shown("\x1b[31m") == "'\\x1b[31m'"


def test_a_100_kb_genre_is_cut_in_its_message():
    from danceanyway.genres import parse_genre

    with pytest.raises(ConfigError, match=r"^genre 'x{40,}\.\.\.: unknown; expected one of") as err:
        parse_genre("x" * 100_000)
    assert len(str(err.value)) < 300


@pytest.mark.parametrize("argument", ["d\x1b[31mred\x1b[0m.npz", "two\nlines.npz", "back\rwards.npz",
                                      "x" * 100_000 + ".npz"])
def test_every_error_line_the_cli_prints_is_escaped_and_cut(tmp_path, capsys, argument):
    """A motion file named with an ANSI escape, a newline or a carriage return, and a 100 KB
    argument: the error is one line, its control characters escaped, at most the line limit."""
    assert main(["convert", argument, "-o", str(tmp_path / "out"), "--quiet"]) == 1
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].isprintable() and len(lines[0]) <= MAX_LINE_CHARS + 40, repr(err[:200])
    assert lines[0].startswith("danceanyway convert: error: ")


def test_a_100_kb_genre_on_the_command_line_is_one_short_line(tmp_path, capsys):
    song, model = tmp_path / "song.wav", tmp_path / "m.pt"
    song.write_bytes(b"RIFF")
    model.write_bytes(b"not read: the genre is checked first")
    code = main(["generate", str(song), "--checkpoint", str(model), "--genre", "disco" * 20_000, "-o",
                 str(tmp_path / "out")])
    lines = capsys.readouterr().err.splitlines()
    assert code == 1 and len(lines) == 1 and len(lines[0]) < 400 and "disco" in lines[0], lines[0][:400]


def test_ansi_escapes_in_a_dances_song_path_are_escaped_when_viewed(tmp_path, capsys):
    """The song a dance's metadata names is echoed by ``view``; a crafted one cannot write to the terminal."""
    from fixtures.characters import moving_dance

    dance = moving_dance(frames=30, fps=30)
    path = dance.save(tmp_path / "d.npz")
    with np.load(path) as npz:
        arrays = {k: npz[k] for k in npz.files}
    meta = json.loads(str(arrays["metadata"]))
    meta["music"] = str(tmp_path / "\x1b[2J\x1b[31mgone\nsong.wav")
    arrays["metadata"] = np.array(json.dumps(meta))
    np.savez(path, **arrays)
    assert main(["view", str(path), "-o", str(tmp_path / "v.html"), "--quiet"]) == 1  # no such song
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "\x1b" not in err, repr(err)
    assert "\\x1b[2J\\x1b[31mgone\\nsong.wav: music file not found" in err, repr(err)
    from fixtures.audio import click_track

    click_track(Path(meta["music"]), seconds=1.0)  # the song exists: the page embeds it, and says so
    assert main(["view", str(path), "-o", str(tmp_path / "v.html"), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "\x1b" not in err and "note:" in err, repr(err)
    assert "embeds " + str(tmp_path) + "/\\x1b[2J\\x1b[31mgone\\nsong.wav, the song" in err, repr(err)
