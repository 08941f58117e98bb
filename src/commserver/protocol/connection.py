"""One peer's connection as a state machine, sans I/O: bytes in, frames and requests out.

The connection protocol every endpoint shares (protocol/README.md, "Handshake" and
"Errors"), as a table (h11's ``_state.py``) and an object a driver feeds (websockets'
sans-I/O ``Protocol``)::

    AWAIT_HELLO --hello accepted--> OPEN --bye, EOF, our final frame--> CLOSING --> CLOSED
         \\---------EOF, our final frame (a refusal, a kick, a timeout)----^

The driver (server/connection.py) calls ``receive_data``, ``receive_eof``,
``timer_expired`` and ``kick``; it takes ``data_to_send()`` into the outbox, performs
``pending_request`` (world binding, deliveries, ticks, ops: whatever needs the server)
and hands the outcome back with ``complete``; it closes once ``close_expected()``.
An input the table does not allow in the current state (data after EOF, a second
request while one is pending, anything once CLOSED) is the driver's bug: it raises
``LocalProtocolError`` and changes nothing.

Errors are split by fault and by whether to close (commserver.exceptions).  A peer's
non-fatal fault is answered by an error frame and the connection goes on; a fatal one,
any refusal during the handshake, and a kick send one *final* error frame: nothing is
ever sent after it (``sealed``).  Anything else raised while handling a frame is our
bug: its traceback goes to the log and the peer gets ``internal_error`` with no detail.
"""

from __future__ import annotations

import enum
import itertools
import sys
from collections import deque
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

import structlog

from commserver.exceptions import CommServerError, ProtocolError
from commserver.protocol.codec import pack
from commserver.protocol.common import error_frame
from commserver.protocol.framing import DEFAULT_MAX_FRAME_BYTES, FrameDecoder, encode_frame

log = structlog.get_logger("commserver")


class State(enum.Enum):
    """Where a connection is in its life."""

    AWAIT_HELLO = "await_hello"  # nothing accepted yet: the first frame must be hello
    OPEN = "open"  # welcomed: frames are handled
    CLOSING = "closing"  # done: the driver flushes, lingers and closes
    CLOSED = "closed"  # the socket is gone


class Event(enum.Enum):
    """What moves a connection from one state to the next."""

    DATA = "data"  # bytes from the peer
    HELLO = "hello"  # the hello was accepted (the welcome is queued)
    BYE = "bye"  # the peer said goodbye (robot ``bye``)
    EOF = "eof"  # the peer closed its side
    FINAL = "final"  # our final error frame: a fatal error, a refusal, a kick, a timeout
    CLOSED = "closed"  # the driver closed the socket (or lost it)


# The one table of transitions.  DATA in CLOSING is read and discarded (the linger:
# unread input would turn our close into a reset that destroys the final frame).
TRANSITIONS: Mapping[State, Mapping[Event, State]] = {
    State.AWAIT_HELLO: {
        Event.DATA: State.AWAIT_HELLO,
        Event.HELLO: State.OPEN,
        Event.EOF: State.CLOSING,
        Event.FINAL: State.CLOSING,
        Event.CLOSED: State.CLOSED,
    },
    State.OPEN: {
        Event.DATA: State.OPEN,
        Event.BYE: State.CLOSING,
        Event.EOF: State.CLOSING,
        Event.FINAL: State.CLOSING,
        Event.CLOSED: State.CLOSED,
    },
    State.CLOSING: {
        Event.DATA: State.CLOSING,
        Event.EOF: State.CLOSING,
        Event.CLOSED: State.CLOSED,
    },
    State.CLOSED: {},
}


class LocalProtocolError(Exception):
    """The driver fed the connection an input its state does not allow (our bug, not
    the peer's: nothing goes on the wire)."""


class Timer(enum.Enum):
    """The deadlines a connection asks its driver to keep."""

    HANDSHAKE = "handshake"  # the first frame must arrive within handshake_timeout
    FRAME = "frame"  # a frame must end within frame_timeout of its first read


@dataclass(frozen=True, slots=True)
class Limits:
    """The settings a connection enforces itself (from the server's config)."""

    handshake_timeout: float = 5.0
    frame_timeout: float = 30.0
    max_frame_bytes: int = DEFAULT_MAX_FRAME_BYTES
    max_name_length: int = 64
    rate_limit: float | None = None
    rate_burst: int = 100


