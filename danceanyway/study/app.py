"""``study serve``: the study's web app (Starlette; run by uvicorn).

Routes (JSON in and out under ``/api``):

- ``GET /``: the participant's single page (``static/study.html``): welcome and consent,
  optional demographics, the guidelines, then each song's dances in the viewer, two Likert
  questions each, a progress bar;
- ``POST /api/join``: a new participant (after consent): an opaque id and their own order;
- ``GET /api/state/{id}``: where they are (the page resumes after a reload or a closed tab);
- ``POST /api/demographics``, ``/api/answer``, ``/api/attention``, ``/api/finish``;
- ``GET /media/{id}.html``: a dance's viewer page (ids only: nothing else under the study folder
  can be reached);
- ``GET /admin?token=``, ``GET /api/results?token=``: progress and the results, for the
  researcher only (the token is printed when the server starts).

Every input is checked: Likert values are the integers 1-5, items must be in the participant's
own order, a second answer to an item is refused (409), and nothing is stored for a refused
request. No answer, no answer key and no method name ever reaches a participant: the attention
item comes as the sentence the participant reads, and the server alone knows which value passes.

Every response carries :data:`SECURITY_HEADERS`, the framework's own 404, 405 and 500 pages
included: the headers are added where the response starts (:class:`_Headed`), outside every
route and middleware.
"""

from __future__ import annotations

import hmac
import html
import json
import re
import secrets
import sqlite3
import sys
from pathlib import Path
from typing import Any

import numpy as np
from starlette.applications import Starlette
from starlette.datastructures import MutableHeaders
from starlette.exceptions import HTTPException
from starlette.requests import Request
from starlette.responses import FileResponse, HTMLResponse, JSONResponse, Response
from starlette.routing import Route
from starlette.types import Message, Receive, Scope, Send

from .manifest import MEDIA, item_index, load_manifest
from .results import summarize
from .store import DB_NAME, Duplicate, Finished, Store

STATIC = Path(__file__).resolve().parent / "static"
GENDERS = ("female", "male", "non-binary", "prefer not to say")
AGES = ("18-24", "25-35", "over 35", "prefer not to say")  # the paper's bands
_MEDIA_NAME = re.compile(r"^[0-9a-f]{16}\.html$")
_ID = re.compile(r"^[A-Za-z0-9_-]{16,64}$")
#: The largest request body read (a participant's answer is about 200 bytes): 64 KiB. Larger
#: bodies are refused with 413 before they are read to the end.
MAX_BODY_BYTES = 64 << 10
#: Headers on every response, a web framework's production defaults: the pages may be framed by
#: the study itself only (its viewer iframe), scripts and media come from the page or the server.
SECURITY_HEADERS = {
    "Content-Security-Policy": (
        "default-src 'self'; script-src 'self' 'unsafe-inline' data: blob:; style-src 'self' 'unsafe-inline'; "
        "img-src 'self' data: blob:; media-src 'self' data: blob:; connect-src 'self'; "
        "frame-ancestors 'self'; object-src 'none'; base-uri 'none'; form-action 'none'"),
    "X-Frame-Options": "SAMEORIGIN",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
}


class _Refused(Exception):
    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status


def build_app(study: str | Path, *, token: str | None = None) -> Starlette:
    """The app of ``study``; ``token`` guards the results and admin routes (random if None)."""
    handlers = _Study(Path(study), token=token or secrets.token_urlsafe(18))
    get, post = ["GET"], ["POST"]
    table = [("/", handlers.index, get), ("/static/{name}", handlers.static, get),
             ("/media/{name}", handlers.media, get), ("/api/join", handlers.join, post),
             ("/api/state/{pid}", handlers.state, get), ("/api/demographics", handlers.demographics, post),
             ("/api/answer", handlers.answer, post), ("/api/attention", handlers.attention, post),
             ("/api/finish", handlers.finish, post), ("/api/results", handlers.results, get),
             ("/admin", handlers.admin, get)]
    app = _Headed(routes=[Route(path, _guarded(fn), methods=methods) for path, fn, methods in table],
                  exception_handlers={HTTPException: _framework_error})
    app.state.token = handlers.token
    return app


class _Headed(Starlette):
    """Starlette with :data:`SECURITY_HEADERS` on every response it sends: a route's, the
    router's 404 and 405, and the 500 of its outermost error middleware (issue 33: the
    framework's own pages carried none)."""

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await super().__call__(scope, receive, send)
            return

        async def headed(message: Message) -> None:
            if message["type"] == "http.response.start":
                MutableHeaders(scope=message).update(SECURITY_HEADERS)
            await send(message)

        await super().__call__(scope, receive, headed)


