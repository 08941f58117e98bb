"""Blocking framed-msgpack connections to the three TCP endpoints, and what came back.

Each input on an open session is followed by a *barrier*, a frame whose answer is
known (a robot ping, a control request, an unknown environment frame type with a
marker): everything read before the barrier's answer is the input's answer.  A
connection is reused until the server closes it.
"""

from __future__ import annotations

import contextlib
import itertools
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import msgpack

from commserver.protocol.codec import pack
from commserver.protocol.framing import FrameDecoder, encode_frame

ANSWER_TIMEOUT = 10.0  # seconds without the barrier's answer: the server hangs
SERVER_MAX_FRAME = 16 << 20  # larger than anything the server may send

Frame = dict[Any, Any]


@dataclass
class Answer:
    """What the server sent back to one input, and how the exchange ended."""

    frames: list[Frame] = field(default_factory=list)
    closed: bool = False  # the server closed the connection
    reset: bool = False  # ... with a reset
    timed_out: bool = False  # neither the barrier's answer nor a close came in time
    undecodable: int = 0  # frames from the server that were not msgpack maps


@dataclass(frozen=True)
class Barrier:
    """A frame with a known answer, built from a serial number."""

    make: Callable[[int], Frame]
    answers: Callable[[Frame, int], bool]


def _robot_barrier() -> Barrier:
    return Barrier(
        lambda n: {"type": "ping", "id": n},
        lambda f, n: f.get("type") == "pong" and f.get("id") == n,
    )


def _control_barrier() -> Barrier:
    return Barrier(
        lambda n: {"type": "request", "id": f"barrier-{n}", "op": "get_system"},
        lambda f, n: f.get("type") == "response" and f.get("id") == f"barrier-{n}",
    )


def _environment_barrier() -> Barrier:
    # The environment's frames carry no id; an unknown type is refused (non-fatal)
    # with an error that quotes it.
    return Barrier(
        lambda n: {"type": f"barrier-{n}"},
        lambda f, n: f.get("type") == "error" and f"barrier-{n}" in str(f.get("message")),
    )


BARRIERS: dict[str, Callable[[], Barrier]] = {
    "robot": _robot_barrier,
    "environment": _environment_barrier,
    "control": _control_barrier,
}


class Conn:
    """One blocking connection that reads framed msgpack maps."""

    def __init__(self, port: int, timeout: float = ANSWER_TIMEOUT) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=timeout)
        self.decoder = FrameDecoder(SERVER_MAX_FRAME)
        self.pending: list[bytes] = []
        self.sent = bytearray()  # what this connection sent (the replay of a finding)
        self.open = True

    def send(self, data: bytes) -> bool:
        """Write bytes; False if the server had already closed the connection."""
        self.sent += data[: max(0, (1 << 20) - len(self.sent))]
        try:
            self.sock.sendall(data)
        except (BrokenPipeError, ConnectionResetError):
            self.open = False
            return False
        return True

    def send_frame(self, frame: Frame) -> bool:
        """Write one frame."""
        return self.send(encode_frame(pack(frame)))

    def read_until(self, done: Callable[[Frame], bool], answer: Answer, timeout: float) -> None:
        """Read frames into ``answer`` until ``done`` says so, EOF, or ``timeout``."""
        deadline = time.monotonic() + timeout
        while True:
            while self.pending:
                frame = _decode(self.pending.pop(0), answer)
                if frame is not None:
                    answer.frames.append(frame)
                    if done(frame):
                        return
            left = deadline - time.monotonic()
            if left <= 0:
                answer.timed_out = True
                return
            if not self._receive(answer, left):
                return

    def _receive(self, answer: Answer, timeout: float) -> bool:
        self.sock.settimeout(timeout)
        try:
            data = self.sock.recv(1 << 16)
        except TimeoutError:
            return True  # the loop sees the deadline
        except ConnectionResetError:
            data, answer.reset = b"", True
        if not data:
            answer.closed, self.open = True, False
            return False
        self.decoder.receive_data(data)
        self.pending += self.decoder.frames_received()
        return True

    def close(self) -> None:
        self.open = False
        self.sock.close()


def _decode(payload: bytes, answer: Answer) -> Frame | None:
    try:
        # Arrays as tuples: content may carry an array as a map key, valid msgpack that
        # a Python dict can only hold as a tuple.
        frame = msgpack.unpackb(payload, raw=False, strict_map_key=False, use_list=False)
    except (ValueError, TypeError, msgpack.UnpackException):  # counted, never fatal here
        frame = None
    if not isinstance(frame, dict):
        answer.undecodable += 1
        return None
    return frame


class Session:
    """The reusable session of one endpoint: reconnects (with a valid hello) on demand."""

    _serial = itertools.count()

    def __init__(self, endpoint: str, port: int) -> None:
        self.endpoint = endpoint
        self.port = port
        self.barrier = BARRIERS[endpoint]()
        self.conn: Conn | None = None
        self.connections = 0

    def hello(self, name: str) -> Frame:
        """The session's own valid hello (``name`` is the robot's)."""
        if self.endpoint == "robot":
            return {"type": "hello", "name": name, "comm_type": 7}
        return {"type": "hello"}

    def connect(self, name: str) -> Conn | None:
        """A fresh connection past its hello, or None if the server refused it."""
        conn = self.open_conn()
        answer = Answer()
        conn.send_frame(self.hello(name))
        conn.read_until(lambda f: True, answer, ANSWER_TIMEOUT)
        if not answer.frames or answer.frames[0].get("type") != "welcome":
            conn.close()
            return None
        return conn

    def open_conn(self) -> Conn:
        self.connections += 1
        return Conn(self.port)

    def exchange(self, conn: Conn, data: bytes) -> Answer:
        """Send ``data`` then the barrier; read until the barrier's answer or a close."""
        serial = next(self._serial)
        answer = Answer()
        if conn.send(data) and conn.send_frame(self.barrier.make(serial)):
            conn.read_until(lambda f: self.barrier.answers(f, serial), answer, ANSWER_TIMEOUT)
        else:
            conn.read_until(lambda f: False, answer, ANSWER_TIMEOUT)
        return answer

    def raw(self, data: bytes) -> tuple[Answer, Conn]:
        """Bytes on a fresh connection, then half-close and read until the server closes."""
        conn = self.open_conn()
        answer = Answer()
        if conn.send(data):
            with contextlib.suppress(OSError):  # already reset by the server: read the rest
                conn.sock.shutdown(socket.SHUT_WR)
        conn.read_until(lambda f: False, answer, ANSWER_TIMEOUT)
        conn.close()
        return answer, conn
