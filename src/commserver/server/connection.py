"""One client connection: a reader loop feeding a handler, a writer task draining an outbox.

Errors are split by fault.  Deliberate ones (CommServerError): a warning, an error
frame, and the connection closed if ``fatal`` or raised during the handshake.  Ours
(anything else): the traceback in our log, ``internal_error`` with no detail to the
peer, the connection closed.

Closing from our side (a fatal error, ``kick``) sends one final error frame and seals
the outbox behind it: nothing else is ever sent.  A reader waiting for bytes is woken
by cancelling its read (and taking the cancellation back), never by feeding the
StreamReader an EOF: the socket is still being read, and asyncio would then fail in
``data_received``.  The close lingers: our FIN goes out after the frame, and what
the peer still sends is read and discarded until it closes or falls silent, so the
kernel never answers unread input with a reset that would destroy the frame on its
way to a peer that reads.
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import socket
from collections.abc import AsyncIterator, Awaitable
from typing import TYPE_CHECKING, Any, ClassVar

import structlog
from pydantic import TypeAdapter
from structlog.contextvars import bound_contextvars

from commserver.exceptions import CommServerError, ProtocolError, UnknownWorldError
from commserver.protocol.codec import pack, unpack, validate
from commserver.protocol.common import error_frame
from commserver.protocol.framing import FrameDecoder, encode_frame
from commserver.server.outbox import Outbox
from commserver.server.trust import token_refusal

if TYPE_CHECKING:
    from commserver.server.host import Host
    from commserver.server.worlds import World

log = structlog.get_logger("commserver")
READ_CHUNK = 65536
CLOSE_TIMEOUT = 1.0  # seconds to flush a closing connection's last frames
LINGER_IDLE = 0.05  # seconds of silence after our FIN: the peer has nothing in flight
_conn_ids = itertools.count(1)


class Session:
    """Base of the three endpoints' connections."""

    endpoint: ClassVar[str]
    client_frames: ClassVar[TypeAdapter[Any]]

    def __init__(
        self, host: Host, reader: asyncio.StreamReader, writer: asyncio.StreamWriter
    ) -> None:
        self.host = host
        self.config = host.config
        self.world: World = host.world()  # the default world, until hello names another
        self.reader = reader
        self.writer = writer
        self.conn_id = next(_conn_ids)
        self.peer = _peer(writer)
        self.decoder = FrameDecoder(self.config.max_frame_bytes)
        self.outbox: Outbox = Outbox(
            writer, self.config.max_outbox_frames, self.config.max_outbox_bytes, self.on_space
        )
        self.closing = False
        self._frame_deadline: float | None = None  # loop time the frame in progress must end by
        self._task: asyncio.Task[Any] | None = None  # the task serving this connection
        self._reading = False  # it waits in _read: kick() may cancel that wait
        _keep_alive(writer)

    # --- to be provided by the endpoints -----------------------------------------
    async def on_hello(self, frame: Any) -> None:
        """Handle the first frame; any CommServerError refuses it and closes."""
        raise NotImplementedError

    def on_frame(self, frame: Any) -> Awaitable[None] | None:
        """Handle one later frame; return an awaitable only if it must wait for I/O.

        Synchronous on purpose: most frames (a robot's send) need no await, and a
        coroutine per frame is measurable on the hot path.
        """
        raise NotImplementedError

    def after_batch(self) -> None:
        """The frames of one read were handled (robots deliver what they made due)."""

    def on_close(self) -> None:
        """Release what the connection held (it is gone)."""

    def on_space(self) -> None:
        """The outbox drained; a connection with pending output may send more."""

    # --- the connection's life ---------------------------------------------------
    async def run(self) -> None:
        """Serve the connection until it closes, whatever the reason."""
        self._task = asyncio.current_task()
        writer_task = asyncio.create_task(self.outbox.run(), name=f"writer-{self.conn_id}")
        with bound_contextvars(conn_id=self.conn_id, endpoint=self.endpoint, peer=self.peer):
            log.info("connected")
            try:
                await self._serve()
            except CommServerError as exc:  # fatal, or a refusal during the handshake
                log.warning("protocol_error", code=exc.code, error=exc.message)
                self.host.count(f"errors.{exc.code}")
                self._send_final(exc.code, exc.message)
            except (ConnectionError, OSError) as exc:
                log.info("connection_lost", error=str(exc))
            except Exception:
                log.exception("internal_error")
                self.host.count("errors.internal_error")
                self._send_final("internal_error", "the server failed to handle a frame")
            finally:
                self.on_close()
                self.world.sessions.discard(self)
                await self._close(writer_task)
                log.info("disconnected")

    async def _serve(self) -> None:
        batches = self._batches()
        try:
            async with asyncio.timeout(self.config.handshake_timeout):
                first = await anext(batches, None)
        except TimeoutError:
            raise ProtocolError(
                "no hello within the handshake timeout", code="handshake_timeout"
            ) from None
        if first is None:
            return
        await self.on_hello(self._decode_hello(first[0]))
        await self._handle_batch(first[1:])
        async for batch in batches:
            await self._handle_batch(batch)

    async def _handle_batch(self, payloads: list[bytes]) -> None:
        """The frames of one read, then what they caused (deliveries) in one go."""
        try:
            for payload in payloads:
                pending = self._handle(payload)
                if pending is not None:
                    await pending
                if self.closing:
                    break
        finally:
            self.after_batch()

    def _decode_hello(self, payload: bytes) -> Any:
        try:
            frame = unpack(payload)
        except ProtocolError as exc:
            if exc.fatal:
                raise
            frame = {}  # a map without a string type: not a hello either
        if frame.get("type") != "hello":
            raise ProtocolError("the first frame must be hello", code="hello_required")
        try:
            return validate(self.client_frames, frame)
        except ProtocolError as exc:
            raise ProtocolError(exc.message, code="bad_hello") from exc

    def decode(self, payload: bytes) -> Any:
        """One later frame, unpacked and validated (an endpoint decoding in one pass by
        msgspec overrides this)."""
        return validate(self.client_frames, unpack(payload))

    def _handle(self, payload: bytes) -> Awaitable[None] | None:
        try:
            frame = self.decode(payload)
            if frame.type == "hello":
                raise ProtocolError(
                    "hello was already received", code="invalid_message", fatal=False
                )
            return self.on_frame(frame)
        except CommServerError as exc:
            if exc.fatal:
                raise
            self.reject(exc)
        return None

    def reject(self, exc: CommServerError) -> None:
        """The peer's non-fatal fault: a warning and an error frame; the session goes on."""
        log.warning("request_refused", code=exc.code, error=exc.message)
        self.host.count(f"errors.{exc.code}")
        self.send_error(exc.code, exc.message)

    async def _batches(self) -> AsyncIterator[list[bytes]]:
        """The complete frames of each read; ends at EOF or when closing."""
        while not self.closing:
            data = await self._read()
            if not data:
                if self.decoder.buffered:
                    log.warning("truncated_frame", buffered=self.decoder.buffered)
                return
            self.decoder.receive_data(data)
            if payloads := self.decoder.frames_received():
                self._frame_deadline = None  # any bytes left over start a new frame
                yield payloads

    async def _read(self) -> bytes:
        self._reading = True
        try:
            if not self.decoder.buffered:
                self._frame_deadline = None
                return await self.reader.read(READ_CHUNK)
            if self._frame_deadline is None:
                # A deadline from the frame's first read, not an idle timer: a peer that
                # trickles one byte at a time cannot hold a half frame open (slowloris).
                loop = asyncio.get_running_loop()
                self._frame_deadline = loop.time() + self.config.frame_timeout
            async with asyncio.timeout_at(self._frame_deadline):
                return await self.reader.read(READ_CHUNK)
        except TimeoutError:
            raise ProtocolError(
                "a frame was not completed within the frame timeout", code="frame_timeout"
            ) from None
        except asyncio.CancelledError:
            if self._kicked_out_of_read():
                return b""  # the reader loop ends as if at EOF
            raise
        finally:
            self._reading = False

    def _kicked_out_of_read(self) -> bool:
        # kick() cancelled the read: take that cancellation back.  Any other one (the
        # server's last resort at shutdown) is still pending and propagates.
        task = asyncio.current_task()
        return self.closing and task is not None and task.uncancel() == 0

    # --- output ------------------------------------------------------------------
    def send(self, frame: dict[str, Any]) -> None:
        """Queue a control frame (welcome, ack, error ...): never dropped for space."""
        self.outbox.put(encode_frame(pack(frame)), force=True)

    def send_error(self, code: str, message: str) -> None:
        """Queue an error frame."""
        self.send(error_frame(code, message))

    def bind_world(self, name: str | None) -> World:
        """Look the hello's world up once (fatal ``unknown_world`` if there is none)."""
        try:
            self.world = self.host.world(name)
        except UnknownWorldError as exc:  # fatal here: the connection has no world
            raise ProtocolError(exc.message, code=exc.code) from None
        self.world.sessions.add(self)
        return self.world

    def check_token(self, given: str | None) -> None:
        """The one token check (``trust.token_refusal``): a missing or wrong token, or a
        non-loopback control peer while no control token is set, is fatal ``unauthorized``."""
        peer = self.writer.get_extra_info("peername")
        refused = token_refusal(
            self.endpoint,
            self.host.token(self.endpoint),
            given,
            peer[0] if isinstance(peer, tuple) else None,
            trust_loopback=self.config.trust_loopback,
        )
        if refused is not None:
            raise ProtocolError(refused[1], code=refused[0])

    def kick(self, code: str, message: str) -> None:
        """Close this connection from the server's side with a final error frame.

        Used for ``removed``, ``shutting_down``, ``slow_consumer`` and ``server_full``:
        after the frame nothing else is sent, and the reader stops at its next read.
        """
        if self.closing:
            return
        log.info("kicked", code=code, kicked_conn_id=self.conn_id)  # logged in the caller's context
        self._send_final(code, message)
        if self._reading and self._task is not None:
            self._task.cancel()  # wakes _read, which ends the reader loop

    def _send_final(self, code: str, message: str) -> None:
        self.send_error(code, message)
        self.outbox.seal()
        self.closing = True

    async def _close(self, writer_task: asyncio.Task[None]) -> None:
        self.closing = True
        self.outbox.seal()
        budget = min(CLOSE_TIMEOUT, self.config.shutdown_timeout / 2)
        try:
            async with asyncio.timeout(budget):
                await self.outbox.wait_empty()
        except TimeoutError:
            log.warning("close_flush_timeout")
        writer_task.cancel()
        with contextlib.suppress(asyncio.CancelledError, ConnectionError, OSError):
            await writer_task
        if unsent := self.outbox.unsent():
            # Deliveries handed to this connection that it never wrote: counted, not lost.
            self.host.count("frames.unsent_at_close", unsent)
            log.warning("unsent_at_close", frames=unsent)
        if self.outbox.congested:
            self.writer.transport.abort()  # the peer is not reading: do not wait for it
            return
        with contextlib.suppress(ConnectionError, OSError):
            await self._linger(budget)
        self.writer.close()

    async def _linger(self, budget: float) -> None:
        """FIN after the last frame, then discard input until EOF, silence or ``budget``."""
        if self.reader.at_eof() or self.writer.transport.is_closing():
            return
        if self.writer.can_write_eof():
            self.writer.write_eof()
        loop = asyncio.get_running_loop()
        until = loop.time() + budget
        while (left := until - loop.time()) > 0:
            try:
                async with asyncio.timeout(min(LINGER_IDLE, left)):
                    if not await self.reader.read(READ_CHUNK):
                        return  # the peer closed: it read everything it wanted
            except TimeoutError:
                return  # silent: nothing unread would turn our close into a reset


def _keep_alive(writer: asyncio.StreamWriter) -> None:
    # A peer whose machine vanished sends no FIN or reset: TCP keepalive notices it in
    # about a minute (30 s idle, then 3 probes 10 s apart), so its name is freed.
    sock = writer.get_extra_info("socket")
    if sock is None:
        return
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_KEEPALIVE, 1)
    for option, value in (("TCP_KEEPIDLE", 30), ("TCP_KEEPINTVL", 10), ("TCP_KEEPCNT", 3)):
        if hasattr(socket, option):  # Linux names; other systems keep their defaults
            sock.setsockopt(socket.IPPROTO_TCP, getattr(socket, option), value)


def _peer(writer: asyncio.StreamWriter) -> str:
    peer = writer.get_extra_info("peername")
    return f"{peer[0]}:{peer[1]}" if isinstance(peer, tuple) else str(peer)