async def _framework_error(request: Request, exc: Exception) -> Response:
    """The router's 404 (no route: ``/nope``, ``/media/../manifest.json``) and 405 (``GET
    /api/join``) as JSON, as every other answer is: the page reads JSON."""
    assert isinstance(exc, HTTPException)
    return JSONResponse({"error": exc.detail.lower()}, status_code=exc.status_code, headers=exc.headers)


def _guarded(handler: Any) -> Any:
    """A refused request is its status and one JSON line; nothing was stored. Every response
    carries :data:`SECURITY_HEADERS`."""
    async def run(request: Request) -> Response:
        try:
            response = await handler(request)
        except _Refused as exc:
            response = JSONResponse({"error": str(exc)}, status_code=exc.status)
        except (OSError, sqlite3.Error) as exc:  # a missing media file, a full disk: the page reads JSON
            print(f"danceanyway study serve: error: {request.url.path}: {' '.join(str(exc).split())}",
                  file=sys.stderr, flush=True)
            response = JSONResponse({"error": "the server could not do this (its log says why); try again later"},
                                    status_code=503)
        response.headers.update(SECURITY_HEADERS)
        return response
    return run


async def _body(request: Request) -> bytes:
    """The request body, at most :data:`MAX_BODY_BYTES` (413 beyond, before reading it all)."""
    declared = request.headers.get("content-length", "")
    if declared.isdigit() and int(declared) > MAX_BODY_BYTES:
        raise _Refused(413, f"the body is over {MAX_BODY_BYTES} bytes")
    chunks, size = [], 0
    async for chunk in request.stream():
        size += len(chunk)
        if size > MAX_BODY_BYTES:
            raise _Refused(413, f"the body is over {MAX_BODY_BYTES} bytes")
        chunks.append(chunk)
    return b"".join(chunks)


async def _json_of(request: Request, *keys: str) -> dict[str, Any]:
    """The JSON object of a POST: ``application/json`` only (a cross-site form cannot send it),
    within the size cap, with ``keys``."""
    kind = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if kind != "application/json":
        raise _Refused(415, "expected Content-Type: application/json")
    body = await _body(request)
    try:
        data = json.loads(body)
    except (ValueError, RecursionError):  # RecursionError: JSON nested thousands deep
        raise _Refused(400, "the body is not JSON") from None
    if not isinstance(data, dict) or any(k not in data for k in keys):
        raise _Refused(422, f"expected a JSON object with {', '.join(keys)}")
    return data


