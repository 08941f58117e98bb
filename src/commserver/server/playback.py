"""Trace playback in the web panel: the same panel, fed from a recorded trace.

``python -m commserver.server.playback FILE [--port N]`` serves ``/`` (the panel) and
``/api/playback`` (every frame of ``trace/playback.py``, as JSON) on loopback; the
panel finds ``/api/playback`` and plays the frames with play, pause, step and seek
instead of opening the live events.  Read only: there are no ops, and the trust rules
of the live endpoint's pages hold (a loopback or IP ``Host`` only, against DNS
rebinding, and no foreign ``Origin`` on the API).
"""

from __future__ import annotations

import argparse
import asyncio
import sys
from pathlib import Path
from typing import Any

from aiohttp import web

from commserver.exceptions import CommServerError
from commserver.protocol import trace as fmt
from commserver.server.http import Handler, error_response, panel_file
from commserver.server.trust import host_allowed, origin_allowed
from commserver.trace.playback import frames

PLAYBACK: web.AppKey[dict[str, Any]] = web.AppKey("playback")


def load(path: Path) -> dict[str, Any]:
    """The answer of /api/playback for the trace at ``path``."""
    with path.open("rb") as stream:
        records = list(fmt.read_records(stream))
    header = records[0]
    world = (header.get("config") or {}).get("world", "default")
    return {
        "file": path.name,
        "seed": header.get("seed"),
        "world": world,
        "frames": frames(records),
    }


@web.middleware
async def read_only_rules(request: web.Request, handler: Handler) -> web.StreamResponse:
    """No rebound Host, no foreign Origin on the API (as ``http.browser_rules``)."""
    host = request.headers.get("Host")
    if host is not None and not host_allowed(host, ()):
        return error_response("forbidden", "the Host is not this server's name (DNS rebinding?)")
    own = f"{request.scheme}://{host or request.host}"
    if request.path.startswith("/api/") and not origin_allowed(
        request.headers.get("Origin"), own, ()
    ):
        return error_response("forbidden", "only this server's own page may read its trace")
    return await handler(request)


async def playback(request: web.Request) -> web.Response:
    """Every frame of the trace."""
    return web.json_response(request.app[PLAYBACK])


async def not_found(request: web.Request) -> web.Response:
    """Anything else under /api/: this is a recording, there is no live server."""
    return error_response("not_found", "trace playback serves /api/playback only")


def make_app(path: Path) -> web.Application:
    """The playback application over the trace file at ``path``."""
    app = web.Application(middlewares=[read_only_rules])
    app[PLAYBACK] = load(path)
    app.router.add_get("/", panel_file)
    app.router.add_get("/panel/{name}", panel_file)
    app.router.add_get("/api/playback", playback)
    app.router.add_route("*", "/api/{rest:.*}", not_found)
    return app


async def serve(path: Path, host: str, port: int) -> None:
    """Serve until cancelled; print the URL once listening."""
    runner = web.AppRunner(make_app(path), access_log=None)
    await runner.setup()
    site = web.TCPSite(runner, host, port)
    await site.start()
    bound = runner.addresses[0][1]
    print(f"trace playback of {path} at http://{host}:{bound}/", flush=True)
    try:
        await asyncio.Event().wait()
    finally:
        await runner.cleanup()


def main(argv: list[str] | None = None) -> int:
    """``python -m commserver.server.playback FILE``."""
    parser = argparse.ArgumentParser(prog="python -m commserver.server.playback")
    parser.add_argument("file", type=Path, help="a trace written by serve --trace")
    parser.add_argument("--host", default="127.0.0.1", help="default loopback only")
    parser.add_argument("--port", type=int, default=8090)
    args = parser.parse_args(argv)
    try:
        asyncio.run(serve(args.file, args.host, args.port))
    except KeyboardInterrupt:
        return 0
    except (CommServerError, OSError) as exc:  # not a trace, no such file, port in use
        print(f"playback: {args.file}: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
