"""``Connection``, bytes in and bytes out: the connection protocol without a socket.

Each rule of protocol/*.md ("Connection") as a unit test over the reference driver
(tests/protocol/driver.py): hello first, fatal versus non-fatal, the final frame is
the last, a kick mid-stream, bye and EOF, the deadlines, and the table itself.
"""

from __future__ import annotations

import itertools

import msgpack
import pytest
from hypothesis import given
from hypothesis import strategies as st

from commserver.exceptions import CommServerError
from commserver.protocol.connection import (
    TRANSITIONS,
    Deliver,
    Event,
    Limits,
    LocalProtocolError,
    RunOp,
    State,
    Timer,
)
from commserver.protocol.framing import HEADER, FrameDecoder
from tests.protocol.driver import Driver, Hub, frame

HELLO = {"type": "hello", "name": "a", "comm_type": 7}


def robot(hub: Hub, name: str = "a", **hello: object) -> Driver:
    """A robot that said hello (its welcome read)."""
    driver = hub.connect("robot")
    driver.frames({**HELLO, "name": name, **hello})
    (welcome,) = driver.read()
    assert welcome["type"] == "welcome"
    assert driver.conn.state is State.OPEN
    return driver


def errors(driver: Driver) -> list[tuple[str, str]]:
    return [(f["code"], f["message"]) for f in driver.read() if f["type"] == "error"]


# --- hello first ----------------------------------------------------------------------
def test_a_welcome_answers_the_hello_and_opens() -> None:
    hub = Hub()
    driver = hub.connect("robot")
    assert driver.conn.next_deadline() is not None  # the handshake's
    driver.frames(HELLO)
    assert driver.read() == [
        {
            "type": "welcome",
            "name": "a",
            "comm_type": 7,
            "tick": 0,
            "resumed": False,
            "endpoint": "robot",
        }
    ]
    assert driver.conn.state is State.OPEN
    assert not driver.conn.close_expected()
    assert [type(r).__name__ for r in driver.performed] == ["Bind", "Attach", "Deliver"]


@pytest.mark.parametrize("endpoint", ["robot", "environment", "control"])
def test_any_other_first_frame_is_refused_and_closes(endpoint: str) -> None:
    driver = Hub().connect(endpoint)
    driver.frames({"type": "ping"}, HELLO)
    assert errors(driver) == [("hello_required", "the first frame must be hello")]
    assert driver.conn.close_expected()
    assert driver.conn.sealed
    assert driver.performed == []  # the hello behind it was never looked at


@pytest.mark.parametrize("endpoint", ["robot", "environment", "control"])
def test_a_first_frame_that_is_not_msgpack_is_not_msgpack(endpoint: str) -> None:
    driver = Hub().connect(endpoint)
    driver.feed(HEADER.pack(1) + b"\xc1")
    ((code, message),) = errors(driver)
    assert code == "not_msgpack"
    assert message.startswith("the frame is not valid msgpack")
    assert driver.conn.state is State.CLOSING


def test_a_bad_hello_names_its_field() -> None:
    driver = Hub().connect("robot")
    driver.frames({"type": "hello", "name": 5, "comm_type": 7})
    ((code, message),) = errors(driver)
    assert code == "bad_hello"
    assert "'name'" in message


def test_a_wrong_token_is_unauthorized_and_nothing_is_registered() -> None:
    hub = Hub(token="secret")
    driver = hub.connect("robot")
    driver.frames({**HELLO, "token": "wrong"})
    assert errors(driver) == [("unauthorized", "a valid robot token is required")]
    assert hub.world.core.list_robots() == []
    assert hub.counters["errors.unauthorized"] == 1


def test_a_second_hello_is_a_non_fatal_invalid_message() -> None:
    driver = robot(Hub())
    driver.frames(HELLO, {"type": "ping", "id": 1})
    assert driver.read() == [
        {"type": "error", "code": "invalid_message", "message": "hello was already received"},
        {"type": "pong", "id": 1},
    ]


def test_frames_behind_the_hello_in_one_read_are_handled_after_it() -> None:
    driver = Hub().connect("robot")
    driver.frames(HELLO, {"type": "ping", "id": 7})
    assert [f["type"] for f in driver.read()] == ["welcome", "pong"]


