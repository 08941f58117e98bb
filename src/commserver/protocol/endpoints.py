"""The three endpoints' rules on top of ``Connection``: hello, then what each frame does.

Each endpoint says which hello it takes (and what refuses it), what binding and
attaching it asks its driver for, and what every later frame does.  The world a
hello binds is used synchronously for the model's calls (a robot's ``send`` is the
hot path: no request per frame); what needs the server's sessions (deliveries, a
tick's writes, ops) is a request.  Every message to a peer is built here or in the
codec, quoting the peer's values through ``commserver.quoting``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

import msgspec
import structlog

from commserver.core import BROADCAST_ADDRESS, CommSystem, Kind, SendResult
from commserver.core.validate import check_name
from commserver.exceptions import (
    CommServerError,
    InvalidArgumentError,
    ProtocolError,
    RateLimitedError,
    TickNotIncreasingError,
)
from commserver.protocol import control_frames, environment
from commserver.protocol import robot as frames
from commserver.protocol.codec import decode_hello, invalid, unpack, validate
from commserver.protocol.connection import (
    Attach,
    Bind,
    Connection,
    Deliver,
    Limits,
    RunOp,
    RunTick,
    State,
    count_nowhere,
)

log = structlog.get_logger("commserver")
# Module constants: on Python 3.11 reading an Enum member off its class costs ~100 ns.
P2P, BROADCAST, MULTICAST = Kind.P2P, Kind.BROADCAST, Kind.MULTICAST
OPEN = State.OPEN


class Events(Protocol):
    """What the robot endpoint tells a world's live events."""

    active: bool

    def sent(self, sender: str, kind: Kind, to: str, result: SendResult) -> None:
        """A send and what it caused."""


class WorldView(Protocol):
    """What a bound world gives a connection: its model and its events."""

    @property
    def core(self) -> CommSystem:
        """The world's model."""

    @property
    def events(self) -> Any:
        """The world's live events (``Events`` for the robot endpoint)."""


def _nothing(value: object) -> None:
    """A continuation that does nothing."""


class TokenBucket:
    """Messages per second with a burst allowance (``--rate-limit``, ``--rate-burst``);
    time from the injected ``clock``."""

    def __init__(self, rate: float, burst: int, clock: Callable[[], float]) -> None:
        self.rate, self.burst, self.clock = rate, burst, clock
        self.tokens = float(burst)
        self.stamp = clock()

    def take(self) -> bool:
        """Take one token; False when the bucket is empty."""
        now = self.clock()
        self.tokens = min(self.burst, self.tokens + (now - self.stamp) * self.rate)
        self.stamp = now
        if self.tokens < 1:
            return False
        self.tokens -= 1
        return True


