"""Blocking connections to the three endpoints, for code that runs no event loop.

The adapters step a simulator synchronously, so they speak the protocol over plain
blocking sockets with the same sans-I/O framing and codec the server uses
(commserver.protocol): no asyncio, no threads.  Errors are the Python client's:
``ServerReplyError`` carrying the server's code.
"""

from __future__ import annotations

import socket
from collections import deque
from collections.abc import Mapping, Sequence
from typing import Any

from commserver.exceptions import ProtocolError, ServerReplyError
from commserver.protocol.codec import pack, unpack
from commserver.protocol.framing import FrameDecoder, encode_frame

TIMEOUT = 30.0  # seconds a blocking read may wait before the connection counts as dead


class Link:
    """One framed connection: send frames, read the next frame (blocking)."""

    def __init__(self, host: str, port: int, hello: dict[str, Any], timeout: float) -> None:
        self._sock = socket.create_connection((host, port), timeout=timeout)
        self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._decoder = FrameDecoder()
        self._frames: deque[dict[str, Any]] = deque()
        self.send(hello)
        try:
            self.welcome = self.expect("welcome")
        except BaseException:
            self.close()
            raise

    def send(self, frame: Mapping[str, Any]) -> None:
        """Write one frame (blocks until the kernel took it)."""
        self._sock.sendall(encode_frame(pack(dict(frame))))

    def next_frame(self) -> dict[str, Any]:
        """The next frame from the server, decoded; raises when the connection ended."""
        while not self._frames:
            try:
                data = self._sock.recv(1 << 16)
            except TimeoutError:
                raise ServerReplyError("timeout", "the server did not answer in time") from None
            if not data:
                raise ServerReplyError("connection_closed", "the server closed the connection")
            self._decoder.receive_data(data)
            self._frames.extend(unpack(p) for p in self._decoder.frames_received())
        return self._frames.popleft()

    def expect(self, kind: str) -> dict[str, Any]:
        """The next frame, which must be ``kind``; an error frame is raised."""
        frame = self.next_frame()
        raise_error(frame)
        if frame["type"] != kind:
            raise ProtocolError(f"expected {kind}, the server sent {frame['type']}")
        return frame

    def close(self) -> None:
        """Close the socket (idempotent)."""
        self._sock.close()


def raise_error(frame: Mapping[str, Any]) -> None:
    """An error frame as ServerReplyError."""
    if frame["type"] == "error":
        raise ServerReplyError(str(frame.get("code")), str(frame.get("message")))


def hello(token: str | None, world: str | None, **fields: Any) -> dict[str, Any]:
    """A hello frame with only the fields that are set."""
    frame: dict[str, Any] = {"type": "hello", **fields}
    if token is not None:
        frame["token"] = token
    if world is not None:
        frame["world"] = world
    return frame


class Robot(Link):
    """A robot: sends go out at once; deliveries and markers are read on demand."""

    def __init__(self, host: str, port: int, name: str, *, world: str | None = None,
                 token: str | None = None, radio_metadata: bool = False,
                 timeout: float = TIMEOUT) -> None:  # fmt: skip
        frame = hello(token, world, name=name, comm_type=7, step_markers=True)
        if radio_metadata:
            frame["radio_metadata"] = True
        self.name = name
        self.inbox: list[dict[str, Any]] = []  # deliveries read while waiting for a reply
        self._ping = 0
        super().__init__(host, port, frame, timeout)

    def send_to(self, to: str, content: Any) -> None:
        """Point-to-point to a robot, or ``"broadcast"``."""
        self.send({"type": "send", "to": to, "content": content})

    def multicast(self, group: str, content: Any) -> None:
        """To every member of a group."""
        self.send({"type": "send", "group": group, "content": content})

    def start_ping(self) -> int:
        """Send a ping (the server answers once it handled every earlier frame)."""
        self._ping += 1
        self.send({"type": "ping", "id": self._ping})
        return self._ping

    def until_pong(self, ping: int) -> None:
        """Read up to the pong of ``ping``; deliveries on the way go to the inbox."""
        while True:
            frame = self._next_event()
            if frame["type"] == "pong" and frame.get("id") == ping:
                return

    def until_tick(self, tick: int) -> list[dict[str, Any]]:
        """The deliveries before the step marker of ``tick`` (or a later one), with those
        read earlier; the inbox is emptied."""
        while True:
            frame = self._next_event()
            if frame["type"] == "tick" and frame["tick"] >= tick:
                got, self.inbox = self.inbox, []
                return got

    def _next_event(self) -> dict[str, Any]:
        frame = self.next_frame()
        raise_error(frame)
        if frame["type"] == "deliver":
            self.inbox.append(frame)
        return frame


class Environment(Link):
    """The environment: ticks and geometry, each answered before it returns."""

    def __init__(self, host: str, port: int, *, world: str | None = None,
                 token: str | None = None, timeout: float = TIMEOUT) -> None:  # fmt: skip
        super().__init__(host, port, hello(token, world), timeout)
        self.tick_now: int = int(self.welcome["tick"])

    def tick(self, positions: Mapping[str, Sequence[float]] | None = None) -> dict[str, Any]:
        """Advance the clock by one; returns the tick_ack."""
        self.start_tick(positions)
        return self.finish_tick()

    def start_tick(self, positions: Mapping[str, Sequence[float]] | None = None) -> None:
        """Send the next tick without waiting (``finish_tick`` reads its ack), so the
        ticks of many worlds are in flight together."""
        frame: dict[str, Any] = {"type": "tick", "tick": self.tick_now + 1}
        if positions:
            frame["positions"] = {name: [float(v) for v in p] for name, p in positions.items()}
        self.send(frame)

    def finish_tick(self) -> dict[str, Any]:
        """The ack of the tick ``start_tick`` sent."""
        ack = self.expect("tick_ack")
        self.tick_now += 1
        return ack

    def update(self, positions: Mapping[str, Sequence[float]]) -> None:
        """Geometry only; returns once applied."""
        frame = {
            "type": "update",
            "positions": {n: [float(v) for v in p] for n, p in positions.items()},
        }
        self.send(frame)
        self.expect("update_ack")


class Control(Link):
    """A control panel: ``request(op, **args)`` returns the result or raises."""

    def __init__(self, host: str, port: int, *, world: str | None = None,
                 token: str | None = None, timeout: float = TIMEOUT) -> None:  # fmt: skip
        super().__init__(host, port, hello(token, world), timeout)
        self._id = 0

    def request(self, op: str, **args: Any) -> Any:
        """Run one op; a failed op raises ServerReplyError with the response's code."""
        self._id += 1
        self.send({"type": "request", "id": self._id, "op": op, "args": args})
        while True:
            frame = self.next_frame()
            raise_error(frame)
            if frame["type"] == "response" and frame.get("id") == self._id:
                break
        if not frame.get("ok"):
            error = frame.get("error") or {}
            raise ServerReplyError(str(error.get("code")), str(error.get("message")))
        return frame.get("result")
