"""The robot endpoint: register (or resume), send, join and leave groups, get deliveries.

The thesis's SendHandler (this connection's reader) feeds the core; its
ReceiveHandler (the writer task) drains this robot's outbox.
"""

from __future__ import annotations

import asyncio
import time
from typing import Any

import structlog

from commserver.core import BROADCAST_ADDRESS, Kind
from commserver.core.validate import check_name
from commserver.exceptions import InvalidArgumentError, ProtocolError, RateLimitedError
from commserver.protocol import robot as frames
from commserver.server.connection import Session

log = structlog.get_logger("commserver")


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
    """One robot's connection."""

    endpoint = "robot"
    client_frames = frames.CLIENT_FRAMES

    name: str | None = None
    step_markers = False
    radio_metadata = False
    bucket: TokenBucket | None = None
    # The slow-consumer grace of the current episode (armed when the outbox first
    # refuses a copy); cancelled when it drains, so no earlier episode's timer fires.
    slow_timer: asyncio.TimerHandle | None = None

    def __init__(self, *args: Any) -> None:
        super().__init__(*args)
        self._due: set[str] = set()  # receivers to deliver to once this read is handled

    async def on_hello(self, frame: Any) -> None:
        """Register or resume the robot named in hello (a fatal error refuses it)."""
        self.check_token(self.config.robot_token, frame.token)
        core = self.server.core
        try:
            resumed = core.register(frame.name, frame.comm_type)
        except InvalidArgumentError as exc:  # the hello's own fields: reported as its code
            raise ProtocolError(f"bad hello: {exc.message}", code="bad_hello") from exc
        self.name, self.step_markers = frame.name, frame.step_markers
        if frame.radio_metadata:
            self.radio_metadata = True
            core.enable_metadata()
        self.bucket = (
            TokenBucket(self.config.rate_limit, self.config.rate_burst)
            if self.config.rate_limit
            else None
        )
        self.server.robots[frame.name] = self
        log.info("registered", name=frame.name, comm_type=frame.comm_type, resumed=resumed)
        self.send(
            {
                "type": "welcome",
                "name": frame.name,
                "comm_type": frame.comm_type,
                "tick": core.tick,
                "resumed": resumed,
            }
        )
        self.server.deliver([frame.name])

    def on_frame(self, frame: Any) -> None:
        """Dispatch send, join, leave, ping and bye."""
        assert self.name is not None
        if isinstance(frame, frames.Send):
            self._send(self.name, frame)
        elif isinstance(frame, frames.Join):
            self.server.core.add_to_group(frame.group, self.name)
            self.send({"type": "joined", "group": frame.group})
        elif isinstance(frame, frames.Leave):
            self.server.core.remove_from_group(frame.group, self.name)
            self.send({"type": "left", "group": frame.group})
        elif isinstance(frame, frames.Ping):
            self.send({"type": "pong", "id": frame.id})
        elif isinstance(frame, frames.Bye):
            self.closing = True

    def _send(self, name: str, frame: frames.Send) -> None:
        # The sender is always this connection's name: any 'from' key was ignored.
        if self.bucket is not None and not self.bucket.take():
            self.server.counters["messages.rate_limited"] += 1
            raise RateLimitedError(f"more than {self.config.rate_limit} messages per second")
        if frame.group is not None:
            kind, to = Kind.MULTICAST, check_name(frame.group, "group", self.config.max_name_length)
        elif frame.to == BROADCAST_ADDRESS:
            kind, to = Kind.BROADCAST, BROADCAST_ADDRESS
        else:
            assert frame.to is not None
            kind, to = Kind.P2P, frame.to
        result = self.server.core.send(name, kind, to, frame.content)
        if result.due_now:
            self._due.update(result.due_now)

    def after_batch(self) -> None:
        """Deliver, in one go, the copies this read's messages made due at once."""
        if self._due:
            due, self._due = self._due, set()
            self.server.deliver(due)

    def on_space(self) -> None:
        """The outbox drained: hand out copies that were waiting for room."""
        self._end_slow_episode()
        if self.name is not None and not self.closing and self.server.robots.get(self.name) is self:
            self.server.deliver([self.name])

    def _end_slow_episode(self) -> None:
        if self.slow_timer is not None:
            self.slow_timer.cancel()
            self.slow_timer = None

    def on_close(self) -> None:
        """Mark the robot disconnected; its record and queue stay for a resume."""
        self._end_slow_episode()
        if self.name is not None and self.server.robots.get(self.name) is self:
            del self.server.robots[self.name]
            if self.server.core.is_robot_exist(self.name):
                self.server.core.disconnect(self.name)
