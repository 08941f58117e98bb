"""What every client shares: connect, hello, a reader task, frames in and out.

Every client says the same on a wrong or closed port (what ``commserver ctl`` says):
a refused connection raises ConnectionRefusedError "nothing listens on HOST:PORT: is
`commserver serve` running?", and another endpoint's answer raises ServerReplyError
``wrong_endpoint`` "HOST:PORT is commserver's robot endpoint, not its control endpoint"
(known by the ``endpoint`` of its welcome, or by the robot endpoint's ``bad_hello`` for a
hello without a robot name).

Bounded queues: at most ``MAX_REPLIES`` replies wait for a caller.  Replies only answer
requests, so more means the caller stopped awaiting them (a cancelled request) or the
server sent what nobody asked for: the oldest is then dropped and counted in
``replies_dropped`` (the closing error always gets in).
"""

from __future__ import annotations

import asyncio
import contextlib
import ssl
from typing import Any, Self

from pydantic import TypeAdapter

from commserver.config import client_setting
from commserver.exceptions import ProtocolError, ServerReplyError
from commserver.protocol.codec import pack, unpack, validate
from commserver.protocol.common import Error
from commserver.protocol.framing import DEFAULT_MAX_FRAME_BYTES, FrameDecoder, encode_frame

MAX_REPLIES = 256  # replies waiting for a caller, at most


def connection_closed() -> ServerReplyError:
    """A fresh error for a closed connection (one instance per raise keeps tracebacks
    from piling up on a shared exception object)."""
    return ServerReplyError("connection_closed", "the server closed the connection")


def _env(endpoint: str, setting: str) -> Any:
    # Checked: a malformed COMMSERVER_ROBOT_PORT is a ConfigError naming it.
    return client_setting(endpoint, setting)


def tls_context(tls: bool | ssl.SSLContext, ca_file: str | None) -> ssl.SSLContext | None:
    """What a client connects with: an SSLContext as given; ``True`` or a CA file: the
    system's trust store (or that CA's certificate), checking the server's name."""
    if isinstance(tls, ssl.SSLContext):
        return tls
    if not tls and ca_file is None:
        return None
    return ssl.create_default_context(cafile=ca_file)