def test_a_second_environment_is_busy() -> None:
    hub = Hub()
    first = hub.connect("environment")
    first.frames({"type": "hello"})
    assert first.read() == [{"type": "welcome", "tick": 0, "endpoint": "environment"}]
    second = hub.connect("environment")
    second.frames({"type": "hello"})
    assert errors(second) == [("environment_busy", "another environment is connected")]


# --- fatal and non-fatal --------------------------------------------------------------
def test_a_non_fatal_error_answers_and_the_connection_goes_on() -> None:
    hub = Hub()
    driver = robot(hub)
    driver.frames({"type": "warp"}, {"type": "ping", "id": 2})
    assert driver.read() == [
        {"type": "error", "code": "unknown_type", "message": "unknown frame type 'warp'"},
        {"type": "pong", "id": 2},
    ]
    assert driver.conn.state is State.OPEN
    assert hub.counters["errors.unknown_type"] == 1


def test_a_fatal_error_is_the_final_frame_and_the_rest_of_the_read_is_dropped() -> None:
    driver = robot(Hub())
    driver.feed(frame(type="ping", id=1) + HEADER.pack(1) + b"\xc1" + frame(type="ping", id=2))
    frames = driver.read()
    assert [f["type"] for f in frames] == ["pong", "error"]
    assert frames[1]["code"] == "not_msgpack"
    assert driver.conn.close_expected()


def test_a_bad_length_is_fatal_before_the_reads_frames_are_handled() -> None:
    driver = robot(Hub())
    driver.feed(frame(type="ping", id=1) + HEADER.pack(0))
    assert errors(driver) == [("bad_frame", "frame length 0: a frame holds one msgpack map")]


def test_an_oversize_frame_is_refused_at_its_header() -> None:
    hub = Hub()
    driver = hub.connect("robot", Limits(max_frame_bytes=100))
    driver.feed(HEADER.pack(101))
    assert errors(driver) == [
        ("frame_too_large", "frame of 101 bytes exceeds the limit of 100 bytes")
    ]


def test_deliveries_of_a_batch_go_out_before_its_fatal_error() -> None:
    hub = Hub()
    a, b = robot(hub, "a"), robot(hub, "b")
    a.hold = True
    a.feed(frame(type="send", to="b", content=1) + HEADER.pack(1) + b"\xc1")
    assert isinstance(a.conn.pending_request, Deliver)
    assert not a.conn.sealed
    assert a.read() == []
    a.hold = False
    a.pump()
    assert [f["content"] for f in b.read()] == [1]
    assert [code for code, _ in errors(a)] == ["not_msgpack"]


def test_our_bug_is_internal_error_with_no_detail() -> None:
    hub = Hub()
    driver = hub.connect("control")
    driver.frames({"type": "hello"})
    driver.read()

    def broken(args: dict[str, object]) -> object:
        raise KeyError("secret detail")

    hub.ops["stats"] = broken
    with pytest.raises(KeyError):  # the reference driver only turns CommServerErrors in
        driver.frames({"type": "request", "id": 1, "op": "stats"})
    request = driver.conn.pending_request
    assert isinstance(request, RunOp)
    driver.conn.complete(request.id, error=KeyError("secret detail"))
    driver.pump()
    assert errors(driver) == [("internal_error", "the server failed to handle a frame")]


# --- requests -------------------------------------------------------------------------
def test_a_control_request_is_answered_with_its_id() -> None:
    hub = Hub()
    hub.ops["stats"] = lambda args: {"tick": 0}
    driver = hub.connect("control")
    driver.frames({"type": "hello"}, {"type": "request", "id": "x", "op": "stats"})
    assert driver.read()[1] == {"type": "response", "id": "x", "ok": True, "result": {"tick": 0}}


def test_a_refused_op_is_a_failed_response_and_the_panel_goes_on() -> None:
    hub = Hub()

    def refuse(args: dict[str, object]) -> object:
        raise CommServerError("no such thing", code="unknown_op")

    hub.ops["nope"] = refuse
    driver = hub.connect("control")
    driver.frames({"type": "hello"}, {"type": "request", "id": 3, "op": "nope"})
    error = {"code": "unknown_op", "message": "no such thing"}
    assert driver.read()[1] == {"type": "response", "id": 3, "ok": False, "error": error}
    assert driver.conn.state is State.OPEN


