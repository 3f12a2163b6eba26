"""The perceptual study: create, a live server (bad input, 20 participants at once, SIGKILL),
the results against hand-computed numbers, and a participant in headless Chromium."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("starlette", reason="the study server needs danceanyway[study] (starlette, uvicorn)")
pytest.importorskip("uvicorn", reason="the study server needs danceanyway[study] (starlette, uvicorn)")

from danceanyway.cli import main  # noqa: E402
from danceanyway.study.manifest import load_manifest  # noqa: E402
from danceanyway.study.results import holm, write_results  # noqa: E402
from danceanyway.study.store import DB_NAME, Store  # noqa: E402

from fixtures.audio import click_track  # noqa: E402
from fixtures.browser import headless_chromium  # noqa: E402
from fixtures.cli import REPO  # noqa: E402
from fixtures.models import make_model_file  # noqa: E402

TOKEN = "test-token-0123456789"


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    root = tmp_path_factory.mktemp("study")
    model = make_model_file(root / "tiny.pt")
    music = root / "music"
    music.mkdir()
    for i, bpm in enumerate((100, 120, 140)):
        click_track(music / f"song{i}.wav", seconds=3.0, bpm=bpm)
    for name, seed in (("ours", 0), ("other", 5), ("gt", 9)):
        assert main(["generate", *[str(p) for p in sorted(music.iterdir())], "--checkpoint", str(model), "-o",
                     str(root / name), "--format", "npz", "--seed", str(seed), "--quiet"]) == 0
    folder = root / "S"
    assert main(["study", "create", str(folder), "--method", f"DanceAnyWay={root / 'ours'}", "--method",
                 f"Baseline={root / 'other'}", "--gt", str(root / "gt"), "--music", str(music), "--songs", "2",
                 "--seconds", "2", "--min-watch", "0.5"]) == 0
    return folder


def test_create_writes_blinded_media_and_a_manifest(study):
    manifest = load_manifest(study)
    assert manifest["methods"] == ["DanceAnyWay", "Baseline", "Ground Truth"] and len(manifest["songs"]) == 2
    media = sorted(p.name for p in (study / "media").iterdir())
    assert len(media) == 6 and all(len(Path(m).stem) == 16 for m in media)
    for page in (study / "media").iterdir():
        text = page.read_text()
        assert "DanceAnyWay" not in text and "Baseline" not in text and "Ground Truth" not in text


def test_the_watch_minimum_fits_the_shortest_dance(study):
    manifest = load_manifest(study)
    assert manifest["min_watch"] == pytest.approx(0.5)  # --min-watch 0.5, dances of 2 s
    from danceanyway.study.manifest import create_study

    short = create_study(study.parent / "S_short", methods={"A": study.parent / "ours"}, music=study.parent / "music",
                         songs=1, seconds=20.0)
    assert short["min_watch"] == pytest.approx(0.9 * 3.0)  # the dances last 3 s, not 20


def test_create_refuses_missing_dances_and_an_existing_study(study, tmp_path, capsys):
    empty = tmp_path / "empty_method"
    empty.mkdir()
    (empty / "song0.npz").write_bytes((study.parent / "ours" / "song0.npz").read_bytes())
    rc = main(["study", "create", str(tmp_path / "T"), "--method", f"A={empty}", "--method",
               f"B={study.parent / 'other'}", "--music", str(study.parent / "music"), "--songs", "2"])
    err = capsys.readouterr().err.strip()
    assert rc == 1 and err.startswith("danceanyway study: error: method A: no dance for song(s) song1")
    assert main(["study", "create", str(study), "--method", f"A={study.parent / 'ours'}", "--music",
                 str(study.parent / "music"), "--songs", "1"]) == 1
    assert "already holds a study" in capsys.readouterr().err


@pytest.mark.parametrize("option, value, message", [
    ("--seconds", "-5", r"--seconds -5.0: expected a number of seconds from 1 to 600"),
    ("--seconds", "nan", r"--seconds nan: expected a number of seconds from 1 to 600"),
    ("--seconds", "1e9", r"--seconds 1000000000.0: expected a number of seconds from 1 to 600"),
    ("--min-watch", "-1", r"--min-watch -1.0: expected a number of seconds from 0 to 20"),
    ("--min-watch", "25", r"--min-watch 25.0: expected a number of seconds from 0 to 20"),
    ("--songs", "0", r"--songs 0: expected a positive number of songs"),
])
def test_create_refuses_absurd_options_in_one_line(study, tmp_path, capsys, option, value, message):
    rc = main(["study", "create", str(tmp_path / "T"), "--method", f"A={study.parent / 'ours'}", "--music",
               str(study.parent / "music"), option, value])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1 and len(err) == 1 and re.search(message, err[0]), err
    assert not (tmp_path / "T").exists()


@pytest.mark.parametrize("args, message", [
    (["--port", "70000"], "--port 70000: expected a port from 1 to 65535"),
    (["--port", "0"], "--port 0: expected a port from 1 to 65535"),
    (["--token", "a"], "--token: 1 characters; a token guards the answers, give at least 16 "
                       "(or none: a random one is made)"),
])
def test_serve_refuses_a_bad_port_or_a_weak_token_in_one_line(study, capsys, args, message):
    assert main(["study", "serve", str(study), *args]) == 1
    assert capsys.readouterr().err.strip() == f"danceanyway study: error: {message}"


def test_serve_refuses_a_port_in_use_in_one_line(study, capsys):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen(1)
        port = taken.getsockname()[1]
        assert main(["study", "serve", str(study), "--port", str(port)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"danceanyway study: error: --port {port}: cannot listen on 127.0.0.1:{port}")


# ----------------------------------------------------------------------------- a live server

def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _end(proc: subprocess.Popen, *, timeout: float) -> tuple:
    """Ask a server to stop (SIGTERM) and collect its output; one that does not stop within
    ``timeout`` is killed, so no test leaves a server behind."""
    proc.terminate()
    try:
        return proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.communicate(timeout=10)


class Server:
    def __init__(self, folder: Path) -> None:
        self.folder, self.port = folder, _free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.proc: subprocess.Popen | None = None

    def start(self) -> "Server":
        env = {**os.environ, "PYTHONPATH": str(REPO)}
        self.proc = subprocess.Popen([sys.executable, "-m", "danceanyway", "study", "serve", str(self.folder),
                                      "--port", str(self.port), "--token", TOKEN],
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                with socket.create_connection(("127.0.0.1", self.port), timeout=0.5):
                    return self
            except OSError:
                time.sleep(0.2)
        self.proc.kill()  # never leave a server behind a failed test
        _, err = self.proc.communicate(timeout=10)
        raise AssertionError(f"the server did not start in 60 s: {err.decode()}")

    def kill(self) -> None:
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(timeout=10)

    def stop(self) -> None:
        if self.proc and self.proc.poll() is None:
            _end(self.proc, timeout=10)

    def call(self, path: str, body: object | None = None, raw: bytes | None = None) -> tuple[int, object]:
        data = raw if raw is not None else (None if body is None else json.dumps(body).encode())
        req = urllib.request.Request(self.url + path, data=data, headers={"Content-Type": "application/json"})
        try:
            with urllib.request.urlopen(req, timeout=30) as r:
                payload = r.read()
                return r.status, json.loads(payload) if r.headers.get_content_type() == "application/json" else payload
        except urllib.error.HTTPError as e:
            payload = e.read()
            try:
                return e.code, json.loads(payload or b"{}")
            except ValueError:  # the framework's own plain-text 404 for a path no route has
                return e.code, payload


@pytest.fixture()
def server(study, tmp_path):
    folder = tmp_path / "S"
    import shutil

    shutil.copytree(study, folder)
    s = Server(folder).start()
    yield s
    s.stop()


def _items(state: dict) -> list[str]:
    return [item for page in state["pages"] for item in page["items"]]


def _complete(server: Server, *, quality: int = 4) -> str:
    status, state = server.call("/api/join", {"consent": True})
    assert status == 200
    pid = state["participant"]
    answer = Store(server.folder / DB_NAME).participant(pid)["attention_answer"]  # the server's, not the page's
    assert server.call("/api/attention", {"participant": pid, "value": answer})[0] == 200
    for item in _items(state):
        assert server.call("/api/answer", {"participant": pid, "item": item, "quality": quality, "sync": 3,
                                           "watched": 2.0})[0] == 200
    return pid


def test_bad_input_is_refused_and_nothing_is_stored(server):
    status, state = server.call("/api/join", {"consent": True})
    pid, item = state["participant"], _items(state)[0]
    assert "method" not in json.dumps(state) and "Baseline" not in json.dumps(state)
    good = {"participant": pid, "item": item, "quality": 3, "sync": 3, "watched": 1.0}
    for change, code in (({"quality": 0}, 422), ({"quality": 6}, 422), ({"sync": "3"}, 422), ({"quality": 3.5}, 422),
                         ({"quality": True}, 422), ({"watched": -1}, 422), ({"item": "0" * 16}, 404),
                         ({"participant": "nobody-at-all-here"}, 404), ({"item": "../manifest"}, 404)):
        assert server.call("/api/answer", {**good, **change})[0] == code, change
    assert server.call("/api/answer", raw=b"{not json")[0] == 400
    assert server.call("/api/answer", {"participant": pid})[0] == 422
    assert server.call("/api/join", {"consent": False})[0] == 422
    assert server.call("/api/demographics", {"participant": pid, "gender": "robot"})[0] == 422
    assert server.call("/api/demographics", {"participant": pid, "gender": "male"})[0] == 200
    assert server.call("/api/demographics", {"participant": pid, "gender": "female"})[0] == 409  # no replay
    assert Store(server.folder / DB_NAME).answers() == []
    assert server.call("/api/answer", good)[0] == 200
    assert server.call("/api/answer", good)[0] == 409  # a replay
    assert len(Store(server.folder / DB_NAME).answers()) == 1
    for path in ("/media/../manifest.json", "/media/%2e%2e%2fmanifest.json", "/media/manifest.json",
                 "/media/" + "0" * 16 + ".html", "/static/../manifest.json"):
        assert server.call(path)[0] == 404, path
    assert server.call(f"/media/{item}.html")[0] == 200
    with urllib.request.urlopen(f"{server.url}/media/{item}.html") as r:  # nothing dates the pages
        assert "last-modified" not in {k.lower() for k in r.headers} and "etag" not in {k.lower() for k in r.headers}
    assert server.call("/api/results")[0] == 403 and server.call("/admin?token=wrong")[0] == 403
    assert server.call(f"/api/results?token={TOKEN}")[0] == 200


def _post(server: "Server", path: str, data: bytes, content_type: str) -> tuple[int, dict]:
    req = urllib.request.Request(server.url + path, data=data, headers={"Content-Type": content_type})
    try:
        with urllib.request.urlopen(req, timeout=30) as r:
            return r.status, dict(r.headers)
    except urllib.error.HTTPError as e:
        return e.code, dict(e.headers)


def test_the_server_as_a_public_service(server):
    """Issue 20: a body cap (413), JSON only (415: a cross-site form cannot join), deep JSON is
    a 400, security headers on every answer, and none of the refused requests stores anything."""
    from danceanyway.study.app import MAX_BODY_BYTES, SECURITY_HEADERS

    join = json.dumps({"consent": True}).encode()
    body = b'{"consent": true, "pad": "' + b"x" * MAX_BODY_BYTES + b'"}'
    assert _post(server, "/api/join", body, "application/json")[0] == 413
    for declared in (4 * MAX_BODY_BYTES, 400 << 20):  # answered from the header, the body unsent
        with socket.create_connection(("127.0.0.1", server.port), timeout=30) as sock:
            sock.sendall(f"POST /api/join HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
                         f"Content-Length: {declared}\r\n\r\n{{".encode())
            assert sock.recv(64).split(b" ")[1] == b"413", declared
    for kind in ("text/plain", "application/x-www-form-urlencoded", "multipart/form-data; boundary=x", ""):
        assert _post(server, "/api/join", join, kind)[0] == 415, kind
    for depth in (1000, 100_000):
        deep = b'{"consent": ' + b"[" * depth + b"]" * depth + b"}"
        assert _post(server, "/api/join", deep[:MAX_BODY_BYTES], "application/json")[0] == 400, depth
    assert list(Store(server.folder / DB_NAME).participants()) == []
    status, headers = _post(server, "/api/join", join, "application/json; charset=utf-8")
    assert status == 200
    for path in ("/", "/static/study.js", "/api/results", "/media/" + "0" * 16 + ".html", "/admin?token=" + TOKEN,
                 # issue 33: the framework's own 404 and 405 pages carried none of the headers
                 "/nope", "/api/join", "/media/../manifest.json", "/static/../../README.md"):
        try:
            with urllib.request.urlopen(server.url + path, timeout=30) as r:
                got = r.headers
        except urllib.error.HTTPError as e:
            got = e.headers
        for name, value in SECURITY_HEADERS.items():
            assert got.get(name) == value, (path, name)


def _asgi_get(app, path: str, query: str = "", *, method: str = "GET", headers: list | None = None) -> tuple[int, bytes]:
    """One GET (or ``method``) through the app itself (no server, no HTTP client); the response's
    headers are appended to ``headers`` when given."""
    import asyncio

    sent: list[dict] = []

    async def receive():
        return {"type": "http.request", "body": b"", "more_body": False}

    async def send(message):
        sent.append(message)

    scope = {"type": "http", "method": method, "path": path, "raw_path": path.encode(), "query_string": query.encode(),
             "headers": [], "scheme": "http", "server": ("test", 80), "root_path": "", "http_version": "1.1"}
    try:
        asyncio.run(app(scope, receive, send))
    finally:  # an app that re-raises after its 500 page has still sent that page
        start = next(m for m in sent if m["type"] == "http.response.start")
        if headers is not None:
            headers.extend((k.decode(), v.decode()) for k, v in start["headers"])
    return start["status"], b"".join(m.get("body", b"") for m in sent if m["type"] == "http.response.body")


@pytest.mark.parametrize("name", ["<img src=x onerror=alert(1)>", "a&b\"<script>x</script>"])
def test_the_admin_page_escapes_the_study_path(study, tmp_path, name):
    import html
    import shutil

    from danceanyway.study.app import build_app

    folder = tmp_path / name
    shutil.copytree(study, folder)
    status, page = _asgi_get(build_app(folder, token=TOKEN), "/admin", f"token={TOKEN}")
    assert status == 200 and name not in page.decode() and html.escape(str(folder)) in page.decode()


@pytest.mark.parametrize("method, path, status", [
    ("GET", "/nope", 404), ("GET", "/api/join", 405), ("GET", "/media/../manifest.json", 404),
    ("GET", "/static/../../README.md", 404), ("DELETE", "/", 405), ("GET", "/media/x/y.html", 404),
    ("GET", "/", 500)])  # issue 33's four, then other methods and paths, and a handler that crashes
def test_the_frameworks_own_error_pages_carry_the_security_headers(study, monkeypatch, method, path, status):
    """Every response carries the headers, the router's 404 and 405 and the error middleware's
    500 included (issue 33: Starlette's own pages carried none); 404 and 405 are JSON, as every
    other answer the page reads."""
    from danceanyway.study import app as app_module

    if status == 500:
        async def crash(self, request):
            raise RuntimeError("a bug")

        monkeypatch.setattr(app_module._Study, "index", crash)
    headers: list = []
    app = app_module.build_app(study, token=TOKEN)
    if status == 500:
        with pytest.raises(RuntimeError, match="a bug"):  # re-raised for the server's log, after the page
            _asgi_get(app, path, method=method, headers=headers)
    else:
        got, body = _asgi_get(app, path, method=method, headers=headers)
        assert got == status and "error" in json.loads(body)
    for name, value in app_module.SECURITY_HEADERS.items():
        assert [v for k, v in headers if k.lower() == name.lower()] == [value], name  # once, not twice
    assert status != 405 or dict((k.lower(), v) for k, v in headers).get("allow")


def _prompted_value(state: dict) -> int:
    """The value a person reading the attention item's sentence picks."""
    return int(re.fullmatch(r"Attention check: please select ([1-5]) here", state["attention"]["prompt"])[1])


def _keys(data: object) -> set[str]:
    if isinstance(data, dict):
        return set(data) | {k for v in data.values() for k in _keys(v)}
    return {k for v in data for k in _keys(v)} if isinstance(data, list) else set()


def test_the_participant_never_receives_an_answer_key(server):
    """Issue 33: ``/api/state`` sent the attention item's correct answer as a field of its own.
    The page gets the sentence a person reads; whether an answer passed is decided by the server
    (in the results), and a right and a wrong answer get the same reply."""
    replies = []
    for right in (True, False):
        status, joined = server.call("/api/join", {"consent": True})
        pid = joined["participant"]
        status, state = server.call(f"/api/state/{pid}")
        assert status == 200 and joined == state
        assert "answer" not in state["attention"]  # the old failing example
        assert not _keys(state) & {"answer", "attention_answer", "attention_given", "correct", "passed", "method"}
        stored = Store(server.folder / DB_NAME).participant(pid)["attention_answer"]
        assert _prompted_value(state) == stored  # a person reading it can still pass
        value = stored if right else stored % 5 + 1
        replies.append(server.call("/api/attention", {"participant": pid, "value": value}))
        assert not _keys(server.call(f"/api/state/{pid}")[1]) & {"answer", "attention_given", "passed"}
        assert server.call("/api/attention", {"participant": pid, "value": value})[0] == 409
    assert replies[0] == replies[1] == (200, {"ok": True})


@pytest.mark.parametrize("signum, code, line", [(signal.SIGTERM, 143, "terminated"), (signal.SIGINT, 130, "interrupted")])
def test_a_signal_stops_the_server_with_its_status_and_one_line(server, signum, code, line):
    """uvicorn shuts down gracefully on a signal and returns; the command still ends as every
    other does: 143 / 130 and one line (issue 20)."""
    assert server.call("/api/join", {"consent": True})[0] == 200
    server.proc.send_signal(signum)
    assert server.proc.wait(timeout=30) == code
    assert server.proc.stderr.read().decode().strip().splitlines()[-1] == f"danceanyway study: {line}"


def test_twenty_participants_at_once_store_every_answer_once(server):
    pids, errors = [], []

    def participant():
        try:
            pids.append(_complete(server))
        except Exception as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=participant) for _ in range(20)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    assert errors == [] and len(pids) == 20
    rows = Store(server.folder / DB_NAME).answers()
    assert len(rows) == 20 * 6 and len({(r[0], r[1]) for r in rows}) == 20 * 6


