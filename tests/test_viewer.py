"""The browser viewer: one self-contained page, and what a real headless Chromium makes of it.

The browser tests need Debian's ``chromium`` and ``chromium-driver`` and the ``selenium``
package; without them they skip with the reason (fixtures/browser.py).
"""

from __future__ import annotations

import base64
import json
import os
import re
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from danceanyway.cli import main
from danceanyway.motion.formats.npz import read_npz
from danceanyway.viewer import ViewerDance, build_page

from fixtures.audio import click_track
from fixtures.browser import headless_chromium
from fixtures.models import make_model_file


@pytest.fixture(scope="module")
def dances(tmp_path_factory):
    root = tmp_path_factory.mktemp("viewer")
    model = make_model_file(root / "tiny.pt")
    song = click_track(root / "song.wav", seconds=4.0)
    out = root / "out"
    assert main(["generate", str(song), "--checkpoint", str(model), "-o", str(out), "--format", "npz,html",
                 "--fps", "30", "--quiet"]) == 0
    assert main(["generate", str(song), "--checkpoint", str(model), "-o", str(root / "out2"), "--format", "npz",
                 "--fps", "30", "--seed", "3", "--quiet"]) == 0
    return {"root": root, "song": song, "a": out / "song.npz", "b": root / "out2" / "song.npz",
            "html": out / "song.html"}


def _page_data(page: str) -> dict:
    match = re.search(r'<script id="dance-data" type="application/json">(.*?)</script>', page, re.S)
    return json.loads(match.group(1))


def test_the_page_is_self_contained_and_holds_the_dance_exactly(dances):
    page = dances["html"].read_text(encoding="utf-8")
    assert not re.search(r'<(script|link|img|audio)[^>]+(src|href)="(https?:)?//', page)  # nothing fetched
    assert '<audio id="music" preload="auto" src="data:audio/' in page
    imports = json.loads(re.search(r'<script type="importmap">(.*?)</script>', page, re.S).group(1))["imports"]
    assert set(imports) == {"three", "three/core", "three/addons/OrbitControls.js"}
    assert all(uri.startswith("data:text/javascript;base64,") for uri in imports.values())
    data = _page_data(page)
    (dance,) = data["dances"]
    joints = np.frombuffer(base64.b64decode(dance["joints"]), dtype="<f4").reshape(-1, 24, 3)
    np.testing.assert_array_equal(joints, read_npz(dances["a"])["joints"])
    assert dance["fps"] == 30 and len(data["parents"]) == 24 and data["beats"]


def test_view_shows_several_dances_and_keeps_pages(dances, tmp_path, capsys):
    page = tmp_path / "both.html"
    assert main(["view", str(dances["a"]), str(dances["b"]), "-o", str(page), "--quiet"]) == 0
    assert [d["label"] for d in _page_data(page.read_text())["dances"]] == ["song", "song"]
    capsys.readouterr()
    assert main(["view", str(dances["a"]), "-o", str(page)]) == 1
    assert capsys.readouterr().err.strip() == f"danceanyway view: error: {page}: already exists (pass --overwrite to replace it)"
    assert main(["view", str(tmp_path / "none.npz"), "-o", str(tmp_path / "x.html")]) == 1
    assert not (tmp_path / "x.html").exists()


def test_view_writes_its_page_beside_the_first_dance(dances, tmp_path, monkeypatch, capsys):
    """Without -o the page is <first dance>.html beside that dance, wherever the command runs."""
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    assert main(["view", str(dances["b"]), "--no-music", "--quiet"]) == 0
    page = dances["b"].parent / "song.html"
    assert page.is_file() and not any(elsewhere.iterdir())
    page.unlink()


def test_build_page_refuses_broken_joints():
    from danceanyway.errors import MotionFormatError

    bad = ViewerDance(label="bad", joints=np.full((3, 24, 3), np.nan, np.float32), fps=30.0)
    with pytest.raises(MotionFormatError, match="bad: joints must be finite"):
        build_page([bad], title="x")


# ----------------------------------------------------------------------------- the browser

def _open(driver, page: Path) -> None:
    driver.get(page.resolve().as_uri())
    for _ in range(100):
        if driver.execute_script("return document.body.dataset.ready === '1'"):
            return
        time.sleep(0.1)
    raise AssertionError(f"the viewer never became ready; console: {driver.get_log('browser')}")


@pytest.fixture(scope="module")
def browser():
    driver = headless_chromium()
    yield driver
    driver.quit()


