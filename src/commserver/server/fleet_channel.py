"""The channel between a fleet's front and one worker: msgpack messages of any size, each
with at most one file descriptor, over a Unix SOCK_STREAM socket pair.

A stream, not SOCK_SEQPACKET: a datagram is bounded by the socket's buffer (``sendmsg``
fails with EMSGSIZE near 200 KB), while a legal ``create_world`` radio table or a
``list_worlds`` answer can be any size.  Each message is a 4-byte big-endian length and
that many bytes of msgpack.  A message that carries a descriptor says so (``"fd": true``)
and the descriptor travels as SCM_RIGHTS with its first bytes; the kernel keeps
descriptors in the order they were sent, so the reader pairs them first in, first out.

Writes never block the event loop: ``send`` queues the message and one task writes the
queue in order as the socket takes it (both ends may be sending large messages to each
other at once, so a blocking write could deadlock the pair).
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import socket
import struct
from collections import deque
from collections.abc import Callable
from typing import Any

import msgpack

LENGTH = struct.Struct(">I")  # a message's length prefix
READ_SIZE = 1 << 18  # bytes per read
MAX_FDS = 8  # descriptors one read can carry (the kernel stops a read after each send's)
ASK_WAIT = 30.0  # seconds a worker waits for its front's answer to a world op
TIMEOUT_CODE = "fleet_timeout"  # a non-fatal answer: the other side of the channel is stuck

Handler = Callable[[dict[str, Any], socket.socket | None], None]


def encode(message: dict[str, Any]) -> bytes:
    """One message with its length prefix."""
    body: bytes = msgpack.packb(message)
    return LENGTH.pack(len(body)) + body


def read_first(sock: socket.socket) -> dict[str, Any]:
    """The first message, read blocking and exactly (nothing after it is consumed): how a
    worker gets its settings before its event loop starts.  EOFError if the pair closes."""
    (length,) = LENGTH.unpack(_read_exactly(sock, LENGTH.size))
    message: dict[str, Any] = msgpack.unpackb(_read_exactly(sock, length))
    return message


def _read_exactly(sock: socket.socket, size: int) -> bytes:
    data = bytearray()
    while len(data) < size:
        chunk = sock.recv(size - len(data))
        if not chunk:
            raise EOFError("the fleet channel closed before its first message")
        data += chunk
    return bytes(data)


class Channel:
    """One end of the pair: ``send`` queues, ``handler`` gets each message as it arrives,
    ``closed`` is set at the end of the stream (or when a write fails)."""

    def __init__(self, sock: socket.socket, handler: Handler) -> None:
        self.sock, self.handler = sock, handler
        sock.setblocking(False)
        self.closed = asyncio.Event()
        self._buffer = bytearray()
        self._fds: deque[int] = deque()  # received, not yet paired with their message
        self._out: deque[tuple[bytes, int | None]] = deque()
        self._wake = asyncio.Event()
        self._writer: asyncio.Task[None] | None = None

    def start(self) -> None:
        """Start reading and writing (on the running loop)."""
        asyncio.get_running_loop().add_reader(self.sock.fileno(), self._readable)
        self._writer = asyncio.create_task(self._write_loop())

    def send(self, message: dict[str, Any], fd: int | None = None) -> None:
        """Queue one message, with a descriptor to hand over (duplicated here, so the
        caller may close its own at once).  OSError once the channel is closed."""
        if self.closed.is_set():
            raise BrokenPipeError("the fleet channel is closed")
        if fd is not None:
            message = {**message, "fd": True}
            fd = os.dup(fd)
        self._out.append((encode(message), fd))
        self._wake.set()

    async def close(self) -> None:
        """Stop reading and writing, close the socket and every descriptor still held."""
        self._end()
        if self._writer is not None:
            self._writer.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._writer
        self._drop_queued()
        self.sock.close()

    # --- reading -------------------------------------------------------------------
    def _readable(self) -> None:
        while not self.closed.is_set():
            try:
                data, fds, _flags, _addr = socket.recv_fds(self.sock, READ_SIZE, MAX_FDS)
            except BlockingIOError:
                return
            except OSError:
                data, fds = b"", []
            self._fds.extend(fds)
            if not data:
                self._end()
                return
            self._buffer += data
            self._dispatch()

    def _dispatch(self) -> None:
        buffer = self._buffer
        while len(buffer) >= LENGTH.size:
            (length,) = LENGTH.unpack_from(buffer)
            end = LENGTH.size + length
            if len(buffer) < end:
                return
            message: dict[str, Any] = msgpack.unpackb(bytes(buffer[LENGTH.size : end]))
            del buffer[:end]
            sock = None
            if message.pop("fd", False) and self._fds:
                sock = socket.socket(fileno=self._fds.popleft())
            self.handler(message, sock)

    def _end(self) -> None:
        if self.closed.is_set():
            return
        self.closed.set()
        self._wake.set()
        with contextlib.suppress(OSError, ValueError, RuntimeError):
            asyncio.get_running_loop().remove_reader(self.sock.fileno())
        while self._fds:
            os.close(self._fds.popleft())

    # --- writing -------------------------------------------------------------------
    async def _write_loop(self) -> None:
        while not self.closed.is_set():
            if not self._out:
                self._wake.clear()
                await self._wake.wait()
                continue
            data, fd = self._out.popleft()
            try:
                await self._write(data, fd)
            except OSError:
                self._end()  # the peer is gone: the reader sees the end too
            finally:
                if fd is not None:
                    os.close(fd)
        self._drop_queued()

    async def _write(self, data: bytes, fd: int | None) -> None:
        view, fds = memoryview(data), [] if fd is None else [fd]
        while view:
            try:
                sent = socket.send_fds(self.sock, [view], fds) if fds else self.sock.send(view)
            except BlockingIOError:
                await self._writable()
                continue
            fds, view = [], view[sent:]  # the descriptor went with the first bytes

    async def _writable(self) -> None:
        loop, fileno = asyncio.get_running_loop(), self.sock.fileno()
        ready: asyncio.Future[None] = loop.create_future()

        def wake() -> None:
            if not ready.done():
                ready.set_result(None)

        loop.add_writer(fileno, wake)
        try:
            await ready
        finally:
            loop.remove_writer(fileno)

    def _drop_queued(self) -> None:
        while self._out:
            _data, fd = self._out.popleft()
            if fd is not None:
                os.close(fd)
