"""A live server on its own thread and event loop, driven by plain blocking sockets.

Hypothesis drives synchronous tests; this lets each generated input hit a real
server over TCP while the test stays synchronous.
"""

from __future__ import annotations

import asyncio
import socket
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import msgpack

from commserver.protocol.codec import pack
from commserver.protocol.framing import HEADER, encode_frame
from commserver.server import CommServer
from tests.server.harness import make_config

WAIT = 5.0


class ServerThread:
    """CommServer running in a background thread."""

    def __init__(self, **overrides: Any) -> None:
        self.server = CommServer(make_config(**overrides))
        self.loop = asyncio.new_event_loop()
        self.started = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        asyncio.set_event_loop(self.loop)
        self.loop.run_until_complete(self.server.start())
        self.started.set()
        self.loop.run_forever()

    def __enter__(self) -> ServerThread:
        self.thread.start()
        assert self.started.wait(WAIT)
        return self

    def __exit__(self, *exc: object) -> None:
        asyncio.run_coroutine_threadsafe(self.server.close(), self.loop).result(WAIT * 4)
        self.loop.call_soon_threadsafe(self.loop.stop)
        self.thread.join(WAIT)
        self.loop.close()

    def call(self, fn: Any, *args: Any) -> Any:
        """Run a plain function on the server's loop (where the core lives)."""

        async def run() -> Any:
            return fn(*args)

        return asyncio.run_coroutine_threadsafe(run(), self.loop).result(WAIT)

    def port(self, endpoint: str) -> int:
        return self.server.ports[endpoint]


class Conn:
    """A blocking framed connection."""

    def __init__(self, port: int) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=WAIT)
        self.buffer = b""

    def send(self, frame: dict[str, Any]) -> None:
        self.sock.sendall(encode_frame(pack(frame)))

    def recv(self) -> dict[str, Any]:
        while True:
            if len(self.buffer) >= 4:
                (length,) = HEADER.unpack_from(self.buffer)
                if len(self.buffer) >= 4 + length:
                    payload, self.buffer = self.buffer[4 : 4 + length], self.buffer[4 + length :]
                    frame: dict[str, Any] = msgpack.unpackb(payload)
                    return frame
            chunk = self.sock.recv(65536)
            if not chunk:
                raise ConnectionError("closed")
            self.buffer += chunk

    def recv_type(self, kind: str) -> dict[str, Any]:
        while (frame := self.recv())["type"] != kind:
            pass
        return frame

    def close(self) -> None:
        self.sock.close()


@contextmanager
def robot(port: int, name: str, **hello: Any) -> Iterator[Conn]:
    conn = Conn(port)
    conn.send({"type": "hello", "name": name, "comm_type": 7, **hello})
    assert conn.recv()["type"] == "welcome"
    try:
        yield conn
    finally:
        conn.close()


def request(port: int, op: str, **args: Any) -> Any:
    conn = Conn(port)
    try:
        conn.send({"type": "hello"})
        conn.recv()
        conn.send({"type": "request", "id": 1, "op": op, "args": args})
        response = conn.recv()
        assert response["ok"], response
        return response["result"]
    finally:
        conn.close()


def identities_hold(stats: dict[str, Any]) -> bool:
    m, c = stats["messages"], stats["copies"]
    messages_ok: bool = m["accepted"] == m["fanned_out"] + sum(m["rejected"].values())
    copies_ok: bool = c["created"] == c["delivered"] + c["pending"] + sum(c["dropped"].values())
    return messages_ok and copies_ok


def exchange(port: int, sender: Conn, receiver: Conn, receiver_name: str, content: Any) -> Any:
    """One p2p message from sender to receiver; returns what the receiver got."""
    sender.send({"type": "send", "to": receiver_name, "content": content})
    return receiver.recv_type("deliver")["content"]


def send_raw_and_wait_close(port: int, data: bytes) -> None:
    """Send bytes, half-close, and read until the server closes: it handled them all."""
    sock = socket.create_connection(("127.0.0.1", port), timeout=WAIT)
    try:
        sock.sendall(data)
        sock.shutdown(socket.SHUT_WR)
        while sock.recv(65536):
            pass
    except (ConnectionResetError, BrokenPipeError):
        pass  # the server may cut a connection that sent garbage: that is allowed
    finally:
        sock.close()
