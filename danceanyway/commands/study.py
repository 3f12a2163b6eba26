"""``danceanyway study create|serve|results``: the paper's perceptual study (§5.4, appendix B).

    danceanyway study create STUDY --method NAME=DIR ... [--gt DIR] --music DIR [--songs 8] [--seconds 20] [--seed K]
    danceanyway study serve STUDY [--host 127.0.0.1] [--port 8000]
    danceanyway study results STUDY [--out DIR]

``serve`` needs the optional extra: ``pip install 'danceanyway[study]'`` (Starlette, uvicorn).
"""

from __future__ import annotations

import argparse
import secrets
import signal
import socket
import sys
from pathlib import Path
from typing import Any

from ..errors import ConfigError

LOCAL_HOSTS = ("127.0.0.1", "localhost", "::1")


#: The shortest ``--token`` accepted (the random one has 24 characters).
MIN_TOKEN = 16


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    create = sub.add_parser("create", help="pick the songs and write the blinded media and manifest")
    create.add_argument("study", metavar="STUDY", help="the study folder to create")
    create.add_argument("--method", action="append", required=True, metavar="NAME=DIR",
                        help="a method's dances, one motion file per song (repeat for each method)")
    create.add_argument("--gt", metavar="DIR", default=None, help="the ground-truth dances (shown as one more dance)")
    create.add_argument("--music", required=True, metavar="DIR", help="the songs (<song>.wav / .mp3, or AIST++ music ids)")
    create.add_argument("--songs", type=int, default=8, help="songs per participant (default 8, as the paper)")
    create.add_argument("--seconds", type=float, default=20.0, help="seconds of each dance shown (default 20)")
    create.add_argument("--min-watch", type=float, default=None, metavar="SEC",
                        help="seconds a dance must be played for its answer to count (default: half of --seconds)")
    create.add_argument("--seed", type=int, default=0, help="which songs are drawn")
    serve = sub.add_parser("serve", help="serve the study to participants (needs danceanyway[study])")
    serve.add_argument("study", metavar="STUDY")
    serve.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1: this machine only)")
    serve.add_argument("--port", type=int, default=8000)
    serve.add_argument("--token", default=None, help="the results/admin token (default: a new random one, printed)")
    results = sub.add_parser("results", help="the table, Fig. 6, paired tests, exclusions and a CSV of every answer")
    results.add_argument("study", metavar="STUDY")
    results.add_argument("--out", default=None, metavar="DIR", help="where to write them (default STUDY/results)")


def run(args: argparse.Namespace) -> int:
    return {"create": _create, "serve": _serve, "results": _results}[args.action](args)


def _create(args: argparse.Namespace) -> int:
    from ..study.manifest import create_study

    methods = {}
    for item in args.method:
        name, sep, folder = item.partition("=")
        if not sep or not name or not folder:
            raise ConfigError(f"--method {item!r}: expected NAME=DIR")
        if name in methods:
            raise ConfigError(f"--method {name}: given twice")
        methods[name] = folder
    manifest = create_study(args.study, methods=methods, gt=args.gt, music=args.music, songs=args.songs,
                            seconds=args.seconds, seed=args.seed, min_watch=args.min_watch)
    n = sum(len(s["items"]) for s in manifest["songs"])
    print(f"{args.study}: {len(manifest['songs'])} songs x {len(manifest['methods'])} dances = {n} ratings per "
          f"participant; serve it with `danceanyway study serve {args.study}`")
    return 0


def _serve(args: argparse.Namespace) -> int:
    try:
        import uvicorn

        from ..study.app import build_app
    except ModuleNotFoundError as exc:
        raise ConfigError(f"study serve needs the optional extra: pip install 'danceanyway[study]' ({exc.name} "
                          f"is missing)") from None
    if not 1 <= args.port <= 65535:
        raise ConfigError(f"--port {args.port}: expected a port from 1 to 65535")
    if args.token is not None and len(args.token) < MIN_TOKEN:
        raise ConfigError(f"--token: {len(args.token)} characters; a token guards the answers, give at least "
                          f"{MIN_TOKEN} (or none: a random one is made)")
    token = args.token or secrets.token_urlsafe(18)
    app = build_app(args.study, token=token)
    if args.host not in LOCAL_HOSTS:
        print(f"danceanyway study serve: warning: listening on {args.host}: anyone who can reach this address can "
              f"take part; the results still need the token", file=sys.stderr)
    host = "127.0.0.1" if args.host in ("127.0.0.1", "localhost") else args.host
    url = f"http://{f'[{host}]' if ':' in host else host}:{args.port}"
    print(f"study {Path(args.study)}: participants open {url}/\nresults: {url}/api/results?token={token}  "
          f"admin: {url}/admin?token={token}", flush=True)
    _check_port_free(args.host, args.port)
    server = _Server(uvicorn.Config(app, host=args.host, port=args.port, log_level="warning"))
    server.run()
    # uvicorn handles SIGINT/SIGTERM itself (a graceful shutdown) and returns: the command then
    # ends as every other one does on a signal, with 130/143 and one line.
    if server.signum == signal.SIGTERM:
        from ..cli import Terminated

        raise Terminated()
    if server.signum is not None:
        raise KeyboardInterrupt()
    return 0


def _check_port_free(host: str, port: int) -> None:
    """ConfigError, before serving, if another program listens on ``host:port``."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((host, port))
            probe.listen(1)
        except OSError as exc:
            raise ConfigError(f"--port {port}: cannot listen on {host}:{port} ({exc.strerror or exc}); "
                              f"is another server running there?") from None


def _Server(config: Any) -> Any:
    """uvicorn's server (an optional extra, imported here), remembering the signal that stopped it."""
    import uvicorn

    class Server(uvicorn.Server):
        signum: int | None = None

        def handle_exit(self, sig: int, frame: Any) -> None:
            self.signum = sig
            super().handle_exit(sig, frame)

    return Server(config)


def _results(args: argparse.Namespace) -> int:
    from ..study.results import write_results

    summary = write_results(args.study, args.out)
    out = Path(args.out) if args.out else Path(args.study) / "results"
    print(f"{summary['included']} of {summary['participants']} responses counted -> {out}/results.md, results.json, "
          f"distributions.png, answers.csv")
    return 0
