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
request. No answer and no method name ever reaches a participant.
"""

from __future__ import annotations

import hmac
import re
import secrets
from pathlib import Path
from typing import Any

import numpy as np
from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import FileResponse, HTMLResponse, JSONResponse, Response
from starlette.routing import Route

from .manifest import MEDIA, item_index, load_manifest
from .results import summarize
from .store import DB_NAME, Duplicate, Store

STATIC = Path(__file__).resolve().parent / "static"
GENDERS = ("female", "male", "non-binary", "prefer not to say")
AGES = ("18-24", "25-35", "over 35", "prefer not to say")  # the paper's bands
_MEDIA_NAME = re.compile(r"^[0-9a-f]{16}\.html$")
_ID = re.compile(r"^[A-Za-z0-9_-]{16,64}$")


class _Refused(Exception):
    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status


def build_app(study: str | Path, *, token: str | None = None) -> Starlette:
    """The app of ``study``; ``token`` guards the results and admin routes (random if None)."""
    study = Path(study)
    manifest = load_manifest(study)
    items = item_index(manifest)
    store = Store(study / DB_NAME)
    token = token or secrets.token_urlsafe(18)

    def body(request_json: Any, *keys: str) -> dict[str, Any]:
        if not isinstance(request_json, dict) or any(k not in request_json for k in keys):
            raise _Refused(422, f"expected a JSON object with {', '.join(keys)}")
        return request_json

    def known(pid: Any) -> dict[str, Any]:
        record = store.participant(pid) if isinstance(pid, str) and _ID.match(pid) else None
        if record is None:
            raise _Refused(404, "unknown participant")
        return record

    def likert(value: Any, name: str) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= 5:
            raise _Refused(422, f"{name} must be an integer from 1 to 5")
        return value

    async def json_of(request: Request) -> Any:
        try:
            return await request.json()
        except ValueError:
            raise _Refused(400, "the body is not JSON") from None

    async def index(request: Request) -> Response:
        return FileResponse(STATIC / "study.html", media_type="text/html")

    async def static(request: Request) -> Response:
        name = request.path_params["name"]
        if name not in ("study.js", "study.css"):
            return JSONResponse({"error": "not found"}, status_code=404)
        return FileResponse(STATIC / name, media_type="text/javascript" if name.endswith(".js") else "text/css")

    async def media(request: Request) -> Response:
        name = request.path_params["name"]
        if not _MEDIA_NAME.match(name) or name[:-5] not in items:
            return JSONResponse({"error": "not found"}, status_code=404)
        return FileResponse(study / MEDIA / name, media_type="text/html")

    async def join(request: Request) -> Response:
        data = body(await json_of(request), "consent")
        if data["consent"] is not True:
            raise _Refused(422, "consent is required to take part")
        pid = secrets.token_urlsafe(18)
        rng = np.random.default_rng(int.from_bytes(secrets.token_bytes(8), "little"))
        pages = [{"items": [it["id"] for it in rng.permutation(song["items"]).tolist()]}
                 for song in rng.permutation(manifest["songs"]).tolist()]
        store.add_participant(pid, plan=pages, attention_page=int(rng.integers(len(pages))),
                              attention_answer=int(rng.integers(1, 6)))
        return JSONResponse(_state(known(pid), manifest))

    async def state(request: Request) -> Response:
        return JSONResponse(_state(known(request.path_params["pid"]), manifest))

    async def demographics(request: Request) -> Response:
        data = body(await json_of(request), "participant")
        record = known(data["participant"])
        gender, age = data.get("gender") or None, data.get("age") or None
        if gender is not None and gender not in GENDERS or age is not None and age not in AGES:
            raise _Refused(422, f"gender must be one of {list(GENDERS)}, age one of {list(AGES)} (or empty)")
        store.set_demographics(record["id"], gender=gender, age=age)
        return JSONResponse({"ok": True})

    async def answer(request: Request) -> Response:
        data = body(await json_of(request), "participant", "item", "quality", "sync", "watched")
        record = known(data["participant"])
        item = data["item"]
        if not isinstance(item, str) or all(item not in page["items"] for page in record["plan"]):
            raise _Refused(404, "unknown item")
        watched = data["watched"]
        if isinstance(watched, bool) or not isinstance(watched, (int, float)) or not 0 <= watched < 1e6:
            raise _Refused(422, "watched must be a number of seconds")
        try:
            store.add_answer(record["id"], item, quality=likert(data["quality"], "quality"),
                             sync=likert(data["sync"], "sync"), watched=float(watched))
        except Duplicate:
            raise _Refused(409, "this dance was already rated") from None
        return JSONResponse({"ok": True})

    async def attention(request: Request) -> Response:
        data = body(await json_of(request), "participant", "value")
        record = known(data["participant"])
        if record["attention_given"] is not None:
            raise _Refused(409, "already answered")
        store.set_attention(record["id"], likert(data["value"], "value"))
        return JSONResponse({"ok": True})

    async def finish(request: Request) -> Response:
        record = known(body(await json_of(request), "participant")["participant"])
        store.finish(record["id"])
        return JSONResponse({"ok": True})

    def authorised(request: Request) -> None:
        given = request.query_params.get("token", "")
        if not hmac.compare_digest(given.encode(), token.encode()):
            raise _Refused(403, "this page needs the token printed when the server started")

    async def results(request: Request) -> Response:
        authorised(request)
        return JSONResponse(summarize(manifest, store))

    async def admin(request: Request) -> Response:
        authorised(request)
        people = list(store.participants())
        done = sum(1 for p in people if p["finished"])
        rows = len(store.answers())
        return HTMLResponse(f"<!doctype html><meta charset=utf-8><title>Study admin</title>"
                            f"<h1>Study admin</h1><p>{len(people)} participants, {done} finished, {rows} answers "
                            f"stored.</p><p>Results: <code>danceanyway study results {study}</code>.</p>")

    def guarded(handler: Any) -> Any:
        async def run(request: Request) -> Response:
            try:
                return await handler(request)
            except _Refused as exc:
                return JSONResponse({"error": str(exc)}, status_code=exc.status)
        return run

    routes = [
        Route("/", guarded(index)), Route("/static/{name}", guarded(static)), Route("/media/{name}", guarded(media)),
        Route("/api/join", guarded(join), methods=["POST"]), Route("/api/state/{pid}", guarded(state)),
        Route("/api/demographics", guarded(demographics), methods=["POST"]),
        Route("/api/answer", guarded(answer), methods=["POST"]),
        Route("/api/attention", guarded(attention), methods=["POST"]),
        Route("/api/finish", guarded(finish), methods=["POST"]),
        Route("/api/results", guarded(results)), Route("/admin", guarded(admin)),
    ]
    app = Starlette(routes=routes)
    app.state.token = token
    return app


def _state(record: dict[str, Any], manifest: dict[str, Any]) -> dict[str, Any]:
    """What a participant's page needs: their order, what they answered (never how), the bands."""
    return {
        "participant": record["id"], "pages": record["plan"], "answered": record["answered"],
        "attention": {"page": record["attention_page"], "answer": record["attention_answer"],
                      "done": record["attention_given"] is not None},
        "demographics_done": record["gender"] is not None or record["age"] is not None,
        "finished": record["finished"] is not None, "genders": list(GENDERS), "ages": list(AGES),
        "min_watch": manifest["min_watch"],
    }