def test_the_page_plays_in_a_real_browser(browser, dances, tmp_path):
    page = tmp_path / "both.html"
    assert main(["view", str(dances["a"]), str(dances["b"]), "-o", str(page), "--quiet"]) == 0
    _open(browser, page)
    errors = [e for e in browser.get_log("browser") if e["level"] in ("SEVERE", "WARNING")]
    assert errors == [], errors
    # the pose the page holds at a time is the npz's frame at that time, for both dancers
    for t in (0.0, 1.25, 3.3):
        browser.execute_script(f"window.danceViewer.seek({t})")
        for i, path in enumerate((dances["a"], dances["b"])):
            joints = read_npz(path)["joints"]
            frame = min(int(np.floor(t * 30 + 1e-6)), len(joints) - 1)
            assert browser.execute_script(f"return window.danceViewer.frame({i})") == frame
            pose = np.array(browser.execute_script(f"return window.danceViewer.pose({i})"))
            np.testing.assert_allclose(pose, joints[frame], atol=1e-6)
    # the canvas is not blank (at the start, where the camera looks: the test model's dance drifts)
    browser.execute_script("window.danceViewer.seek(0)")
    shot = tmp_path / "viewer.png"
    browser.find_element("id", "stage").screenshot(str(shot))
    from matplotlib.image import imread

    pixels = imread(shot)[..., :3].reshape(-1, 3)
    assert len(np.unique((pixels * 255).astype(int), axis=0)) > 50 and pixels.std() > 0.02
    # play advances the time (the audio clock), pause holds it
    browser.execute_script("window.danceViewer.seek(0); return window.danceViewer.play()")
    time.sleep(1.0)
    t1 = browser.execute_script("return window.danceViewer.time()")
    assert 0.3 < t1 < 3.0
    browser.execute_script("window.danceViewer.pause()")
    held = browser.execute_script("return window.danceViewer.time()")
    time.sleep(0.3)
    assert browser.execute_script("return window.danceViewer.time()") == pytest.approx(held, abs=1e-3)


def test_keyboard_and_speed(browser, dances):
    _open(browser, dances["html"])
    body = browser.find_element("tag name", "body")
    body.send_keys("\ue014")  # → : one second on
    assert browser.execute_script("return window.danceViewer.time()") == pytest.approx(1.0, abs=0.05)
    body.send_keys("\ue012")  # ←
    assert browser.execute_script("return window.danceViewer.time()") == pytest.approx(0.0, abs=0.05)
    browser.execute_script("window.danceViewer.setRate(2)")
    body.send_keys(" ")  # space: play
    time.sleep(0.8)
    body.send_keys(" ")  # space: pause
    assert not browser.execute_script("return window.danceViewer.playing()")
    assert browser.execute_script("return window.danceViewer.time()") > 0.9  # twice as fast as the clock


def test_the_song_a_dance_names_is_embedded_visibly_or_not_at_all(dances, tmp_path, capsys):
    """A page is meant to be mailed: the song named by a dance's metadata is embedded with a line
    saying which file it is, or not at all (--no-music); --music is taken as given."""
    page = tmp_path / "p.html"
    assert main(["view", str(dances["a"]), "-o", str(page), "--quiet"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"danceanyway view: note: {page} embeds {dances['song'].resolve()}, the song {dances['a']} "
                   f"names (--music SONG for another, --no-music for none)"]
    assert 'src="data:audio/' in page.read_text()
    assert main(["view", str(dances["a"]), "-o", str(page), "--no-music", "--overwrite", "--quiet"]) == 0
    assert capsys.readouterr().err == "" and 'src="data:audio/' not in page.read_text()
    assert main(["view", str(dances["a"]), "-o", str(page), "--music", str(dances["song"]), "--overwrite",
                 "--quiet"]) == 0
    assert capsys.readouterr().err == "" and 'src="data:audio/' in page.read_text()


@pytest.mark.parametrize("field, value, message", [
    ("music", 5, "metadata 'music' is a int, expected a file path"),
    ("music", ["a.wav"], "metadata 'music' is a list, expected a file path"),
    ("start", "ten", "metadata 'start' 'ten', expected seconds >= 0"),
    ("start", [1], "metadata 'start' \\[1\\], expected seconds >= 0"),
    ("start", 1e308, "metadata 'start' 1e\\+308, expected seconds >= 0"),
    ("start", -3, "metadata 'start' -3, expected seconds >= 0"),
])
def test_bad_metadata_song_is_one_line(dances, tmp_path, capsys, field, value, message):
    with np.load(dances["a"]) as npz:
        arrays = {k: npz[k] for k in npz.files}
    meta = json.loads(str(arrays["metadata"]))
    meta[field] = value
    arrays["metadata"] = np.array(json.dumps(meta))
    crafted = tmp_path / "crafted.npz"
    np.savez(crafted, **arrays)
    assert main(["view", str(crafted), "-o", str(tmp_path / "x.html")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.search(message, err[0]) and str(crafted) in err[0], err
    assert not (tmp_path / "x.html").exists()


@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_while_the_music_is_encoded_stops_the_command(dances, tmp_path, capsys, monkeypatch,
                                                               signum, code):
    """libsndfile's write callback swallows a Ctrl-C: the signal is held while the music is
    encoded and stops the command right after (issue 20: it used to exit 0 with a corrupt mp3)."""
    import soundfile

    real = soundfile.write

    def swallowing(*args, **kwargs):
        try:
            os.kill(os.getpid(), signum)  # arrives mid-encode, as a user's Ctrl-C would
            time.sleep(0.05)
        except BaseException:  # what the C callback does with it
            pass
        return real(*args, **kwargs)

    monkeypatch.setattr(soundfile, "write", swallowing)
    page = tmp_path / "p.html"
    # As in a command's own process: Ctrl-C raises KeyboardInterrupt (a test run may have changed it).
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        assert main(["view", str(dances["a"]), "-o", str(page), "--quiet"]) == code
    finally:
        signal.signal(signal.SIGINT, previous)
    assert not page.exists() and list(tmp_path.iterdir()) == []
    assert capsys.readouterr().err.strip().splitlines()[-1] in ("danceanyway view: interrupted",
                                                                "danceanyway view: terminated")