def _likert(value: Any, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= 5:
        raise _Refused(422, f"{name} must be an integer from 1 to 5")
    return value


class _Study:
    """The route handlers of one study (its manifest, its answers, its token)."""

    def __init__(self, study: Path, *, token: str) -> None:
        self.study, self.token = study, token
        self.manifest = load_manifest(study)
        self.items = item_index(self.manifest)
        self.store = Store(study / DB_NAME)

    def known(self, pid: Any) -> dict[str, Any]:
        record = self.store.participant(pid) if isinstance(pid, str) and _ID.match(pid) else None
        if record is None:
            raise _Refused(404, "unknown participant")
        return record

    def authorised(self, request: Request) -> None:
        given = request.query_params.get("token", "")
        if not hmac.compare_digest(given.encode(), self.token.encode()):
            raise _Refused(403, "this page needs the token printed when the server started")

    async def index(self, request: Request) -> Response:
        return FileResponse(STATIC / "study.html", media_type="text/html")

    async def static(self, request: Request) -> Response:
        name = request.path_params["name"]
        if name not in ("study.js", "study.css"):
            return JSONResponse({"error": "not found"}, status_code=404)
        return FileResponse(STATIC / name, media_type="text/javascript" if name.endswith(".js") else "text/css")

    async def media(self, request: Request) -> Response:
        name = request.path_params["name"]
        if not _MEDIA_NAME.match(name) or name[:-5] not in self.items:
            return JSONResponse({"error": "not found"}, status_code=404)
        # the bytes only: a file's Last-Modified (creation order) must not hint at the method
        return Response((self.study / MEDIA / name).read_bytes(), media_type="text/html",
                        headers={"Cache-Control": "no-store"})

    async def join(self, request: Request) -> Response:
        if (await _json_of(request, "consent"))["consent"] is not True:
            raise _Refused(422, "consent is required to take part")
        pid = secrets.token_urlsafe(18)
        rng = np.random.default_rng(int.from_bytes(secrets.token_bytes(8), "little"))
        pages = [{"items": [it["id"] for it in rng.permutation(song["items"]).tolist()]}
                 for song in rng.permutation(self.manifest["songs"]).tolist()]
        self.store.add_participant(pid, plan=pages, attention_page=int(rng.integers(len(pages))),
                                   attention_answer=int(rng.integers(1, 6)))
        return JSONResponse(_state(self.known(pid), self.manifest))

    async def state(self, request: Request) -> Response:
        return JSONResponse(_state(self.known(request.path_params["pid"]), self.manifest))

    async def demographics(self, request: Request) -> Response:
        data = await _json_of(request, "participant")
        record = self.known(data["participant"])
        gender, age = data.get("gender") or None, data.get("age") or None
        if record["gender"] is not None or record["age"] is not None:
            raise _Refused(409, "already answered")
        if gender is None and age is None:
            raise _Refused(422, "give a gender or an age band (or skip the question)")
        if gender is not None and gender not in GENDERS or age is not None and age not in AGES:
            raise _Refused(422, f"gender must be one of {list(GENDERS)}, age one of {list(AGES)} (or empty)")
        try:
            self.store.set_demographics(record["id"], gender=gender, age=age)
        except Duplicate:  # a second server's request won the race
            raise _Refused(409, "already answered") from None
        return JSONResponse({"ok": True})

    async def answer(self, request: Request) -> Response:
        data = await _json_of(request, "participant", "item", "quality", "sync", "watched")
        record = self.known(data["participant"])
        item, watched = data["item"], data["watched"]
        if not isinstance(item, str) or all(item not in page["items"] for page in record["plan"]):
            raise _Refused(404, "unknown item")
        if isinstance(watched, bool) or not isinstance(watched, (int, float)) or not 0 <= watched < 1e6:
            raise _Refused(422, "watched must be a number of seconds")
        if item in record["answered"]:
            raise _Refused(409, "this dance was already rated")
        following = next((it for page in record["plan"] for it in page["items"] if it not in record["answered"]), None)
        if item != following:
            raise _Refused(409, "items must be answered in the participant's own order")
        try:
            self.store.add_answer(record["id"], item, quality=_likert(data["quality"], "quality"),
                                  sync=_likert(data["sync"], "sync"), watched=float(watched))
        except Duplicate:
            raise _Refused(409, "this dance was already rated") from None
        except Finished:
            raise _Refused(409, "this participant has finished the study") from None
        return JSONResponse({"ok": True})

    async def attention(self, request: Request) -> Response:
        data = await _json_of(request, "participant", "value")
        record = self.known(data["participant"])
        if record["attention_given"] is not None:
            raise _Refused(409, "already answered")
        try:
            self.store.set_attention(record["id"], _likert(data["value"], "value"))
        except Duplicate:  # a second server's request won the race
            raise _Refused(409, "already answered") from None
        return JSONResponse({"ok": True})

    async def finish(self, request: Request) -> Response:
        self.store.finish(self.known((await _json_of(request, "participant"))["participant"])["id"])
        return JSONResponse({"ok": True})

    async def results(self, request: Request) -> Response:
        self.authorised(request)
        return JSONResponse(summarize(self.manifest, self.store))

    async def admin(self, request: Request) -> Response:
        self.authorised(request)
        people = list(self.store.participants())
        done = sum(1 for p in people if p["finished"])
        return HTMLResponse(f"<!doctype html><meta charset=utf-8><title>Study admin</title>"
                            f"<h1>Study admin</h1><p>{len(people)} participants, {done} finished, "
                            f"{len(self.store.answers())} answers stored.</p>"
                            f"<p>Results: <code>danceanyway study results {html.escape(str(self.study))}</code>.</p>")


def attention_prompt(answer: int) -> str:
    """The attention item's instruction, as the participant reads it. An instructed item must
    tell a person what to pick; what the page gets is that sentence, not a key to grade by."""
    return f"Attention check: please select {answer} here"


def _state(record: dict[str, Any], manifest: dict[str, Any]) -> dict[str, Any]:
    """What a participant's page needs: their order, what they answered (never how), the bands.
    The attention item is its page and the sentence a person reads; no field holds the value
    that passes (issue 33: the correct answer was a field of its own). Whether it passed is
    decided by the server when the results are computed; ``/api/attention`` answers the same
    either way."""
    return {
        "participant": record["id"], "pages": record["plan"], "answered": record["answered"],
        "attention": {"page": record["attention_page"], "prompt": attention_prompt(record["attention_answer"]),
                      "done": record["attention_given"] is not None},
        "demographics_done": record["gender"] is not None or record["age"] is not None,
        "finished": record["finished"] is not None, "genders": list(GENDERS), "ages": list(AGES),
        "min_watch": manifest["min_watch"],
    }