# --- requests: what the driver must perform for the connection -----------------------
@dataclass(frozen=True, slots=True)
class Request:
    """Base of every request; ``id`` is what ``complete`` names."""

    id: int


@dataclass(frozen=True, slots=True)
class Bind(Request):
    """Check the hello's token for this endpoint, then bind the world it names; the
    result is the world (its ``core`` and ``events``).  Errors refuse the hello."""

    endpoint: str
    token: str | None
    world: str | None


@dataclass(frozen=True, slots=True)
class Attach(Request):
    """Take this connection's place in its world (the robot ``name``; the world's one
    environment).  The result: False if the place is taken."""

    name: str | None = None


@dataclass(frozen=True, slots=True)
class Deliver(Request):
    """Hand the due copies of these robots to their connections (after this
    connection's own frames so far); the result: how many.  With ``soon`` (the copies a
    read's sends made due) the driver may hand them out later in the same event-loop
    turn, sharing one round per receiver with the other reads of that turn; the result
    is then 0 (the round counts them)."""

    names: Collection[str] = field(default_factory=frozenset)
    soon: bool = False


@dataclass(frozen=True, slots=True)
class RunTick(Request):
    """Advance the bound world's clock to ``tick`` and deliver (waits for the robots'
    writes); the result: how many copies were delivered."""

    tick: int


@dataclass(frozen=True, slots=True)
class RunOp(Request):
    """Run a control op on the bound world (or a stream op on this connection, for
    ``subscribe`` and ``unsubscribe``); the result is the op's result."""

    op: str
    args: dict[str, Any]


Then = Callable[[Any], None]
Else = Callable[[CommServerError], None]


def count_nowhere(key: str) -> None:
    """The default counter: counts nothing."""


