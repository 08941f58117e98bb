"""The one transport: an asyncio driver for any endpoint's ``Connection``.

The connection protocol itself (hello first, fatal versus non-fatal, the final frame,
bye, kick, the deadlines) is the sans-I/O ``protocol.connection.Connection``; this
module only moves bytes and time.  Its read loop feeds ``receive_data`` and
``receive_eof``, a read's deadline is the connection's ``next_deadline`` (into
``timer_expired``), ``data_to_send()`` goes to the bounded outbox, each request is
performed by the endpoint's session (robot.py, environment.py, control.py) against the
``Host``, an awaited one within ``REQUEST_TIMEOUT``, and ``close_expected()`` ends the
loop.  A kick is the connection's transition: the read in progress is woken by moving
its deadline to now.

The close lingers: our FIN goes out after the last frame, and what the peer still
sends is read and discarded until it closes or falls silent, so the kernel never
answers unread input with a reset that would destroy the frame on its way to a peer
that reads.
"""

from __future__ import annotations

import asyncio
import contextlib
import inspect
import itertools
import socket
from collections.abc import Awaitable, Callable
from typing import Any, ClassVar

import structlog
from structlog.contextvars import bound_contextvars

from commserver.config import ServerConfig
from commserver.exceptions import CommServerError, ProtocolError, UnknownWorldError
from commserver.protocol.codec import pack
from commserver.protocol.connection import Bind, Connection, Deliver, Limits, Request
from commserver.protocol.framing import encode_frame
from commserver.server.host import Host
from commserver.server.outbox import Outbox
from commserver.server.trust import token_refusal
from commserver.server.worlds import World

log = structlog.get_logger("commserver")
READ_CHUNK = 65536
CLOSE_TIMEOUT = 1.0  # seconds to flush a closing connection's last frames
LINGER_IDLE = 0.05  # seconds of silence after our FIN: the peer has nothing in flight
REQUEST_TIMEOUT = 60.0  # seconds an awaited request may take (past a fleet op's own 30 s)
_conn_ids = itertools.count(1)


class RequestTimeoutError(CommServerError):
    """A request the server started did not finish in time; the connection goes on."""

    code = "request_timeout"


def limits(config: ServerConfig) -> Limits:
    """What a connection enforces itself, from the server's settings."""
    return Limits(
        handshake_timeout=config.handshake_timeout,
        frame_timeout=config.frame_timeout,
        max_frame_bytes=config.max_frame_bytes,
        max_name_length=config.max_name_length,
        rate_limit=config.rate_limit,
        rate_burst=config.rate_burst,
    )


