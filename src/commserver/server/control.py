"""The control-panel endpoint: requests naming an op, answered by responses.

``subscribe`` and ``unsubscribe`` act on the connection, not the model: they start and
stop a stream of ``event`` frames from the server's EventHub (protocol/control.md).
"""

from __future__ import annotations

from typing import Any

import structlog

from commserver.protocol.codec import pack
from commserver.protocol.connection import RunOp
from commserver.protocol.endpoints import ControlConnection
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
    """One control panel's connection (several may be connected); the rules are
    ``protocol.endpoints.ControlConnection``, its ops run through the ``Host``."""

    endpoint = "control"
    protocol = ControlConnection
    subscriber: StreamSubscriber | None = None

    def _run_op(self, request: RunOp) -> object:
        """A stream op on this connection, else a model op on its world."""
        if request.op in STREAM_OPS:
            return self._stream_op(request.op, request.args)
        return self.host.run_op(self.world, request.op, request.args, VIA_CONTROL)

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


ControlSession.performers = {**Session.performers, RunOp: ControlSession._run_op}
