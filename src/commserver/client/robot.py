"""RobotClient: register, send, join groups and iterate over deliveries.

The receive path is as lean as the server's: each read's frames are decoded by msgspec
in one pass (into ``Deliver`` structs, content decoded to Python values), deliveries
and markers go straight onto a deque, and ``receive()`` returns without suspending
while one is waiting.

Replies pair with their requests by order, which the server keeps (it answers frames in
the order it read them), and error frames carry no request id.  So a request sent after
fire-and-forget ``send`` frames is preceded, in the same write, by a ``ping`` barrier:
an error arriving before the barrier's ``pong`` belongs to an earlier ``send``
(``rate_limited``, ``invalid_message``) and is raised by ``receive()``; only what comes
after it answers the request.  Each request also checks that its answer is of its kind
(``joined`` for join, the pong of its own id for ping), dropping, and counting in
``replies_dropped``, a reply left over from a request that was cancelled.
"""

from __future__ import annotations

import asyncio
import itertools
import ssl
from collections import deque
from collections.abc import AsyncIterator
from typing import Any

import msgspec

from commserver.core.types import ALL_CAPABILITIES, BROADCAST_ADDRESS
from commserver.exceptions import ProtocolError, ServerReplyError
from commserver.protocol import robot as frames
from commserver.protocol.codec import pack
from commserver.protocol.common import Error
from commserver.protocol.framing import encode_frame

from .base import BaseClient, connection_closed

Event = frames.Deliver | frames.Tick


def _answers(reply: object, request: dict[str, Any]) -> bool:
    """Whether a reply of the request's kind is its own (a pong carries the ping's id)."""
    return not isinstance(reply, frames.Pong) or reply.id == request.get("id")


