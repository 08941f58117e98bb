"""The HTTP endpoint (aiohttp, on the server's own event loop): panel, REST API, events.

Routes (protocol/http.md): ``/`` the web panel, ``/api/ops`` and ``/api/ops/{op}`` the
control protocol as REST, ``/api/robots``, ``/api/system``, ``/api/stats``,
``/api/events`` a WebSocket of the EventHub's events, and ``/metrics`` when metrics
are on.  Every error is JSON ``{"error": {"code", "message"}}`` with the control
endpoint's code and a fitting status; never an HTML page or a traceback.
"""

from __future__ import annotations

import asyncio
import inspect
import json
import logging
import ssl
from collections.abc import Callable
from importlib import resources
from typing import TYPE_CHECKING, Any

import structlog
from aiohttp import web
from aiohttp.http_exceptions import HttpProcessingError

from commserver.core.radio import MODELS
from commserver.exceptions import CommServerError
from commserver.protocol.op_fields import describe
from commserver.protocol.ops import OPS
from commserver.quoting import quote
from commserver.server.coverage import add_routes as add_coverage_routes
from commserver.server.host import VIA_HTTP
from commserver.server.metrics import CONTENT_TYPE, registry_for, render
from commserver.server.ops import STREAM_OPS
from commserver.server.trust import bearer, host_allowed, names, origin_allowed
from commserver.server.web import HOST_KEY, Handler, error_response, http_refusal, world_of
from commserver.server.websocket import SOCKETS, close_sockets, events_socket

if TYPE_CHECKING:
    from commserver.server.host import Host

log = structlog.get_logger("commserver")
__all__ = ["Handler", "error_response", "http_refusal", "make_app", "metrics_app", "start_site"]
ROUTES_KEY: web.AppKey[str] = web.AppKey("routes")  # what a 404 points to on this port
MAX_BODY = 1 << 20  # bytes of JSON an op may carry
REFUSED_LINGER = 1.0  # seconds a refused connection may take to read its 503


@web.middleware
async def json_errors(request: web.Request, handler: Handler) -> web.StreamResponse:
    """aiohttp's own 404/405 and anything unexpected, as JSON errors."""
    try:
        return await handler(request)
    except web.HTTPMethodNotAllowed as exc:
        allowed = ", ".join(sorted(exc.allowed_methods))
        return error_response("method_not_allowed", f"{request.method} is not allowed; {allowed}")
    except web.HTTPNotFound:
        where = request.app[ROUTES_KEY]
        return error_response("not_found", f"no route {quote(request.path)}; {where}")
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
async def browser_rules(request: web.Request, handler: Handler) -> web.StreamResponse:
    """What keeps other web pages out (docs/security.md): a ``Host`` that DNS rebinding
    cannot forge, no foreign ``Origin`` on the API, the events or /metrics, and JSON as
    the only body (a page's CORS-simple text/plain or form POST never runs an op).
    Clients that are not browsers send no Origin and are not affected."""
    config = request.app[HOST_KEY].config
    host = request.headers.get("Host")
    if host is not None and not host_allowed(host, names(config.allowed_host)):
        return error_response(
            "forbidden",
            f"the Host {quote(host)} is not this server's name (DNS rebinding?); "
            "serve with --allowed-host NAME to answer it",
        )
    origin = request.headers.get("Origin")
    own = f"{request.scheme}://{host or request.host}"
    guarded = request.path.startswith("/api/") or request.path == "/metrics"
    if guarded and not origin_allowed(origin, own, names(config.allowed_origin)):
        return error_response(
            "forbidden",
            f"requests from the web origin {quote(origin or '')} are refused: only this "
            "server's own page may use its API (serve with --allowed-origin to add one)",
        )
    if request.body_exists and request.content_type != "application/json":
        return error_response(
            "unsupported_media_type",
            f"a request body must be JSON (Content-Type: application/json), "
            f"not {quote(request.content_type)}",
        )
    return await handler(request)