class RobotConnection(Connection):
    """One robot: register (or resume), send, join and leave groups, ping, bye.

    A ``send`` is one pass: msgspec decodes and validates the frame (``content`` stays
    the sender's bytes), ``_on_send`` calls the core, and the copies it made due are
    delivered once per read (one ``Deliver`` request).
    """

    endpoint = "robot"

    def __init__(
        self,
        limits: Limits,
        *,
        clock: Callable[[], float],
        count: Callable[[str], None] = count_nowhere,
    ) -> None:
        super().__init__(limits, clock=clock, count=count)
        self.name: str | None = None
        self._name = ""  # for the send path, without an Optional check
        self.step_markers = False
        self.radio_metadata = False
        self.bucket: TokenBucket | None = None
        # Receivers to deliver to once this read is handled, in the order named (a
        # receiver named twice is delivered to once: the world's round dedupes).
        self._due: list[str] = []
        # The largest content whose deliver frame fits what clients are held to accept.
        self.max_content = frames.max_content_bytes(limits.max_name_length)

    def decode_hello(self, payload: bytes) -> frames.Hello:
        """msgspec's hello, else fatal ``bad_hello`` or ``hello_required``."""
        return decode_hello(frames.CLIENT_FRAMES, frames.Hello, payload)

    def on_hello(self, frame: frames.Hello) -> None:
        """Check the token and bind the world, then register."""
        bind = Bind(self.next_id(), self.endpoint, frame.token, frame.world)
        self.request(bind, lambda world: self._register(frame, world))

    def _register(self, frame: frames.Hello, world: WorldView) -> None:
        self.world = world
        core = world.core
        try:
            resumed = core.register(frame.name, frame.comm_type)
        except InvalidArgumentError as exc:  # the hello's own fields: reported as its code
            raise ProtocolError(f"bad hello: {exc.message}", code="bad_hello") from exc
        self.name, self._name, self.step_markers = frame.name, frame.name, frame.step_markers
        if frame.radio_metadata:
            self.radio_metadata = True
            core.enable_metadata()
        limits = self.limits
        if limits.rate_limit:
            self.bucket = TokenBucket(limits.rate_limit, limits.rate_burst, self.clock)
        attach = Attach(self.next_id(), frame.name)
        self.request(attach, lambda _: self._welcome(frame, resumed))

    def _welcome(self, frame: frames.Hello, resumed: bool) -> None:
        log.info("registered", name=frame.name, comm_type=frame.comm_type, resumed=resumed)
        welcome = {
            "type": "welcome",
            "name": frame.name,
            "comm_type": frame.comm_type,
            "tick": self.world.core.tick,
            "resumed": resumed,
            "endpoint": "robot",  # which endpoint answered, as the other two welcomes say
        }
        self.send(welcome)
        self.opened()
        self.request(Deliver(self.next_id(), (frame.name,)), _nothing)

    def handle_batch(self, payloads: list[bytes]) -> None:
        """The frames of one read, then the deliveries they made due, in one go.

        The loop is the whole dispatch of a ``send`` (decode, then ``_on_send``); a
        fatal error ends the session once the batch's deliveries are handed out, any
        other refusal only this frame.
        """
        decode, on_send, send_type = frames.CLIENT_FRAMES.decode_raw, self._on_send, frames.Send
        for payload in payloads:
            try:
                frame = decode(payload)
                if type(frame) is send_type:
                    on_send(frame)
                    continue  # a send never closes the session: no check below
                self._on_other(frame)
            except (msgspec.MsgspecError, RecursionError) as exc:
                error = frames.CLIENT_FRAMES.error(exc, payload)
                if error.fatal:
                    self.batch_failed(error)
                    break
                self.reject(error)
            except CommServerError as exc:
                if exc.fatal:
                    self.batch_failed(exc)
                    break
                self.reject(exc)
            except Exception as exc:
                self.batch_bug(exc)
                break
            if self.state is not OPEN:
                break
        self.end_batch()
        self.finish_batch()

    def on_frame(self, payload: bytes) -> None:
        """One frame of the hello's read (the rest of it after hello)."""
        frame = frames.CLIENT_FRAMES(payload)
        if type(frame) is frames.Send:
            self._on_send(frame)
        else:
            self._on_other(frame)

    def end_batch(self) -> None:
        """Deliver what the read's sends made due (``soon``: in the turn's round)."""
        if self._due:
            due, self._due = self._due, []
            self.request(Deliver(self.next_id(), due, soon=True), _nothing)

    def _on_send(self, frame: frames.Send) -> None:
        # The sender is always this connection's name: any 'from' key was ignored.
        if self.bucket is not None and not self.bucket.take():
            self.count("messages.rate_limited")
            raise RateLimitedError(f"more than {self.limits.rate_limit} messages per second")
        to, group, content = frame.to, frame.group, frame.content
        if group is not None and to is None:
            kind, to = MULTICAST, check_name(group, "group", self.limits.max_name_length)
        elif to is None or group is not None:
            raise invalid("a send needs exactly one of 'to' (a robot or 'broadcast') and 'group'")
        else:
            kind = BROADCAST if to == BROADCAST_ADDRESS else P2P
        if len(content) > self.max_content:
            raise invalid(
                f"'content' is {len(content)} bytes; at most {self.max_content} fit"
                " in a deliver frame"
            )
        try:  # frames.check_content, inline: a call less per send
            frames.decode_content(content)
        except (msgspec.MsgspecError, RecursionError) as exc:
            raise frames.content_error(exc) from None
        world = self.world
        result = world.core.send(self._name, kind, to, content)
        events = world.events
        if events is not None and events.active:  # live flashes and drops
            events.sent(self._name, kind, to, result)
        if due := result.due_now:
            self._due += due

    def _on_other(self, frame: frames.ClientFrame) -> None:
        """join, leave, ping, get_tx_queue and bye (a second hello is refused)."""
        core, name = self.world.core, self._name
        if isinstance(frame, frames.Join):
            core.add_to_group(frame.group, name)
            self.send({"type": "joined", "group": frame.group})
        elif isinstance(frame, frames.Leave):
            core.remove_from_group(frame.group, name)
            self.send({"type": "left", "group": frame.group})
        elif isinstance(frame, frames.Ping):
            self.send({"type": "pong", "id": frame.id})
        elif isinstance(frame, frames.GetTxQueue):
            view = core.get_tx_queue(name)
            del view["name"]
            self.send({"type": "tx_queue", **view})
        elif isinstance(frame, frames.Bye):
            self.bye()
        elif isinstance(frame, frames.Hello):
            raise invalid("hello was already received")


