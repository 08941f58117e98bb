"""The robot endpoint: register (or resume), send, join and leave groups, get deliveries.

The thesis's SendHandler (this connection's reader) feeds the core; its
ReceiveHandler (the writer task) drains this robot's outbox.
"""

from __future__ import annotations

import asyncio
import time
from typing import Any

import msgspec
import structlog

from commserver.core import BROADCAST_ADDRESS, Kind
from commserver.core.validate import check_name
from commserver.exceptions import (
    CommServerError,
    InvalidArgumentError,
    ProtocolError,
    RateLimitedError,
)
from commserver.protocol import robot as frames
from commserver.protocol.codec import decode_hello, invalid
from commserver.protocol.robot import decode_content
from commserver.server.connection import Session

log = structlog.get_logger("commserver")
# Module constants: on Python 3.11 reading an Enum member off its class costs ~100 ns.
P2P, BROADCAST, MULTICAST = Kind.P2P, Kind.BROADCAST, Kind.MULTICAST


class TokenBucket:
    """Messages per second with a burst allowance (``--rate-limit``, ``--rate-burst``)."""

    def __init__(self, rate: float, burst: int) -> None:
        self.rate = rate
        self.burst = burst
        self.tokens = float(burst)
        self.stamp = time.monotonic()

    def take(self) -> bool:
        """Take one token; False when the bucket is empty."""
        now = time.monotonic()
        self.tokens = min(self.burst, self.tokens + (now - self.stamp) * self.rate)
        self.stamp = now
        if self.tokens < 1:
            return False
        self.tokens -= 1
        return True