def test_a_request_without_a_usable_id_is_answered_with_id_null() -> None:
    driver = Hub().connect("control")
    driver.frames({"type": "hello"}, {"type": "request", "id": [1], "op": "stats"})
    response = driver.read()[1]
    assert response["id"] is None
    assert response["error"]["code"] == "invalid_message"


def test_frames_wait_behind_a_pending_request_in_order() -> None:
    hub = Hub()
    hub.ops["a"] = lambda args: "A"
    hub.ops["b"] = lambda args: "B"
    driver = hub.connect("control")
    driver.frames({"type": "hello"})
    driver.read()
    driver.hold = True
    driver.frames({"type": "request", "id": 1, "op": "a"}, {"type": "request", "id": 2, "op": "b"})
    first = driver.conn.pending_request
    assert isinstance(first, RunOp)
    assert first.op == "a"
    assert driver.read() == []
    driver.conn.complete(first.id, "A")
    second = driver.conn.pending_request
    assert isinstance(second, RunOp)
    assert second.op == "b"
    driver.conn.complete(second.id, "B")
    driver.pump()
    assert [f["result"] for f in driver.read()] == ["A", "B"]


def test_a_tick_is_run_then_acknowledged() -> None:
    hub = Hub()
    env = hub.connect("environment")
    env.frames({"type": "hello"}, {"type": "tick", "tick": 3}, {"type": "tick", "tick": 3})
    assert env.read()[1:] == [
        {"type": "tick_ack", "tick": 3, "delivered": 0},
        {
            "type": "error",
            "code": "tick_not_increasing",
            "message": "tick 3 is not greater than the current tick 3",
        },
    ]
    assert hub.ticks == [3]


# --- kick, bye, EOF: the close --------------------------------------------------------
def test_a_kick_is_the_final_frame_and_nothing_follows_it() -> None:
    hub = Hub()
    driver = robot(hub)
    driver.conn.kick("removed", "the control panel removed this robot")
    driver.pump()
    assert errors(driver) == [("removed", "the control panel removed this robot")]
    assert driver.conn.close_expected()
    assert driver.conn.sealed
    driver.frames({"type": "ping", "id": 1})  # read in the linger: discarded
    driver.conn.kick("shutting_down", "later")  # the first reason stands
    assert driver.read() == []
    assert driver.conn.data_to_send() == []


def test_a_kick_mid_request_drops_the_answer() -> None:
    hub = Hub()
    hub.ops["slow"] = lambda args: "late"
    driver = hub.connect("control")
    driver.frames({"type": "hello"})
    driver.read()
    driver.hold = True
    driver.frames({"type": "request", "id": 1, "op": "slow"}, {"type": "request", "id": 2})
    request = driver.conn.pending_request
    assert request is not None
    driver.conn.kick("world_removed", "the world 'w' was removed")
    driver.conn.complete(request.id, "late")  # it finishes after all
    assert driver.conn.pending_request is None
    driver.pump()
    assert driver.read() == [
        {"type": "error", "code": "world_removed", "message": "the world 'w' was removed"}
    ]


def test_a_kick_before_hello_needs_no_read() -> None:
    driver = Hub().connect("robot")
    driver.conn.kick("server_full", "the robot endpoint is at its connection limit")
    driver.pump()
    assert driver.conn.state is State.CLOSING
    assert driver.conn.next_deadline() is None
    assert errors(driver) == [("server_full", "the robot endpoint is at its connection limit")]


def test_bye_closes_without_a_frame_after_delivering_the_reads_sends() -> None:
    hub = Hub()
    a, b = robot(hub, "a"), robot(hub, "b")
    a.frames({"type": "send", "to": "b", "content": 5}, {"type": "bye"}, {"type": "ping"})
    assert a.read() == []  # no pong: the ping came after bye
    assert [f["content"] for f in b.read()] == [5]
    assert a.conn.close_expected()
    assert not a.conn.sealed