class EnvironmentConnection(Connection):
    """The environment (the simulator that owns time and the world): ticks and geometry;
    one at a time per world."""

    endpoint = "environment"

    def decode_hello(self, payload: bytes) -> environment.Hello:
        """The first frame, decoded by msgspec: hello, else ``hello_required``."""
        return decode_hello(environment.CLIENT_FRAMES, environment.Hello, payload)

    def on_hello(self, frame: environment.Hello) -> None:
        """Check the token, bind the world, then take its one environment place."""
        bind = Bind(self.next_id(), self.endpoint, frame.token, frame.world)
        self.request(bind, self._attach)

    def _attach(self, world: WorldView) -> None:
        self.world = world
        self.request(Attach(self.next_id()), self._attached)

    def _attached(self, free: bool) -> None:
        if not free:
            raise ProtocolError("another environment is connected", code="environment_busy")
        tick = self.world.core.tick
        log.info("environment_attached", tick=tick)
        self.send({"type": "welcome", "tick": tick, "endpoint": "environment"})
        self.opened()

    def on_frame(self, payload: bytes) -> None:
        """tick: geometry, clock, deliveries, then tick_ack; update: geometry only."""
        frame = environment.CLIENT_FRAMES(payload)
        core = self.world.core
        if isinstance(frame, environment.Tick):
            if frame.tick <= core.tick:  # checked first: the whole frame is then ignored
                raise TickNotIncreasingError(frame.tick, core.tick)
            core.update_geometry(frame.distances or (), frame.positions, frame.obstructions)
            tick = frame.tick
            self.request(RunTick(self.next_id(), tick), lambda n: self._tick_ack(tick, n))
        elif isinstance(frame, environment.Update):
            core.update_geometry(frame.distances or (), frame.positions, frame.obstructions)
            self.send({"type": "update_ack"})
        else:
            raise ProtocolError("hello was already received", code="invalid_message", fatal=False)

    def _tick_ack(self, tick: int, delivered: int) -> None:
        self.send({"type": "tick_ack", "tick": tick, "delivered": delivered})


class ControlConnection(Connection):
    """One control panel (several may be connected): requests naming an op, each
    answered by a response with its id."""

    endpoint = "control"

    def decode_hello(self, payload: bytes) -> control_frames.Hello:
        """The first frame: a hello, else ``hello_required`` (``bad_hello`` if invalid)."""
        try:
            frame = unpack(payload)
        except ProtocolError as exc:
            if exc.fatal:
                raise
            frame = {}  # a map without a string type: not a hello either
        if frame.get("type") != "hello":
            raise ProtocolError("the first frame must be hello", code="hello_required")
        try:
            hello = validate(control_frames.WIRE_FRAMES, frame)
        except ProtocolError as exc:
            raise ProtocolError(exc.message, code="bad_hello") from exc
        assert isinstance(hello, control_frames.Hello)
        return hello

    def on_hello(self, frame: control_frames.Hello) -> None:
        """Check the token and bind the world."""
        bind = Bind(self.next_id(), self.endpoint, frame.token, frame.world)
        self.request(bind, self._welcome)

    def _welcome(self, world: WorldView) -> None:
        self.world = world
        self.send({"type": "welcome", "tick": world.core.tick, "endpoint": "control"})
        self.opened()

    def on_frame(self, payload: bytes) -> None:
        """Run one op and answer with the same id; every request gets a response."""
        frame = validate(control_frames.WIRE_FRAMES, unpack(payload))
        if not isinstance(frame, control_frames.RawRequest):
            raise ProtocolError("hello was already received", code="invalid_message", fatal=False)
        try:
            request = control_frames.check_request(frame)
        except control_frames.BadRequest as exc:
            self._refuse(exc.request_id, frame.op, exc)
            return
        rid, op = request.id, request.op
        self.request(
            RunOp(self.next_id(), op, request.args),
            lambda result: self._answer(rid, result),
            lambda exc: self._refuse(rid, op, exc),
        )

    def _answer(self, request_id: int | str, result: object) -> None:
        self.send({"type": "response", "id": request_id, "ok": True, "result": result})

    def _refuse(self, request_id: int | str | None, op: object, exc: CommServerError) -> None:
        shown = op if isinstance(op, str) and len(op) <= 64 else "?"  # the log stays bounded
        log.warning("control_refused", op=shown, code=exc.code, error=exc.message)
        self.count(f"errors.{exc.code}")
        error = {"code": exc.code, "message": exc.message}
        self.send({"type": "response", "id": request_id, "ok": False, "error": error})


ENDPOINTS: dict[str, type[Connection]] = {
    "robot": RobotConnection,
    "environment": EnvironmentConnection,
    "control": ControlConnection,
}