def test_a_killed_server_loses_no_answer_and_participants_resume(server):
    status, state = server.call("/api/join", {"consent": True})
    pid, items = state["participant"], _items(state)
    for item in items[:3]:
        assert server.call("/api/answer", {"participant": pid, "item": item, "quality": 5, "sync": 5,
                                           "watched": 2.0})[0] == 200
    server.kill()
    server.start()
    status, resumed = server.call(f"/api/state/{pid}")
    assert status == 200 and sorted(resumed["answered"]) == sorted(items[:3]) and resumed["pages"] == state["pages"]
    for item in items[3:]:
        assert server.call("/api/answer", {"participant": pid, "item": item, "quality": 2, "sync": 2,
                                           "watched": 2.0})[0] == 200
    assert len(Store(server.folder / DB_NAME).answers()) == 6


# ----------------------------------------------------------------------------- results

def test_results_match_hand_computed_numbers(study, tmp_path):
    import shutil

    folder = tmp_path / "R"
    shutil.copytree(study, folder)
    manifest = load_manifest(folder)
    store = Store(folder / DB_NAME)
    by_method = {m: [it["id"] for s in manifest["songs"] for it in s["items"] if it["method"] == m]
                 for m in manifest["methods"]}
    # six participants; each rates the same way on both songs: ours q=5/4, baseline q=3/2, GT q=5
    plan = [{"items": [it["id"] for it in s["items"]]} for s in manifest["songs"]]
    ratings = {"DanceAnyWay": [5, 4, 5, 4, 5, 4], "Baseline": [3, 2, 3, 2, 3, 1], "Ground Truth": [5, 5, 5, 5, 5, 5]}
    for p in range(6):
        pid = f"participant-{p:02d}-xxxxxxxx"
        store.add_participant(pid, plan=plan, attention_page=0, attention_answer=3)
        store.set_attention(pid, 3)
        store.set_demographics(pid, gender="female" if p < 2 else "male", age="18-24")
        for method, items in by_method.items():
            for item in items:
                store.add_answer(pid, item, quality=ratings[method][p], sync=3, watched=2.0)
    failed = "participant-99-attention"
    store.add_participant(failed, plan=plan, attention_page=0, attention_answer=3)
    store.set_attention(failed, 1)
    for items in by_method.values():
        for item in items:
            store.add_answer(failed, item, quality=1, sync=1, watched=2.0)
    summary = write_results(folder)
    table = summary["table"]
    assert table["DanceAnyWay"]["quality"]["mean"] == pytest.approx(4.5)
    assert table["DanceAnyWay"]["quality"]["sd"] == pytest.approx(np.std([5, 4] * 6, ddof=1))
    assert table["Baseline"]["quality"]["mean"] == pytest.approx(14 / 6)
    assert table["Baseline"]["quality"]["share_3_or_more"] == pytest.approx(0.5)
    assert table["Ground Truth"]["quality"]["counts"] == [0, 0, 0, 0, 12]
    assert summary["excluded"] == [{"participant": failed, "reason": "failed the attention check"}]
    assert summary["demographics"] == {"gender": {"female": 2, "male": 4}, "age": {"18-24": 6}}
    tests = {(t["a"], t["b"]): t for t in summary["tests"]["quality"]}
    # ours - baseline: 12 pairs, all positive -> exact two-sided p = 2 / 2**12
    assert tests[("DanceAnyWay", "Baseline")]["p"] == pytest.approx(2 / 2**12)
    assert tests[("DanceAnyWay", "Baseline")]["p_holm"] == pytest.approx(3 * 2 / 2**12)
    assert tests[("DanceAnyWay", "Baseline")]["pairs"] == 12
    assert all(t["p"] == 1.0 for t in summary["tests"]["sync"])  # every sync rating equal
    csv = (folder / "results" / "answers.csv").read_text().splitlines()
    assert csv[0] == "participant,song,method,item,quality,sync,watched_s,excluded" and len(csv) == 1 + 7 * 6
    assert (folder / "results" / "distributions.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "| DanceAnyWay | 4.50 ±" in (folder / "results" / "results.md").read_text()


def test_holm_by_hand():
    assert holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert holm([0.5, 0.2]) == pytest.approx([0.5, 0.4])


# ----------------------------------------------------------------------------- a participant

def _to_the_first_dance(driver, url: str, *, gender: str | None) -> None:
    """Consent, the demographics (``gender``, or skipped), the guidelines: the first dance."""
    driver.get(url + "/")
    _until(driver, "return !!document.getElementById('consent')", 30)
    driver.find_element("id", "consent").click()
    driver.find_element("id", "start").click()
    _until(driver, "return !!document.getElementById('gender')", 30)
    if gender is not None:
        driver.execute_script(f"document.getElementById('gender').value = '{gender}'")
    driver.find_element("id", "go").click()
    _until(driver, "return document.querySelector('table.guide') !== null", 30)
    driver.find_element("id", "go").click()


def test_a_participant_completes_the_study_in_a_real_browser(server):
    driver = headless_chromium()
    try:
        wait = lambda js, t=30: _until(driver, js, t)  # noqa: E731
        _to_the_first_dance(driver, server.url, gender="female")
        for n in range(6):
            wait("const f = document.getElementById('viewer'); return !!(f && f.contentWindow.danceViewer)")
            if n == 2:  # a reload in the middle: the page resumes where it was
                driver.refresh()
                wait("const f = document.getElementById('viewer'); return !!(f && f.contentWindow.danceViewer)")
            driver.execute_script("document.getElementById('viewer').contentWindow.danceViewer.play()")
            wait("return Number(document.getElementById('watched').textContent) >= 0.6", 20)
            answer = driver.execute_script("""
                const m = document.querySelector('#attention legend');
                return m ? Number(m.textContent.match(/select (\\d)/)[1]) : null""")
            for name, value in (("quality", 4), ("sync", 3), ("attention", answer)):
                if value is not None:
                    driver.find_element("css selector", f"input[name={name}][value='{value}']").click()
            driver.find_element("id", "go").click()
            wait(f"return document.getElementById('count').textContent.startsWith('{n + 1} /')"
                 if n < 5 else "return document.body.dataset.finished === '1'")
    finally:
        driver.quit()
    summary = write_results(server.folder)
    assert summary["participants"] == 1 and summary["included"] == 1, summary["excluded"]
    assert summary["table"]["DanceAnyWay"]["quality"]["mean"] == 4.0
    assert summary["demographics"]["gender"] == {"female": 1}


def test_watch_time_is_wall_time_at_any_playback_speed(server):
    """At 2x a dance of 2 s plays in about 1 s: that is 1 s watched, not 2 (issue 20)."""
    driver = headless_chromium()
    try:
        wait = lambda js, t=30: _until(driver, js, t)  # noqa: E731
        _to_the_first_dance(driver, server.url, gender=None)
        wait("const f = document.getElementById('viewer'); return !!(f && f.contentWindow.danceViewer)")
        viewer = "document.getElementById('viewer').contentWindow.danceViewer"
        driver.execute_script(f"{viewer}.setRate(2); {viewer}.play()")
        wait(f"return {viewer}.time() > 0.2", 20)
        wait(f"return !{viewer}.playing()", 20)  # the dance has ended
        time.sleep(0.5)
        watched = float(driver.execute_script("return document.getElementById('watched').textContent"))
        duration = float(driver.execute_script(f"return {viewer}.duration"))
    finally:
        driver.quit()
    assert 0.2 * duration < watched < 0.75 * duration, (watched, duration)


def _until(driver, js: str, seconds: float) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if driver.execute_script(js):
            return
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for: {js}; console: {driver.get_log('browser')}")


def test_serve_binds_to_this_machine_and_warns_for_any_other_host(study):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    port = _free_port()
    proc = subprocess.Popen([sys.executable, "-m", "danceanyway", "study", "serve", str(study), "--host", "0.0.0.0",
                             "--port", str(port)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    import threading

    stall = threading.Timer(60, proc.kill)  # a server that never prints is killed, not left running
    stall.start()
    try:
        first = proc.stdout.readline()
    finally:
        stall.cancel()
        _, err = _end(proc, timeout=20)
    assert "warning: listening on 0.0.0.0" in err
    assert "token=" in first or "participants open" in first
    import argparse

    from danceanyway.commands.study import add_arguments

    parser = argparse.ArgumentParser()
    add_arguments(parser)
    assert parser.parse_args(["serve", "S"]).host == "127.0.0.1"


def test_answers_csv_cells_never_run_as_formulas(study, tmp_path):
    """A participant id (random ids begin with '-' in 1 % of rows) or a method name that begins
    like a formula is kept as text; a '|' in a method name does not break results.md."""
    import csv as csv_mod
    import shutil

    leads = ["=", "+", "-", "@", "\t"]
    folder = tmp_path / "F"
    shutil.copytree(study, folder)
    manifest_path = folder / "manifest.json"
    manifest = json.loads(manifest_path.read_text())
    renamed = {m: f"{leads[k % len(leads)]}SUM(A1)|{m}" for k, m in enumerate(manifest["methods"])}
    manifest["methods"] = [renamed[m] for m in manifest["methods"]]
    for song in manifest["songs"]:
        for item in song["items"]:
            item["method"] = renamed[item["method"]]
    manifest_path.write_text(json.dumps(manifest))
    manifest = load_manifest(folder)
    store = Store(folder / DB_NAME)
    plan = [{"items": [it["id"] for it in s["items"]]} for s in manifest["songs"]]
    pids = [f"{lead}cmd-{k}xxxxxxxxxxxxxxx" for k, lead in enumerate(leads)]
    for pid in pids:
        store.add_participant(pid, plan=plan, attention_page=0, attention_answer=3)
        store.set_attention(pid, 3)
        for page in plan:
            for item in page["items"]:
                store.add_answer(pid, item, quality=4, sync=4, watched=2.0)
    write_results(folder)
    rows = list(csv_mod.reader((folder / "results" / "answers.csv").read_text().splitlines()))[1:]
    assert len(rows) == len(pids) * sum(len(p["items"]) for p in plan)
    assert all(not cell[:1] in leads for row in rows for cell in row)
    assert {row[0] for row in rows} == {"'" + pid for pid in pids}
    assert {row[2] for row in rows} == {"'" + m for m in renamed.values()}
    table = [line for line in (folder / "results" / "results.md").read_text().splitlines()
             if "SUM(A1)" in line and line.startswith("| ") and "±" in line]
    assert len(table) == len(renamed) and all(line.count("|") - line.count("\\|") == 7 for line in table)


def _study_with_methods_named(study: Path, folder: Path, names: list[str]) -> list[dict]:
    """A copy of ``study`` whose methods are ``names``, every dance rated by two participants;
    the plan of pages."""
    import shutil

    shutil.copytree(study, folder)
    manifest = json.loads((folder / "manifest.json").read_text())
    renamed = dict(zip(manifest["methods"], names))
    manifest["methods"] = names
    for song in manifest["songs"]:
        for item in song["items"]:
            item["method"] = renamed[item["method"]]
    (folder / "manifest.json").write_text(json.dumps(manifest))
    store = Store(folder / DB_NAME)
    plan = [{"items": [it["id"] for it in s["items"]]} for s in load_manifest(folder)["songs"]]
    for k in range(2):
        pid = f"reader-{k}-xxxxxxxxxxxxxxx"
        store.add_participant(pid, plan=plan, attention_page=0, attention_answer=3)
        store.set_attention(pid, 3)
        for page in plan:
            for item in page["items"]:
                store.add_answer(pid, item, quality=4, sync=2 + k, watched=2.0)
    return plan


@pytest.mark.parametrize("names", [
    ["<script>alert(1)</script>", "a|b", "Ground Truth"],  # issue 33: the <script> was kept raw
    ["*bold* [x](javascript:alert(1))", "# heading", "1. listed"],
    ["`code` $x^2$ \\ ~~gone~~", "line\nbreak\rhere", "<img src=x onerror=alert(1)>&amp;"],
    ["=HYPERLINK(\"http://x\")", "@SUM(A1)", "\n-2+3"]])
def test_every_report_escapes_the_names_it_echoes(study, tmp_path, names):
    """results.md: no raw HTML (a renderer passes it through), no Markdown a name starts (a cell
    ended by ``|``, emphasis, a link, a heading, a list), one line per row; answers.csv: each
    name read back as itself, with a ``'`` where it would start a formula; the figure is drawn
    (a ``$`` in a name is text to matplotlib, not mathtext)."""
    import csv as csv_mod
    import html

    folder = tmp_path / "E"
    _study_with_methods_named(study, folder, names)
    summary = write_results(folder)
    assert list(summary["table"]) == names  # the JSON keeps the names as they are
    md = (folder / "results" / "results.md").read_text()
    assert "<" not in md and ">" not in md
    shown = [re.sub(r"[\x00-\x1f]", " ", n).strip() for n in names]
    table = [re.split(r"(?<!\\)\|", line)[1:-1] for line in md.splitlines() if line.startswith("| ")]
    cells = [row[0].strip() for row in table if len(row) == 6 and "±" in row[1] and "sd" not in row[1]]  # methods
    cells += [c.strip() for row in table if len(row) == 6 and row[2].strip().isdigit() for c in row[:2]]  # tests
    assert all(len(row) == 6 for row in table) and len(cells) == len(names) * (1 + 2 * 2)
    for cell in cells:
        assert not re.search(r"(?<!\\)[*_`\[\]~$]|^([#+=-]|\d+[.)])", cell), cell  # no markup a name starts
        assert html.unescape(re.sub(r"\\([!-/:-@\[-`{-~])", r"\1", cell)) in shown, cell  # reads as the name
    with open(folder / "results" / "answers.csv", newline="") as f:  # a quoted cell keeps its \r
        csv = list(csv_mod.reader(f))[1:]
    formula = ("=", "+", "-", "@", "\t", "\r", "\n")
    assert {row[2] for row in csv} == {("'" + n if n[:1] in formula else n) for n in names}
    assert all(cell[:1] not in formula for row in csv for cell in row)
    assert (folder / "results" / "distributions.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("where", ["under a file", "a folder in its place"])
def test_an_answers_database_that_cannot_be_opened_is_one_line_naming_it(tmp_path, where):
    """(A read-only folder, for a user who is not root; a path under a file or a folder in the
    database's place fails the same way for everyone.)"""
    from danceanyway.errors import DatasetError

    if where == "under a file":
        (tmp_path / "file").write_text("x")
        path = tmp_path / "file" / DB_NAME
    else:
        path = tmp_path / DB_NAME
        path.mkdir()
    with pytest.raises(DatasetError, match=rf"{DB_NAME}: cannot open the study's answers database .*must be writable"):
        Store(path)


def test_answers_only_in_order_and_never_after_finishing(server):
    status, state = server.call("/api/join", {"consent": True})
    pid, items = state["participant"], _items(state)
    answer = {"participant": pid, "quality": 3, "sync": 3, "watched": 1.0}
    assert server.call("/api/answer", {**answer, "item": items[1]})[0] == 409  # the second before the first
    assert server.call("/api/answer", {**answer, "item": items[0]})[0] == 200
    assert server.call("/api/answer", {**answer, "item": items[1]})[0] == 200
    assert server.call("/api/finish", {"participant": pid})[0] == 200
    status, body = server.call("/api/answer", {**answer, "item": items[2]})
    assert status == 409 and "finished" in body["error"]
    assert len([a for a in Store(server.folder / DB_NAME).answers() if a[0] == pid]) == 2


def test_two_servers_on_one_folder_store_each_answer_once(study, tmp_path):
    """The check and the write are one statement: two stores (two servers) racing for the same
    participant's attention answer and demographics store exactly one of each."""
    import shutil
    from concurrent.futures import ThreadPoolExecutor

    from danceanyway.study.app import GENDERS
    from danceanyway.study.store import Duplicate

    folder = tmp_path / "S2"
    shutil.copytree(study, folder)
    stores = [Store(folder / DB_NAME), Store(folder / DB_NAME)]
    plan = [{"items": [it["id"] for it in s["items"]]} for s in load_manifest(folder)["songs"]]
    for k in range(10):
        pid = f"race-{k:02d}-xxxxxxxxxxxxxxx"
        stores[0].add_participant(pid, plan=plan, attention_page=0, attention_answer=3)

        def attempt(i: int) -> tuple[int, int]:
            won = []
            for write in (lambda: stores[i % 2].set_attention(pid, 1 + i % 5),
                          lambda: stores[i % 2].set_demographics(pid, gender=GENDERS[i % 2], age=None)):
                try:
                    write()
                    won.append(1)
                except Duplicate:
                    won.append(0)
            return won[0], won[1]

        with ThreadPoolExecutor(4) as pool:
            results = list(pool.map(attempt, range(4)))
        assert sum(r[0] for r in results) == 1 and sum(r[1] for r in results) == 1, results
        record = stores[1].participant(pid)
        assert record["attention_given"] is not None and record["gender"] in GENDERS


def test_results_for_answers_the_manifest_no_longer_lists_are_one_line(study, tmp_path, capsys):
    import shutil

    folder = tmp_path / "M"
    shutil.copytree(study, folder)
    manifest = load_manifest(folder)
    store = Store(folder / DB_NAME)
    plan = [{"items": [it["id"] for it in s["items"]]} for s in manifest["songs"]]
    store.add_participant("someone-xxxxxxxxxxxxxxxx", plan=plan, attention_page=0, attention_answer=3)
    store.add_answer("someone-xxxxxxxxxxxxxxxx", plan[0]["items"][0], quality=3, sync=3, watched=2.0)
    edited = json.loads((folder / "manifest.json").read_text())
    edited["songs"] = edited["songs"][1:]  # the answered song left the manifest
    (folder / "manifest.json").write_text(json.dumps(edited))
    assert main(["study", "results", str(folder)]) == 1
    err = capsys.readouterr().err.strip()
    assert err == (f"danceanyway study: error: {folder / DB_NAME}: 1 rated item(s) are not in the study's manifest "
                   f"(first: {plan[0]['items'][0]}); restore the manifest the answers were given for")


def test_a_failed_create_leaves_no_media_and_a_rerun_starts_clean(study, tmp_path, capsys):
    import shutil

    broken = tmp_path / "broken_method"
    shutil.copytree(study.parent / "other", broken)
    (broken / "song1.npz").write_bytes(b"not an npz")
    args = ["study", "create", str(tmp_path / "T"), "--method", f"A={study.parent / 'ours'}", "--method",
            f"B={broken}", "--music", str(study.parent / "music"), "--songs", "3", "--seconds", "2"]
    assert main(args) == 1
    assert "song1.npz" in capsys.readouterr().err
    media = tmp_path / "T" / "media"
    assert not media.exists() or list(media.iterdir()) == []
    shutil.copy(study.parent / "other" / "song1.npz", broken / "song1.npz")
    assert main(args) == 0
    assert len(list(media.iterdir())) == 3 * 2  # 3 songs x 2 methods, nothing left from the failed run


def test_a_missing_media_file_is_a_json_answer_not_a_plain_500(study, tmp_path, capsys):
    """The page reads every answer as JSON: a file gone from the study (or a full disk) is a
    503 with a JSON error and one line in the server's log, not a plain-text 500 (issue 20)."""
    import shutil

    from danceanyway.study.app import build_app

    folder = tmp_path / "G"
    shutil.copytree(study, folder)
    item = load_manifest(folder)["songs"][0]["items"][0]["id"]
    (folder / "media" / f"{item}.html").unlink()
    status, body = _asgi_get(build_app(folder, token=TOKEN), f"/media/{item}.html")
    assert status == 503 and "error" in json.loads(body)
    assert capsys.readouterr().err.strip().startswith(f"danceanyway study serve: error: /media/{item}.html: ")
