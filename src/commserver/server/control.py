"""The control-panel endpoint: requests naming an op, answered by responses.

``subscribe`` and ``unsubscribe`` act on the connection, not the model: they start and
stop a stream of ``event`` frames from the server's EventHub (protocol/control.md).
"""

from __future__ import annotations

import inspect
from collections.abc import Awaitable
from typing import Any

import structlog

from commserver.exceptions import CommServerError
from commserver.protocol import control as frames
from commserver.protocol.codec import pack
from commserver.protocol.framing import encode_frame
from commserver.server.connection import Session
from commserver.server.host import VIA_CONTROL
from commserver.server.ops import STREAM_OPS
from commserver.server.subscription import check_unsubscribe_args, subscribe_options

log = structlog.get_logger("commserver")


class StreamSubscriber:
    """A control connection's place in the event stream: frames into its outbox."""

    def __init__(self, session: ControlSession, options: dict[str, Any]) -> None:
        self.session = session
        self.options = options

    def offer(self, event: dict[str, Any]) -> bool:
        """Queue an event frame unless the connection is as far behind as its outbox
        may be (``max_outbox_bytes`` or ``max_outbox_frames`` waiting): it stopped reading."""
        outbox, config = self.session.outbox, self.session.config
        if (
            outbox.queued_bytes >= config.max_outbox_bytes
            or outbox.unsent() >= config.max_outbox_frames
        ):
            return False
        return outbox.put(encode_frame(pack({"type": "event", "event": event})), force=True)

    def dropped(self, reason: str = "slow_subscriber") -> None:
        """The last event frame: why the stream stopped (the connection stays, unless
        its world was removed)."""
        self.session.subscriber = None
        if reason == "slow_subscriber":
            self.session.host.count("events.subscribers_dropped")
        self.session.send({"type": "event", "event": {"kind": "unsubscribed", "reason": reason}})


class ControlSession(Session):
    """One control panel's connection (several may be connected)."""

    endpoint = "control"
    client_frames = frames.WIRE_FRAMES
    subscriber: StreamSubscriber | None = None

    async def on_hello(self, frame: Any) -> None:
        """Accept the panel if its token is right."""
        self.check_token(frame.token)
        self.bind_world(frame.world)
        self.send({"type": "welcome", "tick": self.world.core.tick, "endpoint": "control"})

    def on_frame(self, frame: Any) -> Awaitable[None] | None:
        """Run one op and answer with the same id; every request gets a response."""
        assert isinstance(frame, frames.RawRequest)
        try:
            request = frames.check_request(frame)
        except frames.BadRequest as exc:
            self._refuse(exc.request_id, frame.op, exc)
            return None
        try:
            if request.op in STREAM_OPS:
                result = self._stream_op(request.op, request.args)
            else:
                args, world = request.args, self.world
                result = self.host.run_op(world, request.op, args, VIA_CONTROL)
        except CommServerError as exc:
            self._refuse(request.id, request.op, exc)
            return None
        if inspect.isawaitable(result):  # a fleet worker asks its front (world ops)
            return self._answer_later(request, result)
        self.send({"type": "response", "id": request.id, "ok": True, "result": result})
        return None

    async def _answer_later(self, request: frames.Request, pending: Awaitable[object]) -> None:
        try:
            result = await pending
        except CommServerError as exc:
            self._refuse(request.id, request.op, exc)
            return
        self.send({"type": "response", "id": request.id, "ok": True, "result": result})

    def _refuse(self, request_id: int | str | None, op: object, exc: CommServerError) -> None:
        shown = op if isinstance(op, str) and len(op) <= 64 else "?"  # the log stays bounded
        log.warning("control_refused", op=shown, code=exc.code, error=exc.message)
        self.host.count(f"errors.{exc.code}")
        error = {"code": exc.code, "message": exc.message}
        self.send({"type": "response", "id": request_id, "ok": False, "error": error})

    def _stream_op(self, op: str, args: dict[str, Any]) -> object:
        hub = self.world.events  # the world this panel said hello to, its events only
        if op == "unsubscribe":
            check_unsubscribe_args(args)
            was = self.subscriber is not None and hub.unsubscribe(self.subscriber)
            self.subscriber = None
            return {"subscribed": False, "was_subscribed": was}
        options = subscribe_options(args)
        if self.subscriber is not None:
            hub.unsubscribe(self.subscriber)
        self.subscriber = StreamSubscriber(self, options)
        hub.subscribe(self.subscriber)
        log.info("subscribed", **options)
        return {
            "subscribed": True,
            "world": self.world.name,
            "tick": self.world.core.tick,
            "options": options,
        }

    def on_close(self) -> None:
        """Leave the event stream."""
        if self.subscriber is not None:
            self.world.events.unsubscribe(self.subscriber)
            self.subscriber = None
