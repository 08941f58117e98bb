"""A reference driver for ``Connection`` in tests: no sockets, no asyncio.

It performs every request at once against a real core (``CommSystem``), appends what
the connection sends and what deliveries put in its "outbox" to ``wire``, and
decodes ``wire`` back into frame maps.  A ``Hub`` holds several robots of one world,
so a send from one is delivered to another as the server would.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import msgpack

from commserver.core import CommSystem, Kind, SendResult
from commserver.exceptions import CommServerError, ProtocolError
from commserver.protocol.codec import pack
from commserver.protocol.connection import (
    Attach,
    Bind,
    Connection,
    Deliver,
    Limits,
    Request,
    RunOp,
    RunTick,
)
from commserver.protocol.endpoints import (
    ControlConnection,
    EnvironmentConnection,
    RobotConnection,
)
from commserver.protocol.framing import FrameDecoder, encode_frame
from commserver.protocol.robot import SharedFrames, encode_delivers


class Clock:
    """An injected clock the test moves by hand."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


@dataclass
class Events:
    """The world's live events, as the robot endpoint sees them (recorded)."""

    active: bool = False
    sends: list[tuple[str, Kind, str]] = field(default_factory=list)

    def sent(self, sender: str, kind: Kind, to: str, result: SendResult) -> None:
        self.sends.append((sender, kind, to))


@dataclass
class World:
    """A bound world: a real core and recorded events."""

    core: CommSystem = field(default_factory=lambda: CommSystem(1))
    events: Events = field(default_factory=Events)
    name: str = "default"


class Hub:
    """One world and the drivers bound to it."""

    def __init__(self, *, token: str | None = None) -> None:
        self.world = World()
        self.token = token
        self.robots: dict[str, Driver] = {}
        self.environment: Driver | None = None
        self.counters: Counter[str] = Counter()
        self.clock = Clock()
        self.ops: dict[str, Callable[[dict[str, Any]], object]] = {}
        self.ticks: list[int] = []

    def connect(self, endpoint: str, limits: Limits | None = None) -> Driver:
        cls = {"robot": RobotConnection, "environment": EnvironmentConnection}.get(
            endpoint, ControlConnection
        )
        conn = cls(limits or Limits(), clock=self.clock, count=self.count)
        return Driver(self, conn)

    def count(self, key: str) -> None:
        self.counters[key] += 1

    def deliver(self, names: Iterable[str]) -> int:
        shared: SharedFrames = {}
        total, core = 0, self.world.core
        for name in names:
            driver = self.robots.get(name)
            if driver is None or not core.is_connected(name) or driver.conn.sealed:
                continue
            copies = core.peek_due(name, 1000)
            driver.wire.extend(encode_delivers(copies, shared))
            core.take_due(name, len(copies))
            total += len(copies)
        return total


class Driver:
    """Feeds one connection and performs its requests at once."""

    def __init__(self, hub: Hub, conn: Connection) -> None:
        self.hub, self.conn = hub, conn
        self.wire: list[bytes] = []
        self.performed: list[Request] = []
        self.hold = False  # leave requests pending (the test completes them)

    def feed(self, data: bytes) -> None:
        self.conn.receive_data(data)
        self.pump()

    def frames(self, *frames: dict[str, Any]) -> None:
        self.feed(b"".join(encode_frame(pack(f)) for f in frames))

    def eof(self) -> None:
        self.conn.receive_eof()
        self.pump()

    def pump(self) -> None:
        self.wire.extend(self.conn.data_to_send())
        while not self.hold and (request := self.conn.pending_request) is not None:
            self.performed.append(request)
            try:
                result, error = self.perform(request), None
            except CommServerError as exc:
                result, error = None, exc
            self.conn.complete(request.id, result, error)
            self.wire.extend(self.conn.data_to_send())

    def perform(self, request: Request) -> object:
        hub = self.hub
        if isinstance(request, Bind):
            if hub.token is not None and request.token != hub.token:
                message = f"a valid {request.endpoint} token is required"
                raise ProtocolError(message, code="unauthorized")
            return hub.world
        if isinstance(request, Attach):
            if request.name is not None:
                hub.robots[request.name] = self
                return True
            if hub.environment is not None:
                return False
            hub.environment = self
            return True
        if isinstance(request, Deliver):
            return hub.deliver(request.names)
        if isinstance(request, RunTick):
            hub.ticks.append(request.tick)
            hub.deliver(hub.world.core.advance(request.tick))
            return 0
        if isinstance(request, RunOp):
            return hub.ops[request.op](request.args)
        raise AssertionError(request)

    def read(self) -> list[dict[str, Any]]:
        """Every frame on the wire so far, decoded (and the wire emptied)."""
        decoder = FrameDecoder()
        decoder.receive_data(b"".join(self.wire))
        self.wire.clear()
        assert not decoder.buffered
        return [msgpack.unpackb(p, raw=False) for p in decoder.frames_received()]


def frame(**fields: Any) -> bytes:
    """One encoded frame."""
    return encode_frame(pack(fields))