@pytest.mark.parametrize("opened", [False, True])
def test_eof_closes_quietly(opened: bool) -> None:
    hub = Hub()
    driver = robot(hub) if opened else hub.connect("robot")
    driver.eof()
    assert driver.conn.state is State.CLOSING
    assert driver.read() == []


def test_eof_in_closing_is_fine_and_in_closed_is_a_local_error() -> None:
    driver = robot(Hub())
    driver.conn.kick("removed", "bye")
    driver.eof()
    driver.conn.connection_closed()
    assert driver.conn.state is State.CLOSED
    with pytest.raises(LocalProtocolError):
        driver.conn.receive_eof()
    with pytest.raises(LocalProtocolError):
        driver.conn.receive_data(b"x")


def test_eof_mid_frame_closes_quietly() -> None:
    driver = robot(Hub())
    driver.feed(frame(type="ping")[:-1])
    driver.eof()
    assert driver.conn.close_expected()
    assert driver.read() == []


# --- deadlines ------------------------------------------------------------------------
def test_the_handshake_deadline_then_handshake_timeout() -> None:
    hub = Hub()
    driver = hub.connect("robot", Limits(handshake_timeout=5))
    assert driver.conn.next_deadline() == (Timer.HANDSHAKE, 105.0)
    hub.clock.now = 105.0
    driver.conn.timer_expired(Timer.HANDSHAKE)
    driver.pump()
    assert errors(driver) == [("handshake_timeout", "no hello within the handshake timeout")]


def test_a_half_frame_has_a_deadline_from_its_first_read() -> None:
    hub = Hub()
    driver = robot(hub)
    assert driver.conn.next_deadline() is None  # between frames: no idle timer
    ping = frame(type="ping")
    driver.feed(ping[:2])
    assert driver.conn.next_deadline() == (Timer.FRAME, 130.0)
    hub.clock.now = 120.0
    driver.feed(ping[2:3])  # a trickle does not move it (slowloris)
    assert driver.conn.next_deadline() == (Timer.FRAME, 130.0)
    driver.conn.timer_expired(Timer.FRAME)
    driver.pump()
    assert errors(driver) == [
        ("frame_timeout", "a frame was not completed within the frame timeout")
    ]


def test_a_timer_that_no_longer_applies_is_ignored() -> None:
    driver = robot(Hub())
    driver.conn.timer_expired(Timer.HANDSHAKE)
    driver.conn.timer_expired(Timer.FRAME)
    assert driver.conn.state is State.OPEN
    assert driver.read() == []


# --- the rate bucket, on the injected clock ----------------------------------------
def test_the_rate_bucket_refuses_past_its_burst_until_time_refills_it() -> None:
    hub = Hub()
    driver = hub.connect("robot", Limits(rate_limit=1.0, rate_burst=2))
    driver.frames(HELLO)
    driver.read()
    send = {"type": "send", "to": "nobody", "content": 1}
    driver.frames(send, send, send)
    assert errors(driver) == [("rate_limited", "more than 1.0 messages per second")]
    hub.clock.now += 1.0
    driver.frames(send)
    assert errors(driver) == []
    assert hub.counters["messages.rate_limited"] == 1


# --- the table ------------------------------------------------------------------------
def test_every_state_but_closed_can_close_and_closed_is_final() -> None:
    assert TRANSITIONS[State.CLOSED] == {}
    for state in (State.AWAIT_HELLO, State.OPEN, State.CLOSING):
        assert TRANSITIONS[state][Event.CLOSED] is State.CLOSED
    assert Event.HELLO in TRANSITIONS[State.AWAIT_HELLO]
    assert all(Event.HELLO not in TRANSITIONS[s] for s in (State.OPEN, State.CLOSING))


def test_inputs_outside_the_table_are_local_errors() -> None:
    driver = robot(Hub())
    driver.eof()
    with pytest.raises(LocalProtocolError, match="data after EOF"):
        driver.conn.receive_data(b"x")
    with pytest.raises(LocalProtocolError, match="no pending request"):
        driver.conn.complete(99, None)
    driver.conn.connection_closed()
    with pytest.raises(LocalProtocolError):
        driver.conn.connection_closed()
    with pytest.raises(LocalProtocolError):
        driver.conn.timer_expired(Timer.FRAME)