@web.middleware
async def bearer_token(request: web.Request, handler: Handler) -> web.StreamResponse:
    """/api/ routes need ``Authorization: Bearer TOKEN`` when a control token is set,
    and a loopback peer when none is.

    The WebSocket checks its own (browsers cannot set headers on one), the page and
    /metrics are open: the page asks for the token, metrics hold counts only.
    """
    if request.path.startswith("/api/") and request.path != "/api/events":
        refused = http_refusal(request, bearer(request.headers.get("Authorization")))
        if refused is not None:
            return error_response(*refused)
    return await handler(request)


# --- the API ------------------------------------------------------------------------
async def list_ops(request: web.Request) -> web.Response:
    """Every op the API runs, with its arguments and what it does (the panel's forms)."""
    ops = [describe(name, op) for name, op in OPS.items() if name not in STREAM_OPS]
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
        world = world_of(request)
        result = request.app[HOST_KEY].run_op(world, op, args, VIA_HTTP)
        if inspect.isawaitable(result):  # a fleet worker's world op: its front answers
            result = await result
    except CommServerError as exc:
        log.warning("http_refused", op=op, code=exc.code, error=exc.message)
        return error_response(exc.code, exc.message)
    return web.json_response({"result": result})


async def _json_args(request: web.Request) -> dict[str, Any] | web.Response:
    config = request.app[HOST_KEY].config
    try:  # a body trickled in a byte at a time must not hold the connection open
        async with asyncio.timeout(config.frame_timeout):
            raw = await request.read()
    except TimeoutError:
        return error_response("frame_timeout", "the body was not complete within the frame timeout")
    if not raw.strip():
        return {}
    try:
        args = json.loads(raw)
    except ValueError as exc:  # JSONDecodeError, bad UTF-8, an int of over 4,300 digits
        return error_response("bad_json", f"the body is not JSON: {exc}")
    except RecursionError:  # json's decoder recurses per level: 100,000 brackets raise
        return error_response("bad_json", "the body is not JSON this server reads: nested too deep")
    if not isinstance(args, dict):
        return error_response("bad_json", "the body must be a JSON object of arguments")
    return args


async def robots(request: web.Request) -> web.Response:
    """Every robot's record in the ``?world=`` (default ``default``), with its position
    when the environment sent one."""
    try:
        core = world_of(request).core
    except CommServerError as exc:
        return error_response(exc.code, exc.message)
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
    try:
        world = world_of(request)
        result = request.app[HOST_KEY].run_op(world, "get_system", {}, VIA_HTTP)
    except CommServerError as exc:
        return error_response(exc.code, exc.message)
    assert isinstance(result, dict)
    core = world.core
    result["radio"] = {m: p for m in MODELS if (p := core.get_radio_params(m, "system"))}
    return web.json_response({"result": result})


async def stats(request: web.Request) -> web.Response:
    """The accounting counters (the stats op)."""
    return await _answer(request, "stats", {})


async def metrics(request: web.Request) -> web.Response:
    """The Prometheus text format, when metrics are on."""
    host = request.app[HOST_KEY]
    if host.config.metrics_port is None:
        return error_response("metrics_off", "metrics are off; serve with --metrics-port")
    body = render(registry_for(host))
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


def make_app(host: Host) -> web.Application:
    """The aiohttp application of the HTTP endpoint."""
    middlewares = [json_errors, browser_rules, bearer_token]
    app = web.Application(middlewares=middlewares, client_max_size=MAX_BODY)
    app[HOST_KEY] = host
    app[ROUTES_KEY] = "see /api/ops"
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
    add_coverage_routes(app)
    return app


def metrics_app(host: Host) -> web.Application:
    """The metrics port's application: /metrics only.  Not a browser face: Prometheus
    names its targets by DNS names (a Host check would refuse them), and it holds counts."""
    app = web.Application(middlewares=[json_errors])
    app[HOST_KEY] = host
    app[ROUTES_KEY] = "this port serves /metrics only"
    app.router.add_get("/metrics", metrics)
    return app