class Connection:
    """One connection's protocol: the state machine and the error policy; endpoints
    (protocol/endpoints.py) add the hello and what each frame does."""

    endpoint: ClassVar[str]

    def __init__(
        self,
        limits: Limits,
        *,
        clock: Callable[[], float],
        count: Callable[[str], None] = count_nowhere,
    ) -> None:
        self.limits, self.clock, self.count = limits, clock, count
        self.state = State.AWAIT_HELLO
        self.sealed = False  # the final frame was queued: nothing may follow it
        self.world: Any = None  # the bound world, once Bind completed
        self._decoder = FrameDecoder(limits.max_frame_bytes)
        self._out: list[bytes] = []
        self._queue: deque[bytes] = deque()  # frames of this read not yet handled
        self._batch_open = False  # a read's frames are being handled
        self._fatal: CommServerError | None = None  # sent once the batch is done
        self._request: Request | None = None
        self._then: Then = _nothing
        self._else: Else | None = None  # None: an error completing the request is fatal
        self._ids = itertools.count(1)
        self._eof = False
        self._handshake_deadline: float | None = clock() + limits.handshake_timeout
        self._frame_deadline: float | None = None

    # --- the table -------------------------------------------------------------
    def _move(self, event: Event) -> None:
        """Take ``event``'s transition, or raise LocalProtocolError (nothing changes)."""
        new = TRANSITIONS[self.state].get(event)
        if new is None:
            raise LocalProtocolError(f"{event.value} is not allowed in state {self.state.value}")
        self.state = new

    def _check(self, event: Event) -> None:
        if event not in TRANSITIONS[self.state]:
            raise LocalProtocolError(f"{event.value} is not allowed in state {self.state.value}")

    # --- inputs ----------------------------------------------------------------
    def receive_data(self, data: bytes) -> None:
        """Bytes read from the peer (in CLOSING they are discarded)."""
        self._check(Event.DATA)
        if self._eof:
            raise LocalProtocolError("data after EOF")
        self._no_request("receive_data")
        if self.state is State.CLOSING:
            return
        try:
            self._decoder.receive_data(data)
        except ProtocolError as exc:  # a bad length: fatal, the read's frames unhandled
            self._final_error(exc)
            return
        payloads = self._decoder.frames_received()
        if not payloads:
            return
        self._frame_deadline = None  # any bytes left over start a new frame
        if self.state is State.AWAIT_HELLO:
            self._handshake_deadline = None
            self._queue.extend(payloads[1:])
            self._guarded(self._hello, payloads[0])
            self._advance()
        else:
            self.handle_batch(payloads)

    def receive_eof(self) -> None:
        """The peer closed its side: no more bytes will come."""
        self._check(Event.EOF)
        if self._eof:
            raise LocalProtocolError("EOF was already received")
        self._no_request("receive_eof")
        self._eof = True
        if self.state is State.CLOSING:
            return
        if self._decoder.buffered:
            log.warning("truncated_frame", buffered=self._decoder.buffered)
        self._move(Event.EOF)

    def timer_expired(self, kind: Timer) -> None:
        """A deadline from ``next_deadline`` passed: fatal ``handshake_timeout`` or
        ``frame_timeout`` (a timer that no longer applies is ignored: the driver may
        race it against the bytes that disarmed it)."""
        if self.state is State.CLOSED:
            raise LocalProtocolError("timer_expired in state closed")
        if self.state is State.CLOSING or self._request is not None:
            return
        if kind is Timer.HANDSHAKE and self._handshake_deadline is not None:
            self._final_error(
                ProtocolError("no hello within the handshake timeout", code="handshake_timeout")
            )
        elif kind is Timer.FRAME and self._frame_deadline is not None:
            self._final_error(
                ProtocolError(
                    "a frame was not completed within the frame timeout", code="frame_timeout"
                )
            )

    def kick(self, code: str, message: str) -> None:
        """Close from the server's side with a final error frame (``removed``,
        ``shutting_down``, ``slow_consumer``, ``server_full``...).  Once closing it does
        nothing: the first reason is the one the peer reads."""
        if self.state is State.AWAIT_HELLO or self.state is State.OPEN:
            self._send_final(code, message)

    def connection_closed(self) -> None:
        """The driver closed the socket, or lost it: CLOSED, whatever the state."""
        self._move(Event.CLOSED)
        self._queue.clear()
        # A request left pending (the socket went first) is dropped with its
        # continuation, which refers back to this connection: no cycle is left.
        self._request, self._then, self._else = None, _nothing, None

    def complete(
        self, request_id: int, result: object = None, error: BaseException | None = None
    ) -> None:
        """The driver performed ``pending_request``: its result, or the error it raised."""
        request = self._request
        if request is None or request.id != request_id:
            raise LocalProtocolError(f"no pending request {request_id}")
        if self.state is State.CLOSED:
            raise LocalProtocolError("complete in state closed")
        then, orelse = self._then, self._else
        self._request, self._then, self._else = None, _nothing, None
        if error is None:
            self._guarded(then, result)
        elif isinstance(error, CommServerError) and orelse is not None:
            self._guarded(orelse, error)
        elif isinstance(error, CommServerError):
            self._fail(error)
        else:
            self._internal(error)
        self._advance()

    # --- outputs ---------------------------------------------------------------
    def data_to_send(self) -> list[bytes]:
        """The encoded frames queued since the last call, in order."""
        out, self._out = self._out, []
        return out

    @property
    def pending_request(self) -> Request | None:
        """The request the driver must perform (and ``complete``) before feeding more."""
        return self._request

    def close_expected(self) -> bool:
        """The connection is done: flush what is queued, linger, close the socket."""
        return self.state is State.CLOSING or self.state is State.CLOSED

    def next_deadline(self) -> tuple[Timer, float] | None:
        """The deadline for the driver's next read (clock time), or None."""
        if self.state is not State.AWAIT_HELLO and self.state is not State.OPEN:
            return None
        if self._decoder.buffered and self._frame_deadline is None:
            # From the frame's first read, not an idle timer: a peer trickling a byte at
            # a time cannot hold a half frame open (slowloris).
            self._frame_deadline = self.clock() + self.limits.frame_timeout
        frame, handshake = self._frame_deadline, self._handshake_deadline
        if handshake is not None and (frame is None or handshake <= frame):
            return Timer.HANDSHAKE, handshake
        if frame is not None:
            return Timer.FRAME, frame
        return None

    # --- for the endpoints -----------------------------------------------------
    def send(self, frame: dict[str, Any]) -> None:
        """Queue a frame for the peer (none after the final one)."""
        if not self.sealed:
            self._out.append(encode_frame(pack(frame)))

    def request(self, request: Request, then: Then, orelse: Else | None = None) -> None:
        """Ask the driver to perform ``request``; ``then`` gets the result, ``orelse``
        a CommServerError it raised (without one the error is fatal)."""
        assert self._request is None, "one request at a time"
        self._request, self._then, self._else = request, then, orelse

    def next_id(self) -> int:
        """A new request id."""
        return next(self._ids)

    def reject(self, exc: CommServerError) -> None:
        """The peer's non-fatal fault: a warning and an error frame; the session goes on."""
        log.warning("request_refused", code=exc.code, error=exc.message)
        self.count(f"errors.{exc.code}")
        self.send(error_frame(exc.code, exc.message))

    def opened(self) -> None:
        """The hello was accepted (its welcome queued): the rest of the read's frames."""
        self._move(Event.HELLO)
        self._batch_open = True

    def bye(self) -> None:
        """The peer said goodbye: no more of its frames are handled."""
        self._move(Event.BYE)

    def decode_hello(self, payload: bytes) -> Any:
        """The first frame, decoded: the endpoint's hello, else a fatal error."""
        raise NotImplementedError

    def on_hello(self, frame: Any) -> None:
        """Accept the hello (Bind first); the endpoint calls ``opened`` when done."""
        raise NotImplementedError

    def on_frame(self, payload: bytes) -> None:
        """Handle one later frame (raise CommServerError to refuse it)."""
        raise NotImplementedError

    def end_batch(self) -> None:
        """The frames of one read were handled (a robot delivers what they made due)."""

    def handle_batch(self, payloads: list[bytes]) -> None:
        """The frames of one read, then what they caused, in one go."""
        self._queue.extend(payloads)
        self._batch_open = True
        self._advance()

    def batch_failed(self, exc: CommServerError) -> None:
        """A fatal error in a batch: sent once the batch's requests are done."""
        self._fatal = exc
        self._queue.clear()

    def batch_bug(self, exc: BaseException) -> None:
        """Our bug in a batch: its traceback logged, ``internal_error`` once it is done."""
        self._log_internal(exc)
        self.batch_failed(_INTERNAL)

    def finish_batch(self) -> None:
        """An endpoint's own batch loop ended: send a fatal error it met, unless a
        request it made must be performed first."""
        self._advance()

    # --- the machinery ---------------------------------------------------------
    def _hello(self, payload: bytes) -> None:
        self.on_hello(self.decode_hello(payload))

    def _advance(self) -> None:
        """Handle queued frames until a request is pending or the batch is done."""
        while self._request is None:
            if self._queue and self.state is State.OPEN and self._fatal is None:
                self._frame(self._queue.popleft())
            elif self._batch_open:
                self._queue.clear()  # a bye or a fatal error stops the read's frames
                self._batch_open = False
                self._guarded(_call, self.end_batch)
            else:
                if self._fatal is not None:
                    fatal, self._fatal = self._fatal, None
                    self._fail(fatal)
                self._queue.clear()
                return

    def _frame(self, payload: bytes) -> None:
        try:
            self.on_frame(payload)
        except CommServerError as exc:
            if exc.fatal:
                self.batch_failed(exc)
            else:
                self.reject(exc)
        except Exception as exc:
            self.batch_bug(exc)

    def _guarded(self, step: Callable[[Any], None], value: Any) -> None:
        """Run a step of the handshake or a request's continuation: any CommServerError
        there closes (in a batch: once the batch is done)."""
        try:
            step(value)
        except CommServerError as exc:
            self._fail(exc)
        except Exception as exc:
            self._internal(exc)

    def _fail(self, exc: CommServerError) -> None:
        if self._batch_open:
            self.batch_failed(exc)
            return
        self._final_error(exc)

    def _final_error(self, exc: CommServerError) -> None:
        if exc is not _INTERNAL:  # our bug was logged with its traceback already
            log.warning("protocol_error", code=exc.code, error=exc.message)
        self.count(f"errors.{exc.code}")
        self._send_final(exc.code, exc.message)

    def _internal(self, exc: BaseException) -> None:
        self._log_internal(exc)
        self._fail(_INTERNAL)

    def _log_internal(self, exc: BaseException) -> None:
        if sys.exc_info()[1] is exc:  # handling it: the traceback as log.exception logs it
            log.exception("internal_error")
        else:
            log.error("internal_error", exc_info=exc)

    def _send_final(self, code: str, message: str) -> None:
        self.send(error_frame(code, message))
        self.sealed = True
        self._queue.clear()
        if self.state is not State.CLOSING:
            self._move(Event.FINAL)

    def _no_request(self, what: str) -> None:
        if self._request is not None:
            raise LocalProtocolError(f"{what} while request {self._request.id} is pending")


class _Internal(CommServerError):
    """Our bug, as the peer sees it: no detail."""

    code = "internal_error"


_INTERNAL = _Internal("the server failed to handle a frame")


def _nothing(value: object) -> None:
    """A continuation that does nothing."""


def _call(step: Callable[[], None]) -> None:
    step()