class BaseClient:
    """An async context manager around one connection to one endpoint."""

    server_frames: TypeAdapter[Any]
    error_types: tuple[type, ...] = (Error,)  # the frame classes raised as ServerReplyError
    endpoint: str
    default_port: int

    def __init__(
        self,
        host: str | None = None,
        port: int | None = None,
        *,
        token: str | None = None,
        max_frame_bytes: int = DEFAULT_MAX_FRAME_BYTES,
        world: str | None = None,
        tls: bool | ssl.SSLContext = False,
        ca_file: str | None = None,
    ) -> None:
        # What is not given comes from the variables `commserver serve` reads
        # (COMMSERVER_ROBOT_PORT, COMMSERVER_CONTROL_TOKEN, ...), then the defaults.
        self.host = host or _env(self.endpoint, "host") or "127.0.0.1"
        self.port = port if port is not None else (_env(self.endpoint, "port") or 0)
        self.port = self.port or self.default_port
        self.token = token if token is not None else _env(self.endpoint, "token")
        self.tls = tls_context(tls, ca_file)
        self._decoder = FrameDecoder(max_frame_bytes)
        self._replies: asyncio.Queue[Any] = asyncio.Queue(MAX_REPLIES)
        self.replies_dropped = 0  # replies nobody awaited, dropped over MAX_REPLIES
        self._reader_task: asyncio.Task[None] | None = None
        self._writer: asyncio.StreamWriter | None = None
        self.welcome: Any = None
        self.world = world  # which world to join (None: the server's "default")

    def hello(self) -> dict[str, Any]:
        """The hello frame of this endpoint."""
        world = {"world": self.world} if self.world is not None else {}
        return {"type": "hello", "token": self.token, **world}

    @property
    def where(self) -> str:
        """``HOST:PORT`` as the messages name it."""
        return f"{self.host}:{self.port}"

    async def connect(self) -> Self:
        """Open the connection and complete the handshake (raises ServerReplyError;
        ConnectionRefusedError naming the address when nothing listens there)."""
        try:
            reader, self._writer = await asyncio.open_connection(self.host, self.port, ssl=self.tls)
        except ConnectionRefusedError as exc:
            message = f"nothing listens on {self.where}: is `commserver serve` running?"
            raise ConnectionRefusedError(exc.errno, message) from None
        self._reader_task = asyncio.create_task(self._read_loop(reader))
        try:
            await self.send_frame(self.hello())
            self.welcome = await self.reply()
            answered = getattr(self.welcome, "endpoint", None)
            if answered is not None and answered != self.endpoint:
                raise self.wrong_endpoint(answered)
        except ServerReplyError as exc:
            await self.close()
            raise self._refusal(exc) from None
        except BaseException:
            await self.close()
            raise
        return self

    def wrong_endpoint(self, answered: str) -> ServerReplyError:
        """The error for reaching another commserver endpoint than this client's."""
        message = (
            f"{self.where} is commserver's {answered} endpoint, not its {self.endpoint} endpoint"
        )
        return ServerReplyError("wrong_endpoint", message)

    def _refusal(self, exc: ServerReplyError) -> ServerReplyError:
        # A hello with no robot name is what the robot endpoint refuses this way.
        if exc.code == "bad_hello" and self.endpoint != "robot" and "'name'" in exc.server_message:
            return self.wrong_endpoint("robot")
        return exc

    def handshake_error(self, payload: bytes) -> ServerReplyError | None:
        """For a first frame this client cannot decode: another endpoint's welcome?"""
        if self.welcome is not None:
            return None
        try:
            frame = unpack(payload)
        except ProtocolError:
            return None
        answered = frame.get("endpoint") if frame.get("type") == "welcome" else None
        if isinstance(answered, str) and answered != self.endpoint:
            return self.wrong_endpoint(answered)
        return None

    async def close(self) -> None:
        """Close the connection (idempotent)."""
        if self._writer is not None:
            self._writer.close()
            with contextlib.suppress(ConnectionError, OSError):
                await self._writer.wait_closed()
        if self._reader_task is not None:
            self._reader_task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._reader_task

    def abort(self) -> None:
        """Cut the connection with a reset, no goodbye (what a crashed robot does)."""
        if self._writer is not None:
            self._writer.transport.abort()

    async def __aenter__(self) -> Self:
        return await self.connect()

    async def __aexit__(self, *exc_info: object) -> None:
        await self.close()

    async def send_frame(self, frame: dict[str, Any]) -> None:
        """Write one frame and wait for the transport to take it."""
        if self._writer is None:
            raise connection_closed()
        self._writer.write(encode_frame(pack(frame)))
        await self._writer.drain()

    async def reply(self) -> Any:
        """The next reply frame; an error frame is raised as ServerReplyError."""
        frame = await self._replies.get()
        if isinstance(frame, ServerReplyError):
            raise frame
        if isinstance(frame, self.error_types):
            raise ServerReplyError(frame.code, frame.message)  # type: ignore[attr-defined]
        return frame

    def decode(self, payload: bytes) -> Any:
        """One server frame, decoded and validated (raises ProtocolError)."""
        return validate(self.server_frames, unpack(payload))

    def route(self, frame: Any) -> None:
        """Where a decoded server frame goes; replies by default."""
        self._put_reply(frame)

    def closed(self, error: ServerReplyError) -> None:
        """The connection ended: wake whoever waits."""
        self._put_reply(error)

    def _put_reply(self, frame: Any) -> None:
        """Queue a reply; over MAX_REPLIES the oldest goes, counted."""
        if self._replies.full():
            self._replies.get_nowait()
            self.replies_dropped += 1
        self._replies.put_nowait(frame)

    async def _read_loop(self, reader: asyncio.StreamReader) -> None:
        ending: ServerReplyError | None = None
        try:
            while data := await reader.read(65536):
                self._decoder.receive_data(data)
                for payload in self._decoder.frames_received():
                    try:
                        frame = self.decode(payload)
                    except ProtocolError:
                        ending = self.handshake_error(payload)
                        raise
                    self.route(frame)
        except (ConnectionError, OSError, ProtocolError):
            pass
        finally:
            self.closed(ending or connection_closed())