class Refused(asyncio.Protocol):
    """A connection over the limit: one 503 ``server_full`` answer, then closed (its
    file descriptor is free again at once)."""

    def __init__(self, message: str) -> None:
        self.message = message

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        """Answer before the request arrives: there is nothing to wait for."""
        body = json.dumps({"error": {"code": "server_full", "message": self.message}}).encode()
        head = (
            "HTTP/1.1 503 Service Unavailable\r\nContent-Type: application/json\r\n"
            f"Content-Length: {len(body)}\r\nConnection: close\r\n\r\n"
        )
        assert isinstance(transport, asyncio.WriteTransport)
        transport.write(head.encode() + body)
        if not transport.can_write_eof():  # TLS: no half close
            transport.close()
            return
        # Half-closed, then closed when the peer is done (or after REFUSED_LINGER): a
        # request still unread at close would turn the answer into a reset.
        transport.write_eof()
        asyncio.get_running_loop().call_later(REFUSED_LINGER, transport.close)

    def eof_received(self) -> bool:
        """The peer closed its side: close ours."""
        return False


class GuardedSite(web.BaseSite):
    """A TCPSite (or SockSite) whose every new connection is first admitted by the
    server (``admit``: the connection limit and the fd reserve)."""

    def __init__(
        self,
        runner: web.BaseRunner,
        admit: Callable[[int], str | None],
        *,
        host: str | None = None,
        port: int = 0,
        sock: Any = None,
        ssl_context: ssl.SSLContext | None = None,
        handshake_timeout: float = 5.0,
    ) -> None:
        super().__init__(runner, ssl_context=ssl_context, backlog=512)
        self._admit, self._host, self._port, self._sock = admit, host, port, sock
        self._handshake_timeout = handshake_timeout

    @property
    def name(self) -> str:
        """The site's URL, as aiohttp names its sites."""
        scheme = "https" if self._ssl_context else "http"
        return f"{scheme}://{self._host}:{self._port}"

    async def start(self) -> None:
        """Listen; each connection gets aiohttp's handler, or ``Refused``."""
        await super().start()
        server = self._runner.server
        assert server is not None

        loop = asyncio.get_running_loop()
        pending: set[asyncio.Protocol] = set()  # made, their connection_made not yet run

        def factory() -> asyncio.Protocol:
            # Several connections accepted in one go are made before any of them is
            # registered: count those too, or the limit lets a burst through.
            why = self._admit(len(server.connections) + len(pending))
            if why is not None:
                return Refused(why)
            handler = server()
            pending.add(handler)
            loop.call_soon(pending.discard, handler)  # after the transport's connection_made
            return handler

        tls, backlog = self._ssl_context, self._backlog
        timeout = self._handshake_timeout if tls is not None else None
        if self._sock is not None:
            self._server = await loop.create_server(
                factory, sock=self._sock, ssl=tls, backlog=backlog, ssl_handshake_timeout=timeout
            )
        else:
            self._server = await loop.create_server(
                factory,
                self._host,
                self._port,
                ssl=tls,
                backlog=backlog,
                ssl_handshake_timeout=timeout,
            )


async def start_site(
    app: web.Application,
    admit: Callable[[int], str | None],
    *,
    tls: ssl.SSLContext | None,
    handshake_timeout: float,
    host: str | None = None,
    port: int = 0,
    sock: Any = None,
) -> tuple[web.AppRunner, int, Callable[[], int]]:
    """Listen with ``app`` on ``host:port`` (or an inherited ``sock``), each new
    connection first ``admit``-ted (its open count: why it is refused, or None); return
    the runner (to clean up), the bound port and a count of its open connections.

    A request's headers must arrive within ``handshake_timeout`` of the connection
    opening or of its previous answer, and an idle keep-alive connection closes after
    as long (aiohttp's keep-alive timer runs from the connection's start)."""
    runner = web.AppRunner(
        app,
        access_log=None,
        handle_signals=False,
        shutdown_timeout=1.0,
        keepalive_timeout=handshake_timeout,
    )
    await runner.setup()
    site = GuardedSite(
        runner,
        admit,
        host=host,
        port=port,
        sock=sock,
        ssl_context=tls,
        handshake_timeout=handshake_timeout,
    )
    try:
        await site.start()
    except OSError:
        await runner.cleanup()
        raise
    web_server = runner.server
    assert web_server is not None
    bound = runner.addresses[0][1]
    return runner, int(bound), lambda: len(web_server.connections)