class RobotClient(BaseClient):
    """A robot: ``async with RobotClient("r1") as r: await r.broadcast(...)``."""

    error_types = (frames.Error, Error)
    endpoint = "robot"
    default_port = 7100

    def __init__(
        self,
        name: str,
        comm_type: int = int(ALL_CAPABILITIES),
        host: str | None = None,
        port: int | None = None,
        *,
        token: str | None = None,
        step_markers: bool = False,
        radio_metadata: bool = False,
        world: str | None = None,
        tls: bool | ssl.SSLContext = False,
        ca_file: str | None = None,
    ) -> None:
        super().__init__(host, port, token=token, world=world, tls=tls, ca_file=ca_file)
        self.name = name
        self.comm_type = comm_type
        self.step_markers = step_markers
        self.radio_metadata = radio_metadata
        self._events: deque[Any] = deque()  # Deliver, Tick, Error or the closing error
        self._ready = asyncio.Event()  # set while _events holds something
        self._awaiting_reply = 0
        self._unanswered = 0  # send frames written since the last barrier
        self._barrier: str | None = None  # the ping id whose pong ends earlier frames' errors
        self._barrier_ids = itertools.count(1)
        self._one_request = asyncio.Lock()  # replies pair by order: one request at a time

    def hello(self) -> dict[str, Any]:
        """hello with name, comm_type, token and step_markers."""
        return {
            **super().hello(),
            "name": self.name,
            "comm_type": self.comm_type,
            "step_markers": self.step_markers,
            **({"radio_metadata": True} if self.radio_metadata else {}),
        }

    async def connect(self) -> RobotClient:
        """Register; ``welcome.resumed`` says whether an earlier record was resumed."""
        self._awaiting_reply += 1
        try:
            await super().connect()
            return self
        finally:
            self._awaiting_reply -= 1

    async def send(self, to: str, content: Any) -> None:
        """Point-to-point to a robot, or ``"broadcast"``."""
        self._unanswered += 1
        await self.send_frame({"type": "send", "to": to, "content": content})

    async def broadcast(self, content: Any) -> None:
        """Broadcast to every robot in range."""
        await self.send(BROADCAST_ADDRESS, content)

    async def multicast(self, group: str, content: Any) -> None:
        """Send to every member of a group."""
        self._unanswered += 1
        await self.send_frame({"type": "send", "group": group, "content": content})

    async def join(self, group: str) -> None:
        """Join a group; returns once the server confirmed."""
        await self._request({"type": "join", "group": group}, frames.Joined)

    async def leave(self, group: str) -> None:
        """Leave a group; returns once the server confirmed."""
        await self._request({"type": "leave", "group": group}, frames.Left)

    async def ping(self) -> None:
        """Returns once the server has handled every frame this robot sent before."""
        await self._request({"type": "ping", "id": self._next_ping()}, frames.Pong)

    async def tx_queue(self) -> frames.TxQueue:
        """This robot's transmit queue (the medium): messages and bytes waiting to go."""
        reply: frames.TxQueue = await self._request({"type": "get_tx_queue"}, frames.TxQueue)
        return reply

    async def bye(self) -> None:
        """Tell the server we are leaving, then close."""
        await self.send_frame({"type": "bye"})
        await self.close()

    def waiting(self) -> int:
        """How many deliveries and markers have arrived and wait to be received."""
        return sum(1 for e in self._events if type(e) is frames.Deliver or type(e) is frames.Tick)

    async def receive(self) -> Event:
        """The next delivery or step marker; a server error is raised."""
        events = self._events
        while not events:
            self._ready.clear()
            await self._ready.wait()
        event = events.popleft()
        if type(event) is frames.Deliver or type(event) is frames.Tick:
            return event
        if isinstance(event, ServerReplyError):
            events.appendleft(event)  # stays closed for every later call
            raise event
        raise ServerReplyError(event.code, event.message)

    async def until_tick(self, tick: int) -> list[frames.Deliver]:
        """The deliveries before the step marker of ``tick`` (needs ``step_markers``).

        Markers of earlier ticks are skipped; a later one also ends the wait (the server
        skips a marker its outbox cannot take, and the next one implies it).  This is the
        seed's end-of-step NULL_MESSAGE: see protocol/robot.md for what it promises.
        """
        got: list[frames.Deliver] = []
        while True:
            event = await self.receive()
            if isinstance(event, frames.Deliver):
                got.append(event)
            elif event.tick >= tick:
                return got

    async def __aiter__(self) -> AsyncIterator[Event]:
        while True:
            try:
                yield await self.receive()
            except ServerReplyError as exc:
                if exc.code == "connection_closed":
                    return
                raise

    async def _send_frames(self, frames_: list[dict[str, Any]]) -> None:
        """Write frames in one write (nothing another task sends can come between)."""
        if self._writer is None:
            raise connection_closed()
        self._writer.write(b"".join(encode_frame(pack(frame)) for frame in frames_))
        await self._writer.drain()

    def _next_ping(self) -> str:
        return f"commserver-client-{next(self._barrier_ids)}"

    async def _request(self, frame: dict[str, Any], kind: type) -> Any:
        """Send a request and return its answer (an error answer is raised)."""
        async with self._one_request:
            self._awaiting_reply += 1
            try:
                if self._unanswered:  # their errors come before the barrier's pong
                    self._barrier = self._next_ping()
                    self._unanswered = 0
                    await self._send_frames([{"type": "ping", "id": self._barrier}, frame])
                else:
                    await self.send_frame(frame)
                while True:
                    reply = await self.reply()
                    if isinstance(reply, kind) and _answers(reply, frame):
                        return reply
                    self.replies_dropped += 1  # a cancelled request's late answer
            finally:
                self._awaiting_reply -= 1

    def decode(self, payload: bytes) -> Any:
        """One server frame in one msgspec pass."""
        return frames.SERVER_FRAMES(payload)

    def route(self, frame: Any) -> None:
        """Replies go to whoever awaits one; deliveries, markers and errors to events.

        An error is a request's answer only while one is awaited and after its barrier's
        pong: before it, the error was caused by an earlier frame."""
        if type(frame) is frames.Pong and frame.id is not None and frame.id == self._barrier:
            self._barrier = None
            return
        is_reply = isinstance(
            frame, frames.Welcome | frames.Joined | frames.Left | frames.Pong | frames.TxQueue
        )
        answers = self._awaiting_reply and self._barrier is None
        if is_reply or (isinstance(frame, frames.Error) and answers):
            super().route(frame)
        else:
            self._events.append(frame)
            self._ready.set()

    def closed(self, error: ServerReplyError) -> None:
        """Both queues learn that the connection ended; a request still waiting gets the
        fatal error that ended it, if that was the last frame (it went to the events)."""
        last = self._events[-1] if self._events else None
        if self._awaiting_reply and isinstance(last, frames.Error | Error):
            super().closed(ServerReplyError(last.code, last.message))
        else:
            super().closed(error)
        self._events.append(error)
        self._ready.set()

    async def _read_loop(self, reader: asyncio.StreamReader) -> None:
        # The hot loop of a receiving robot: a read's deliveries go straight onto the
        # deque, with one wake-up for the whole read.
        receive_data, frames_received = self._decoder.receive_data, self._decoder.frames_received
        decode, events, deliver = frames.SERVER_FRAMES.decode_raw, self._events, frames.Deliver
        ending: ServerReplyError | None = None
        try:
            while data := await reader.read(1 << 18):
                receive_data(data)
                for payload in frames_received():
                    try:
                        frame = decode(payload)
                    except msgspec.MsgspecError:
                        ending = self.handshake_error(payload)  # another endpoint's welcome?
                        raise
                    if type(frame) is deliver:
                        events.append(frame)
                    else:
                        self.route(frame)
                self._ready.set()
        except (msgspec.MsgspecError, RecursionError, ConnectionError, OSError, ProtocolError):
            pass  # a broken stream ends the connection, as in BaseClient
        finally:
            self.closed(ending or connection_closed())
