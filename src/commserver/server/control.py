"""The control-panel endpoint: requests naming an op, answered by responses.

``subscribe`` and ``unsubscribe`` act on the connection, not the model: they start and
stop a stream of ``event`` frames from the server's EventHub (protocol/control.md).
"""

from __future__ import annotations

import inspect
from collections.abc import Awaitable
from typing import TYPE_CHECKING, Any

import structlog

from commserver.exceptions import CommServerError
from commserver.protocol.codec import pack
from commserver.protocol.connection import RunOp
from commserver.protocol.endpoints import STREAM_OPS, ControlConnection
from commserver.protocol.framing import encode_frame
from commserver.protocol.ops import OPS, run_op
from commserver.server.connection import Session
from commserver.server.host import VIA_CONTROL
from commserver.server.subscription import check_unsubscribe_args, subscribe_options

if TYPE_CHECKING:
    from commserver.server.app import CommServer
    from commserver.server.worlds import World

log = structlog.get_logger("commserver")
__all__ = ["STREAM_OPS", "ControlSession", "StreamSubscriber", "run_control_op"]


def run_control_op(
    server: CommServer, op: str, args: dict[str, Any], via: str, world: World | None = None
) -> object:
    """One model op as the control endpoint and the HTTP API both run it, counted; on
    ``world`` (default: the default world).  A fleet worker's world ops return an
    awaitable (the front answers them)."""
    label = op if op in OPS else "unknown"  # a bounded label set for the metrics
    world = world or server.worlds.default
    try:
        result = _run(server, world, op, args)
    except CommServerError as exc:
        server.op_counts[(label, exc.code)] += 1
        raise
    if inspect.isawaitable(result):
        return _counted_later(server, label, result)
    _done(server, world, label, op, args, via)
    return result


async def _counted_later(server: CommServer, label: str, pending: Awaitable[object]) -> object:
    try:
        result = await pending
    except CommServerError as exc:
        server.op_counts[(label, exc.code)] += 1
        raise
    server.op_counts[(label, "ok")] += 1
    return result


def _done(
    server: CommServer, world: World, label: str, op: str, args: dict[str, Any], via: str
) -> None:
    server.op_counts[(label, "ok")] += 1
    if not OPS[op].read_only:
        log.info("control_op", op=op, args=args, via=via, world=world.name)
        world.events.control(op, args, via)


def _run(server: CommServer, world: World, op: str, args: dict[str, Any]) -> object:
    if op in STREAM_OPS:
        raise CommServerError(f"{op} is a stream op of the control endpoint", code="stream_op")
    spec = OPS.get(op)
    if spec is not None and spec.server:  # the worlds themselves: create, list, remove
        return run_op(server.host, op, args)
    result = run_op(world.core, op, args)
    if op == "stats":
        assert isinstance(result, dict)
        result["server"] = server.server_stats()
        result["world"] = world.name
        result["trace_state"] = _trace_state(world)
    elif op == "get_config":
        assert isinstance(result, dict)
        result.update(server.effective_config())
        result.update(world=world.name, seed=world.seed)  # this world's own
        result["trace_state"] = _trace_state(world)
    elif op == "remove_robot":
        world.kick_robot(args["name"], "removed", "the control panel removed this robot")
    elif op == "reset":
        assert isinstance(result, dict)
        for name in result["removed"]:
            world.kick_robot(name, "removed", "the control panel reset the server")
    return result


def _trace_state(world: World) -> dict[str, object] | None:
    """The world's trace (serve --trace), or None when it is not traced here."""
    trace = world.trace
    return trace.state() if trace is not None and trace.started else None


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
