"""The HTTP endpoint (aiohttp, on the server's own event loop): panel, REST API, events.

Routes (protocol/http.md): ``/`` the web panel, ``/api/ops`` and ``/api/ops/{op}`` the
control protocol as REST, ``/api/robots``, ``/api/system``, ``/api/stats``,
``/api/events`` a WebSocket of the EventHub's events, and ``/metrics`` when metrics
are on.  Every error is JSON ``{"error": {"code", "message"}}`` with the control
endpoint's code and a fitting status; never an HTML page or a traceback.
"""

from __future__ import annotations

import hmac
import inspect
import json
import logging
from collections.abc import Awaitable, Callable
from importlib import resources
from typing import TYPE_CHECKING, Any

import structlog
from aiohttp import web
from aiohttp.http_exceptions import HttpProcessingError

from commserver.core.radio import MODELS
from commserver.exceptions import CommServerError
from commserver.protocol.ops import OPS
from commserver.quoting import quote
from commserver.server.control import STREAM_OPS, run_control_op
from commserver.server.metrics import CONTENT_TYPE, registry_for, render
from commserver.server.websocket import SOCKETS, close_sockets, events_socket

if TYPE_CHECKING:
    from commserver.server.app import CommServer

log = structlog.get_logger("commserver")
SERVER_KEY: web.AppKey[CommServer] = web.AppKey("server")
MAX_BODY = 1 << 20  # bytes of JSON an op may carry
STATUS = {  # error code -> HTTP status; anything else the peer caused is 400
    "unauthorized": 401,
    "unknown_op": 404,
    "unknown_robot": 404,
    "not_found": 404,
    "method_not_allowed": 405,
    "name_in_use": 409,
    "server_full": 503,
    "metrics_off": 404,
    "too_large": 413,
    "internal_error": 500,
}
Handler = Callable[[web.Request], Awaitable[web.StreamResponse]]


def error_response(code: str, message: str) -> web.Response:
    """The JSON error body every failing route answers with."""
    body = {"error": {"code": code, "message": message}}
    return web.json_response(body, status=STATUS.get(code, 400))


@web.middleware
async def json_errors(request: web.Request, handler: Handler) -> web.StreamResponse:
    """aiohttp's own 404/405 and anything unexpected, as JSON errors."""
    try:
        return await handler(request)
    except web.HTTPMethodNotAllowed as exc:
        allowed = ", ".join(sorted(exc.allowed_methods))
        return error_response("method_not_allowed", f"{request.method} is not allowed; {allowed}")
    except web.HTTPNotFound:
        return error_response("not_found", f"no route {request.path}; see /api/ops")
    except web.HTTPRequestEntityTooLarge:
        return error_response("too_large", f"a request body is {MAX_BODY} bytes at most")
    except web.HTTPException as exc:
        return error_response(exc.reason.lower().replace(" ", "_"), exc.text or exc.reason)
    except ConnectionError:  # the peer left mid-request: aiohttp drops it quietly, no 500
        raise
    except Exception:
        log.exception("http_internal_error", path=request.path)
        return error_response("internal_error", "the server failed to handle the request")


@web.middleware
async def bearer_token(request: web.Request, handler: Handler) -> web.StreamResponse:
    """With a control token set, /api/ routes need ``Authorization: Bearer TOKEN``.

    The WebSocket checks its own (browsers cannot set headers on one), the page and
    /metrics are open: the page asks for the token, metrics hold counts only.
    """
    server = request.app[SERVER_KEY]
    if request.path.startswith("/api/") and request.path != "/api/events":
        given = request.headers.get("Authorization", "").removeprefix("Bearer ").strip()
        if not token_ok(server.config.control_token, given or None):
            return error_response("unauthorized", "a valid control token is required")
    return await handler(request)


def token_ok(expected: str | None, given: str | None) -> bool:
    """Constant-time check; any token passes when none is set."""
    if expected is None:
        return True
    return given is not None and hmac.compare_digest(expected.encode(), given.encode())


# --- the API ------------------------------------------------------------------------
async def list_ops(request: web.Request) -> web.Response:
    """Every op the API runs, with its arguments and what it does (the panel's forms)."""
    ops = [
        {
            "name": name,
            "args": [arg for arg, _ in op.args],
            "doc": op.doc,
            "read_only": op.read_only,
        }
        for name, op in OPS.items()
        if name not in STREAM_OPS
    ]
    return web.json_response({"ops": ops})


async def run_op(request: web.Request) -> web.Response:
    """POST /api/ops/{op} with a JSON object of args (or no body): the op's result."""
    op = request.match_info["op"]
    args = await _json_args(request)
    if isinstance(args, web.Response):
        return args
    return await _answer(request, op, args)


async def _answer(request: web.Request, op: str, args: dict[str, Any]) -> web.Response:
    try:
        result = run_control_op(request.app[SERVER_KEY], op, args, "http")
        if inspect.isawaitable(result):  # a fleet worker's world op: its front answers
            result = await result
    except CommServerError as exc:
        log.warning("http_refused", op=op, code=exc.code, error=exc.message)
        return error_response(exc.code, exc.message)
    return web.json_response({"result": result})


