"""``/api/events``: the EventHub's events over a WebSocket (the web panel's feed).

The first message from the client is ``{"type": "subscribe", "token": ..., options}``
(a browser cannot set an Authorization header on a WebSocket; the header works too);
``"format": "msgpack"`` asks for binary msgpack event frames instead of JSON text.
``?world=NAME`` picks the world whose events it carries (default ``default``; an
unknown one is refused with ``unknown_world``).  Events are queued, never awaited, by
the hub; a writer task sends them.  When the queue is full the client has stopped
reading: it is dropped and the socket closed with 1013 ``slow_subscriber``.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
from typing import TYPE_CHECKING, Any

import structlog
from aiohttp import WSCloseCode, WSMsgType, web

from commserver.exceptions import CommServerError
from commserver.protocol.codec import pack
from commserver.quoting import quote
from commserver.server.subscription import subscribe_options
from commserver.server.trust import bearer
from commserver.server.web import HOST_KEY, error_response, http_refusal, world_of

if TYPE_CHECKING:
    from commserver.server.host import Host
    from commserver.server.worlds import World

log = structlog.get_logger("commserver")
SOCKETS: web.AppKey[set[web.WebSocketResponse]] = web.AppKey("sockets")
WS_BACKLOG = 64  # events queued for one socket before it counts as not reading
SUBSCRIBE_WAIT = 10.0  # seconds the client has to send its subscribe message


class SocketSubscriber:
    """One WebSocket's place in the stream: JSON text frames, or msgpack binary ones."""

    def __init__(self, options: dict[str, Any], binary: bool = False) -> None:
        self.options = options
        self.binary = binary
        self.queue: asyncio.Queue[dict[str, Any] | None] = asyncio.Queue(WS_BACKLOG)
        self.slow = False
        self.gone: str | None = None  # why the hub dropped it, when not for being slow

    def offer(self, event: dict[str, Any]) -> bool:
        """Queue the event, or refuse when the socket is that far behind."""
        if self.queue.full():
            return False
        self.queue.put_nowait(event)
        return True

    def dropped(self, reason: str = "slow_subscriber") -> None:
        """Stop the writer: the handler closes the socket."""
        self.slow = reason == "slow_subscriber"
        self.gone = None if self.slow else reason
        with contextlib.suppress(asyncio.QueueFull):
            self.queue.put_nowait(None)
        if self.queue.full():  # make room for the stop marker: the backlog is lost anyway
            self.queue.get_nowait()
            self.queue.put_nowait(None)

    async def write(self, ws: web.WebSocketResponse) -> None:
        """Send queued events until stopped."""
        while (event := await self.queue.get()) is not None:
            frame = {"type": "event", "event": event}
            if self.binary:  # the panel's choice: msgpack packs a tick's floats ~20x faster
                await ws.send_bytes(pack(frame))
            else:
                await ws.send_str(json.dumps(frame))


async def events_socket(request: web.Request) -> web.StreamResponse:
    """Accept, authenticate and subscribe one WebSocket; stream until either side ends."""
    host = request.app[HOST_KEY]
    header = bearer(request.headers.get("Authorization"))
    if host.token("http") is None and (refused := http_refusal(request, None)):
        return error_response(*refused)  # before any upgrade: a plain JSON 403
    ws = web.WebSocketResponse(heartbeat=30.0, max_msg_size=1 << 16)
    await ws.prepare(request)
    try:
        async with asyncio.timeout(SUBSCRIBE_WAIT):
            first = await ws.receive()
        options, token, binary = _subscribe_message(first)
        if refused := http_refusal(request, token or header):
            raise CommServerError(refused[1], code=refused[0])
        world = world_of(request)
    except (CommServerError, TimeoutError) as exc:
        code = exc.code if isinstance(exc, CommServerError) else "handshake_timeout"
        message = exc.message if isinstance(exc, CommServerError) else "no subscribe message"
        await ws.send_str(json.dumps({"type": "error", "code": code, "message": message}))
        await ws.close(code=WSCloseCode.POLICY_VIOLATION, message=code.encode())
        return ws
    sockets = request.app[SOCKETS]
    sockets.add(ws)
    try:
        await _stream(host, world, ws, SocketSubscriber(options, binary))
    finally:
        sockets.discard(ws)
    return ws


async def close_sockets(app: web.Application) -> None:
    """On shutdown: close every event socket with 1001 going away, instead of waiting."""
    sockets: set[web.WebSocketResponse] = app[SOCKETS]
    for ws in list(sockets):
        await ws.close(code=WSCloseCode.GOING_AWAY, message=b"server shutdown")


def _subscribe_message(message: Any) -> tuple[dict[str, Any], str | None, bool]:
    if message.type is not WSMsgType.TEXT:
        raise CommServerError("the first message must be a subscribe text frame", code="bad_json")
    try:
        body = json.loads(message.data)
    except ValueError as exc:  # JSONDecodeError, or an int of over 4,300 digits
        raise CommServerError(f"the subscribe message is not JSON: {exc}", code="bad_json") from exc
    except RecursionError as exc:  # 64 KiB of brackets: deeper than json's decoder goes
        message = "the subscribe message is not JSON this server reads: nested too deep"
        raise CommServerError(message, code="bad_json") from exc
    if not isinstance(body, dict) or body.pop("type", None) != "subscribe":
        raise CommServerError('the first message must be {"type": "subscribe"}', code="bad_json")
    token = body.pop("token", None)
    encoding = body.pop("format", "json")
    if encoding not in ("json", "msgpack"):
        raise CommServerError(
            f"format: 'json' or 'msgpack', not {quote(encoding)}", code="invalid_args"
        )
    options = subscribe_options(body)
    return options, token if isinstance(token, str) else None, encoding == "msgpack"


async def _stream(
    host: Host, world: World, ws: web.WebSocketResponse, sub: SocketSubscriber
) -> None:
    hello = {"type": "subscribed", "world": world.name, "tick": world.core.tick}
    await ws.send_str(json.dumps({**hello, "options": sub.options}))
    world.events.subscribe(sub)
    writer = asyncio.create_task(sub.write(ws))
    reader = asyncio.create_task(_drain(ws))
    try:
        await asyncio.wait({writer, reader}, return_when=asyncio.FIRST_COMPLETED)
    finally:
        world.events.unsubscribe(sub)
        for task in (writer, reader):
            task.cancel()
        await asyncio.gather(writer, reader, return_exceptions=True)
        if sub.slow:
            host.count("events.subscribers_dropped")
        with contextlib.suppress(ConnectionError, asyncio.CancelledError):
            await _close(ws, world, sub)


async def _close(ws: web.WebSocketResponse, world: World, sub: SocketSubscriber) -> None:
    """1013 slow_subscriber; after remove_world an error, then 1001 world_removed."""
    if sub.gone is not None:
        gone = {"code": sub.gone, "message": f"the world {quote(world.name)} was removed"}
        await ws.send_str(json.dumps({"type": "error", **gone}))
        await ws.close(code=WSCloseCode.GOING_AWAY, message=sub.gone.encode())
        return
    code = WSCloseCode.TRY_AGAIN_LATER if sub.slow else WSCloseCode.GOING_AWAY
    await ws.close(code=code, message=b"slow_subscriber" if sub.slow else b"")


async def _drain(ws: web.WebSocketResponse) -> None:
    """Read (and ignore) what the client sends, so pings and the close are seen."""
    async for _message in ws:
        pass