class RobotSession(Session):
    """One robot's connection.

    A ``send`` is one pass: msgspec decodes and validates the frame (``content``
    stays the sender's bytes), ``_on_send`` calls the core, and the copies it made due
    are delivered once per read.
    """

    endpoint = "robot"

    name: str | None = None
    step_markers = False
    radio_metadata = False
    bucket: TokenBucket | None = None
    # The slow-consumer grace of the current episode (armed when the outbox first
    # refuses a copy); cancelled when it drains, so no earlier episode's timer fires.
    slow_timer: asyncio.TimerHandle | None = None
    slow_episode = False  # the outbox refused a copy and has not drained since

    def __init__(self, *args: Any) -> None:
        super().__init__(*args)
        self._due: set[str] = set()  # receivers to deliver to once this read is handled
        # The largest content whose deliver frame fits what clients are held to accept.
        self.max_content = frames.max_content_bytes(self.config.max_name_length)

    def _decode_hello(self, payload: bytes) -> frames.Hello:
        return decode_hello(frames.CLIENT_FRAMES, frames.Hello, payload)

    async def on_hello(self, frame: Any) -> None:
        """Register or resume the robot named in hello (a fatal error refuses it)."""
        self.check_token(frame.token)
        self.bind_world(frame.world)
        core = self.world.core
        try:
            resumed = core.register(frame.name, frame.comm_type)
        except InvalidArgumentError as exc:  # the hello's own fields: reported as its code
            raise ProtocolError(f"bad hello: {exc.message}", code="bad_hello") from exc
        self.name, self.step_markers = frame.name, frame.step_markers
        self._name: str = frame.name  # for the send path, without an Optional check
        if frame.radio_metadata:
            self.radio_metadata = True
            core.enable_metadata()
        self.bucket = (
            TokenBucket(self.config.rate_limit, self.config.rate_burst)
            if self.config.rate_limit
            else None
        )
        self.world.robots[frame.name] = self
        if self.world.events is not None:
            self.world.events.robot(frame.name, connected=True)
        log.info("registered", name=frame.name, comm_type=frame.comm_type, resumed=resumed)
        self.send(
            {
                "type": "welcome",
                "name": frame.name,
                "comm_type": frame.comm_type,
                "tick": core.tick,
                "resumed": resumed,
                "endpoint": "robot",  # which endpoint answered, as the other two welcomes say
            }
        )
        self.world.deliver([frame.name])

    async def _handle_batch(self, payloads: list[bytes]) -> None:
        """The frames of one read, then the deliveries they made due, in one go.

        The loop is the whole dispatch of a ``send`` (decode, then ``_on_send``); a
        fatal error ends the session, any other refusal only this frame.
        """
        decode, on_send, send_type = frames.CLIENT_FRAMES.decode_raw, self._on_send, frames.Send
        try:
            for payload in payloads:
                try:
                    frame = decode(payload)
                    if type(frame) is send_type:
                        on_send(frame)
                        continue  # a send never closes the session: no check below
                    self._on_other(frame)
                except (msgspec.MsgspecError, RecursionError) as exc:
                    error = frames.CLIENT_FRAMES.error(exc, payload)
                    if error.fatal:
                        raise error from None
                    self.reject(error)
                except CommServerError as exc:
                    if exc.fatal:
                        raise
                    self.reject(exc)
                if self.closing:
                    break
        finally:
            if self._due:
                due, self._due = self._due, set()
                self.world.deliver(due)

    def _on_send(self, frame: frames.Send) -> None:
        # The sender is always this connection's name: any 'from' key was ignored.
        if self.bucket is not None and not self.bucket.take():
            self.host.count("messages.rate_limited")
            raise RateLimitedError(f"more than {self.config.rate_limit} messages per second")
        to, group, content = frame.to, frame.group, frame.content
        if group is not None and to is None:
            kind, to = MULTICAST, check_name(group, "group", self.config.max_name_length)
        elif to is None or group is not None:
            raise invalid("a send needs exactly one of 'to' (a robot or 'broadcast') and 'group'")
        else:
            kind = BROADCAST if to == BROADCAST_ADDRESS else P2P
        if len(content) > self.max_content:
            raise invalid(
                f"'content' is {len(content)} bytes; at most {self.max_content} fit"
                " in a deliver frame"
            )
        try:  # frames.check_content, inline: a call less per send
            decode_content(content)
        except (msgspec.MsgspecError, RecursionError) as exc:
            raise frames.content_error(exc) from None
        world = self.world
        result = world.core.send(self._name, kind, to, content)
        events = world.events
        if events is not None and events.active:  # live flashes and drops
            events.sent(self._name, kind, to, result)
        if due := result.due_now:
            self._due.update(due)

    def _on_other(self, frame: frames.ClientFrame) -> None:
        """join, leave, ping, get_tx_queue and bye (a second hello is refused)."""
        assert self.name is not None
        if isinstance(frame, frames.Join):
            self.world.core.add_to_group(frame.group, self.name)
            self.send({"type": "joined", "group": frame.group})
        elif isinstance(frame, frames.Leave):
            self.world.core.remove_from_group(frame.group, self.name)
            self.send({"type": "left", "group": frame.group})
        elif isinstance(frame, frames.Ping):
            self.send({"type": "pong", "id": frame.id})
        elif isinstance(frame, frames.GetTxQueue):
            view = self.world.core.get_tx_queue(self.name)
            del view["name"]
            self.send({"type": "tx_queue", **view})
        elif isinstance(frame, frames.Bye):
            self.closing = True
        elif isinstance(frame, frames.Hello):
            raise invalid("hello was already received")

    def on_space(self) -> None:
        """The outbox drained: hand out copies that were waiting for room."""
        self._end_slow_episode()
        if self.name is not None and not self.closing and self.world.robots.get(self.name) is self:
            self.world.deliver([self.name])

    def _end_slow_episode(self) -> None:
        self.slow_episode = False
        if self.slow_timer is not None:
            self.slow_timer.cancel()
            self.slow_timer = None

    def on_close(self) -> None:
        """Mark the robot disconnected; its record and queue stay for a resume."""
        self._end_slow_episode()
        if self.name is not None and self.world.robots.get(self.name) is self:
            del self.world.robots[self.name]
            if self.world.events is not None:
                self.world.events.robot(self.name, connected=False)
            if self.world.core.is_robot_exist(self.name):
                self.world.core.disconnect(self.name)