class Session:
    """One socket driving one ``Connection`` (the endpoints set ``protocol`` and their
    requests' performers)."""

    endpoint: ClassVar[str]
    protocol: ClassVar[type[Connection]]
    # Request type -> the function performing it (functions, not bound methods: a
    # session holding its own bound methods would be a cycle the collector must free).
    performers: ClassVar[dict[type[Request], Callable[[Any, Any], object]]] = {}

    def __init__(
        self, host: Host, reader: asyncio.StreamReader, writer: asyncio.StreamWriter
    ) -> None:
        self.host = host
        self.config = host.config
        self.world: World = host.world(None)  # until hello names another
        self.reader, self.writer = reader, writer
        self.conn_id = next(_conn_ids)
        self.peer = _peer(writer)
        self.outbox = Outbox(
            writer, self.config.max_outbox_frames, self.config.max_outbox_bytes, self.on_space
        )
        loop = asyncio.get_running_loop()
        self.conn = self.protocol(limits(self.config), clock=loop.time, count=host.count)
        self._read_deadline: asyncio.Timeout | None = None  # of the read in progress
        _keep_alive(writer)

    @property
    def closing(self) -> bool:
        """The connection is done (it only waits for its close)."""
        return self.conn.close_expected()

    # --- hooks of the endpoints --------------------------------------------------
    def on_close(self) -> None:
        """Release what the connection held (it is gone)."""

    def on_space(self) -> None:
        """The outbox drained; a connection with pending output may send more."""

    # --- the connection's life ---------------------------------------------------
    async def run(self) -> None:
        """Serve the connection until it closes, whatever the reason."""
        writer_task = asyncio.create_task(self.outbox.run(), name=f"writer-{self.conn_id}")
        with bound_contextvars(conn_id=self.conn_id, endpoint=self.endpoint, peer=self.peer):
            log.info("connected")
            try:
                await self._serve()
            except (ConnectionError, OSError) as exc:
                log.info("connection_lost", error=str(exc))
            except Exception:  # our bug in the transport itself
                log.exception("internal_error")
                self.host.count("errors.internal_error")
                self.kick("internal_error", "the server failed to handle a frame")
            finally:
                self.on_close()
                self.world.sessions.discard(self)
                await self._close(writer_task)
                self.conn.connection_closed()
                log.info("disconnected")

    async def _serve(self) -> None:
        conn, reader = self.conn, self.reader
        while not conn.close_expected():
            deadline = conn.next_deadline()
            try:
                async with asyncio.timeout_at(deadline and deadline[1]) as self._read_deadline:
                    data = await reader.read(READ_CHUNK)
            except TimeoutError:
                if deadline is not None and not conn.close_expected():
                    conn.timer_expired(deadline[0])  # else a kick woke the read
                self._flush()
                continue
            finally:
                self._read_deadline = None
            if data:
                conn.receive_data(data)
            else:
                conn.receive_eof()
            self._flush()
            if conn.pending_request is not None and (waiting := self._perform()) is not None:
                await self._perform_all(waiting)

    def _perform(self) -> tuple[Request, Awaitable[object]] | None:
        """The requests the connection asks for, in order, each completed at once;
        the first whose result must be awaited is returned with it instead.

        Synchronous on purpose: a robot's read ends in one ``Deliver``, and a
        coroutine per read is measurable on the hot path.
        """
        conn, performers = self.conn, self.performers
        while (request := conn.pending_request) is not None:
            if type(request) is not Deliver and self.world.soon:
                # A tick, an op, a bind: the turn's send round first, so whatever this
                # reads or changes sees the world as if each send had delivered at once.
                self.world.settle()
            try:
                result = performers[type(request)](self, request)
            except Exception as exc:  # the connection decides: refused, fatal or our bug
                conn.complete(request.id, error=exc)
            else:
                if inspect.isawaitable(result):
                    return request, result
                conn.complete(request.id, result)
            self._flush()
        return None

    async def _perform_all(self, waiting: tuple[Request, Awaitable[object]] | None) -> None:
        """Await ``waiting`` (within REQUEST_TIMEOUT), then the requests after it."""
        while waiting is not None:
            request, pending = waiting
            try:
                result = await self._bounded(pending)
            except Exception as exc:  # as in _perform
                self.conn.complete(request.id, error=exc)
            else:
                self.conn.complete(request.id, result)
            self._flush()
            waiting = self._perform()

    async def _bounded(self, pending: Any) -> object:
        # A request that never completes must not wedge the connection.
        try:
            async with asyncio.timeout(REQUEST_TIMEOUT):
                return await pending
        except TimeoutError:
            raise RequestTimeoutError(
                f"the server did not complete the request within {REQUEST_TIMEOUT:g} seconds"
            ) from None

    def _flush(self) -> None:
        """The connection's frames into the outbox; sealed behind the final one."""
        frames = self.conn.data_to_send()
        if frames:
            put = self.outbox.put
            for frame in frames:
                put(frame, force=True)
        if self.conn.sealed:
            self.outbox.seal()

    # --- the requests every endpoint makes ---------------------------------------
    def bind(self, request: Bind) -> World:
        """Check the hello's token, then bind the world it names (fatal either way)."""
        self._check_token(self.host.token(request.endpoint), request.token)
        try:
            world = self.host.world(request.world)
        except UnknownWorldError as exc:  # a hello naming no world is refused
            raise ProtocolError(exc.message, code=exc.code) from None
        self.world = world
        world.sessions.add(self)
        return world

    def _check_token(self, expected: str | None, given: str | None) -> None:
        """The one token check (``trust.token_refusal``): a missing or wrong token, or a
        non-loopback control peer while no control token is set, is ``unauthorized``."""
        peer = self.writer.get_extra_info("peername")
        refused = token_refusal(
            self.endpoint,
            expected,
            given,
            peer[0] if isinstance(peer, tuple) else None,
            trust_loopback=self.config.trust_loopback,
        )
        if refused is not None:
            raise ProtocolError(refused[1], code=refused[0])

    # --- output and close --------------------------------------------------------
    def send(self, frame: dict[str, Any]) -> None:
        """Queue a frame of the server's own (an event): never dropped for space."""
        self.outbox.put(encode_frame(pack(frame)), force=True)

    def kick(self, code: str, message: str) -> None:
        """Close from the server's side with a final error frame (``removed``,
        ``shutting_down``, ``slow_consumer``, ``server_full``): the connection's
        transition; the read in progress ends at once."""
        if self.conn.close_expected():
            return
        log.info("kicked", code=code, kicked_conn_id=self.conn_id)  # in the caller's context
        self.conn.kick(code, message)
        self._flush()
        if self._read_deadline is not None:
            self._read_deadline.reschedule(asyncio.get_running_loop().time())

    async def _close(self, writer_task: asyncio.Task[None]) -> None:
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


Session.performers = {Bind: Session.bind}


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