async def _json_args(request: web.Request) -> dict[str, Any] | web.Response:
    raw = await request.read()
    if not raw.strip():
        return {}
    try:
        args = json.loads(raw)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        return error_response("bad_json", f"the body is not JSON: {exc}")
    except RecursionError:  # json's decoder recurses per level: 100,000 brackets raise
        return error_response("bad_json", "the body is not JSON this server reads: nested too deep")
    if not isinstance(args, dict):
        return error_response("bad_json", "the body must be a JSON object of arguments")
    return args


async def robots(request: web.Request) -> web.Response:
    """Every robot's record, with its position when the environment sent one."""
    core = request.app[SERVER_KEY].core
    rows = []
    for record in sorted(core.records(), key=lambda r: r.name):
        row = record.snapshot(core.is_connected(record.name))
        where = core.geometry.position(record.name)
        row["position"] = None if where is None else [where[0], where[1]]
        row["effective_range"] = core.effective_range(record)
        rows.append(row)
    return web.json_response({"tick": core.tick, "robots": rows})


async def system(request: web.Request) -> web.Response:
    """The system parameters and the tick (get_system), and the radio models set
    system-wide (``radio``: model -> parameters; the panel shows it as the profile)."""
    server = request.app[SERVER_KEY]
    try:
        result = run_control_op(server, "get_system", {}, "http")
    except CommServerError as exc:
        return error_response(exc.code, exc.message)
    assert isinstance(result, dict)
    core = server.core
    result["radio"] = {m: p for m in MODELS if (p := core.get_radio_params(m, "system"))}
    return web.json_response({"result": result})


async def stats(request: web.Request) -> web.Response:
    """The accounting counters (the stats op)."""
    return await _answer(request, "stats", {})


async def metrics(request: web.Request) -> web.Response:
    """The Prometheus text format, when metrics are on."""
    server = request.app[SERVER_KEY]
    if server.config.metrics_port is None:
        return error_response("metrics_off", "metrics are off; serve with --metrics-port")
    body = render(registry_for(server))
    return web.Response(body=body, headers={"Content-Type": CONTENT_TYPE})


# --- the panel ----------------------------------------------------------------------
PANEL_FILES = {"index.html": "text/html", "panel.js": "text/javascript", "panel.css": "text/css"}


async def panel_file(request: web.Request) -> web.Response:
    """The panel's static files, shipped in the package (no CDN, no build step)."""
    name = request.match_info.get("name", "index.html")
    if name not in PANEL_FILES:
        return error_response("not_found", f"no panel file {quote(name)}")
    body = resources.files("commserver.panel").joinpath(name).read_bytes()
    return web.Response(body=body, content_type=PANEL_FILES[name], charset="utf-8")


class PeerFaults(logging.Filter):
    """aiohttp logs a malformed request (answered ``400`` before any route runs) and a
    peer that left mid-answer with their tracebacks at ERROR: the peer's doing, so one
    line each instead, no traceback."""

    def filter(self, record: logging.LogRecord) -> bool:
        exc = record.exc_info[1] if record.exc_info else None
        if isinstance(exc, HttpProcessingError):
            first_line = next(iter(str(exc.message).splitlines()), "")
            log.warning("http_bad_request", status=exc.code, error=first_line[:200])
            return False
        if isinstance(exc, ConnectionError):
            log.info("http_peer_gone", error=str(exc)[:200])
            return False
        return True


logging.getLogger("aiohttp.server").addFilter(PeerFaults())


def make_app(server: CommServer) -> web.Application:
    """The aiohttp application of the HTTP endpoint."""
    app = web.Application(middlewares=[json_errors, bearer_token], client_max_size=MAX_BODY)
    app[SERVER_KEY] = server
    app[SOCKETS] = set()
    app.on_shutdown.append(close_sockets)
    app.router.add_get("/", panel_file)
    app.router.add_get("/panel/{name}", panel_file)
    app.router.add_get("/api/ops", list_ops)
    app.router.add_post("/api/ops/{op}", run_op)
    app.router.add_get("/api/robots", robots)
    app.router.add_get("/api/system", system)
    app.router.add_get("/api/stats", stats)
    app.router.add_get("/api/events", events_socket)
    app.router.add_get("/metrics", metrics)
    return app


def metrics_app(server: CommServer) -> web.Application:
    """The metrics port's application: /metrics only."""
    app = web.Application(middlewares=[json_errors])
    app[SERVER_KEY] = server
    app.router.add_get("/metrics", metrics)
    return app


async def start_site(app: web.Application, host: str, port: int) -> tuple[web.AppRunner, int]:
    """Listen with ``app``; return the runner (to clean up) and the bound port."""
    runner = web.AppRunner(app, access_log=None, handle_signals=False, shutdown_timeout=1.0)
    await runner.setup()
    site = web.TCPSite(runner, host, port)
    try:
        await site.start()
    except OSError:
        await runner.cleanup()
        raise
    bound = runner.addresses[0][1]
    return runner, int(bound)