def test_feeding_while_a_request_is_pending_is_a_local_error() -> None:
    driver = Hub().connect("robot")
    driver.hold = True
    driver.frames(HELLO)
    assert driver.conn.pending_request is not None
    with pytest.raises(LocalProtocolError, match="pending"):
        driver.conn.receive_data(frame(type="ping"))
    with pytest.raises(LocalProtocolError, match="pending"):
        driver.conn.receive_eof()


def test_a_robot_batch_asks_for_one_delivery() -> None:
    hub = Hub()
    a, b = robot(hub, "a"), robot(hub, "b")
    a.hold = True
    a.frames(*[{"type": "send", "to": "b", "content": i} for i in range(3)])
    request = a.conn.pending_request
    assert isinstance(request, Deliver)
    assert set(request.names) == {"b"}
    assert request.soon  # a read's sends: the driver may share the turn's round
    a.hold = False
    a.pump()
    assert [f["content"] for f in b.read()] == [0, 1, 2]


def test_a_batchs_delivery_names_its_receivers_in_send_order() -> None:
    """The world's round goes to receivers in the order the sends named them (a name
    twice is the round's to dedupe); a welcome's delivery is not deferred."""
    hub = Hub()
    a, _, _ = robot(hub, "a"), robot(hub, "b"), robot(hub, "c")
    a.hold = True
    a.frames(*[{"type": "send", "to": to, "content": 0} for to in "cbc"])
    request = a.conn.pending_request
    assert isinstance(request, Deliver)
    assert (list(request.names), request.soon) == (["c", "b", "c"], True)
    a.hold = False
    a.pump()
    welcome = next(r for r in a.performed if isinstance(r, Deliver))
    assert (list(welcome.names), welcome.soon) == (["a"], False)


# --- garbage, byte-wise, whole: one outcome -------------------------------------------
SCRIPT = (
    frame(**HELLO)
    + frame(type="join", group="g")
    + frame(type="warp")
    + frame(type="send", to="b", content=[1, {"k": 2}])
    + frame(type="ping", id="p")
    + frame(type="get_tx_queue")
    + frame(type="send", group="g", content="x")
    + frame(type="leave", group="g")
)


def run(chunks: list[bytes]) -> tuple[list[object], list[object]]:
    """What robot a (fed ``chunks``) and robot b (its receiver) read."""
    hub = Hub()
    b = robot(hub, "b")
    b.frames({"type": "join", "group": "g"})
    b.read()
    a = hub.connect("robot")
    for chunk in chunks:
        a.feed(chunk)
    return frames_of(a.wire), frames_of(b.wire)


def frames_of(wire: list[bytes]) -> list[object]:
    decoder = FrameDecoder()
    decoder.receive_data(b"".join(wire))
    return [msgpack.unpackb(p) for p in decoder.frames_received()]


WHOLE = run([SCRIPT])


def test_the_script_answers_every_frame() -> None:
    answers, delivered = WHOLE
    kinds = [f["type"] for f in answers]  # type: ignore[index]
    assert kinds == ["welcome", "joined", "error", "pong", "tx_queue", "left"]
    assert [f["content"] for f in delivered] == [[1, {"k": 2}], "x"]  # type: ignore[index]


def test_byte_wise_feeding_is_whole_feeding() -> None:
    assert run([SCRIPT[i : i + 1] for i in range(len(SCRIPT))]) == WHOLE


@given(st.sets(st.integers(1, len(SCRIPT) - 1), max_size=12))
def test_any_split_is_whole_feeding(cuts: set[int]) -> None:
    points = [0, *sorted(cuts), len(SCRIPT)]
    assert run([SCRIPT[a:b] for a, b in itertools.pairwise(points)]) == WHOLE


@given(st.binary(max_size=200))
def test_garbage_never_escapes_as_an_exception(data: bytes) -> None:
    for endpoint in ("robot", "environment", "control"):
        driver = Hub().connect(endpoint)
        driver.feed(data)
        for f in frames_of(driver.wire):
            assert f["type"] == "error"  # type: ignore[index]
        if driver.conn.sealed:
            assert driver.conn.close_expected()
