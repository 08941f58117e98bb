"""msgpack codec: round trips, and one ProtocolError for every bad payload."""

from __future__ import annotations

import math

import msgpack
import msgspec
import pytest
from hypothesis import given
from hypothesis import strategies as st

from commserver.core import Copy, Kind, Message
from commserver.core.types import CopyMeta
from commserver.exceptions import ProtocolError
from commserver.protocol import control_frames as control
from commserver.protocol import environment, robot
from commserver.protocol.codec import decode, pack, unpack
from commserver.protocol.framing import FrameDecoder

SCALARS = (
    st.none()
    | st.booleans()
    | st.integers(-(2**63), 2**64 - 1)
    | st.text()
    | st.binary()
    | st.floats(allow_nan=False)
)
CONTENT = st.recursive(
    SCALARS,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(), inner, max_size=4),
    max_leaves=20,
)
# Map keys of any kind at any depth: integers, and arrays (msgpack-python packs a
# tuple key as an array), which C++, Rust and Lua users serialise all the time.
INT64 = st.integers(-(2**63), 2**64 - 1)
KEY = st.text() | INT64 | st.tuples(INT64, st.text())
ANY_KEYS = st.recursive(
    SCALARS,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(KEY, inner, max_size=4),
    max_leaves=20,
)


def send_payload(content_bytes: bytes) -> bytes:
    """A send frame whose content is exactly these msgpack bytes."""
    return b"\x83\xa4type\xa4send\xa2to\xa1b\xa7content" + content_bytes


@given(CONTENT)
def test_send_content_round_trips(content: object) -> None:
    frame = robot.CLIENT_FRAMES(pack({"type": "send", "to": "b", "content": content}))
    assert isinstance(frame, robot.Send)
    assert msgpack.unpackb(bytes(frame.content), raw=False) == content


@given(ANY_KEYS)
def test_content_with_any_keys_at_any_depth_passes_through_byte_identical(
    content: object,
) -> None:
    encoded = msgpack.packb(content, use_bin_type=True)
    frame = robot.CLIENT_FRAMES(send_payload(encoded))
    assert isinstance(frame, robot.Send)
    copy = Copy(Message("a", Kind.P2P, "b", frame.content, 0, 3), "b", 4)
    deliver = robot.encode_deliver(copy)
    assert deliver.endswith(b"\xa7content" + encoded)
    # msgspec decodes an array key to a tuple, as the content was built.
    assert msgspec.msgpack.decode(deliver[4:])["content"] == content


@pytest.mark.parametrize(
    "encoded",
    [
        b"\x81\x01\xa1x",  # {1: "x"}: the report's own bytes
        b"\x81\x92\x01\x02\xc0",  # {[1, 2]: nil}: an array key
        b"\x91\x81\xd0\xff\x81\x00\xa0",  # [{-1: {0: ""}}]: int keys, nested
        b"\xca\x3f\xc0\x00\x00",  # float32 1.5 stays float32 (4 bytes, not 8)
        b"\xd9\x01a",  # str8 "a" stays str8, though fixstr would be shorter
        b"\xd6\xff\x00\x00\x00\x00",  # the timestamp extension, not a datetime
        b"\xc7\x01\x05\x00",  # an application extension type
    ],
)
def test_content_bytes_come_back_untouched(encoded: bytes) -> None:
    frame = robot.CLIENT_FRAMES(send_payload(encoded))
    assert isinstance(frame, robot.Send)
    assert bytes(frame.content) == encoded


@given(
    st.integers(0, 2**40),
    st.dictionaries(
        st.text(min_size=1),
        st.tuples(st.floats(-1e6, 1e6), st.floats(-1e6, 1e6)).map(list),
        max_size=5,
    ),
)
def test_tick_round_trips(tick: int, positions: dict[str, list[float]]) -> None:
    frame = environment.CLIENT_FRAMES(pack({"type": "tick", "tick": tick, "positions": positions}))
    assert frame.positions is not None
    as_lists = {name: list(p) for name, p in frame.positions.items()}
    assert (frame.type, frame.tick, as_lists) == ("tick", tick, positions)


def test_unknown_keys_are_ignored() -> None:
    frame = robot.CLIENT_FRAMES(pack({"type": "bye", "extra": [1, 2]}))
    assert frame == robot.Bye()


@pytest.mark.parametrize(
    ("payload", "code"),
    [
        (b"\xc1", "not_msgpack"),  # the never-used byte
        (pack({"type": "bye"}) + b"\x00", "not_msgpack"),  # trailing garbage
        (msgpack.packb([1, 2]), "not_msgpack"),
        (msgpack.packb({"type": b"\xff\xfe"}, use_bin_type=False), "not_msgpack"),  # bad UTF-8
        (msgpack.packb({1: 2}), "not_msgpack"),
        (msgpack.packb({"no": "type"}), "invalid_message"),
        (msgpack.packb("[" * 10), "not_msgpack"),
    ],
)
def test_bad_payloads_raise_protocol_error(payload: bytes, code: str) -> None:
    for decoder in (unpack, robot.CLIENT_FRAMES):  # the generic path and the robots' one
        with pytest.raises(ProtocolError) as info:
            decoder(payload)
        assert info.value.code == code
        assert_for_a_person(info.value.message)


def assert_for_a_person(message: str) -> None:
    """One sentence, no library internals, never a bare prefix."""
    for internal in ("strict_map_key", "Value error", "Input should", "msgspec", "$."):
        assert internal not in message
    assert not message.rstrip().endswith(":"), message
    assert len(message) > 20, message


@pytest.mark.parametrize(
    "payload",
    [
        b"\x81\xa4type\xa4send" + b"\x91" * 5000 + b"\x00",  # trailing nesting
        b"\x82\xa4type\xa4send\xa7content" + b"\x91" * 5000 + b"\x00",  # deep content
    ],
)
def test_deep_nesting_is_refused_not_crashing(payload: bytes) -> None:
    for decoder in (unpack, robot.CLIENT_FRAMES):
        with pytest.raises(ProtocolError) as info:
            decoder(payload)
        assert info.value.code == "not_msgpack"
        assert_for_a_person(info.value.message)


def test_unknown_type_is_not_fatal() -> None:
    with pytest.raises(ProtocolError) as info:
        robot.CLIENT_FRAMES(pack({"type": "teleport"}))
    assert (info.value.code, info.value.fatal) == ("unknown_type", False)
    assert info.value.message == "unknown frame type 'teleport'"


HELLO = {"type": "hello", "name": "a"}


@pytest.mark.parametrize(
    ("frame", "message"),
    [
        (
            {**HELLO, "comm_type": "3"},
            "'comm_type' in the 'hello' frame must be an integer, not a string",
        ),
        (
            {**HELLO, "comm_type": 3.0},
            "'comm_type' in the 'hello' frame must be an integer, not a float",
        ),
        (
            {**HELLO, "comm_type": True},
            "'comm_type' in the 'hello' frame must be an integer, not a boolean",
        ),
        ({"type": "hello", "comm_type": 3}, "the 'hello' frame needs the field 'name'"),
        (
            {**HELLO, "name": "a" * 5000, "comm_type": 3},
            "'name' in the 'hello' frame must be a string of at most 4096 characters",
        ),
        (
            {"type": "join", "group": 5},
            "'group' in the 'join' frame must be a string, not an integer",
        ),
        (
            {"type": "ping", "id": 1.5},
            "'id' in the 'ping' frame must be an integer or a string or null, not a float",
        ),
        (
            {"type": "send", "to": "b", "group": ["g"]},
            "'group' in the 'send' frame must be a string or null, not an array",
        ),
        ({"no": "type"}, "a frame must have a string 'type'"),
        ({"type": 5}, "a frame must have a string 'type'"),
    ],
)
def test_invalid_robot_frames_name_the_field(frame: dict[str, object], message: str) -> None:
    with pytest.raises(ProtocolError) as info:
        robot.CLIENT_FRAMES(pack(frame))
    assert (info.value.code, info.value.fatal, info.value.message) == (
        "invalid_message",
        False,
        message,
    )
    assert_for_a_person(info.value.message)


@pytest.mark.parametrize("bad", [math.nan, math.inf, "1"])
def test_tick_distance_must_be_a_finite_number(bad: object) -> None:
    with pytest.raises(ProtocolError, match="distances"):
        environment.CLIENT_FRAMES(pack({"type": "tick", "tick": 1, "distances": [["a", "b", bad]]}))


def test_request_args_default_to_empty() -> None:
    frame = decode(control.CLIENT_FRAMES, pack({"type": "request", "id": 1, "op": "stats"}))
    assert frame == control.Request(id=1, op="stats", args={})


def test_deliver_frame_decodes_to_the_model() -> None:
    content = msgspec.Raw(pack({"x": 1}))
    copy = Copy(Message("a", Kind.MULTICAST, "team", content, 4, 7), "b", 9)
    decoder = FrameDecoder()
    decoder.receive_data(robot.encode_deliver(copy))
    payload = decoder.frames_received()[0]
    assert robot.SERVER_FRAMES(payload) == robot.Deliver("multicast", "a", "team", 7, 9, {"x": 1})
    assert msgpack.unpackb(payload) == {
        "type": "deliver",
        "kind": "multicast",
        "from": "a",
        "to": "team",
        "content": {"x": 1},
        "sent_tick": 7,
        "received_tick": 9,
    }


@pytest.mark.parametrize("name_limit", [1, 64, 255, 256, 4096])
def test_the_largest_content_fills_a_deliver_frame_exactly(name_limit: int) -> None:
    # The widest envelope: the longest kind, names at the limit, the largest ticks,
    # and radio metadata with every value at its widest.
    cap, name, wide = robot.max_content_bytes(name_limit), "n" * name_limit, 2**64 - 1
    content = msgspec.Raw(b"\xc6" + cap.to_bytes(4, "big") + b"x" * (cap - 5))  # bin32
    meta = CopyMeta(-1e300, -1e300, -1e300, -1e300, True, wide, wide, wide, wide)  # + transmit
    copy = Copy(Message(name, Kind.BROADCAST, name, content, 0, wide), name, wide, meta)
    frame = robot.encode_deliver(copy, metadata=True)
    assert len(frame) - 4 == robot.MAX_SERVER_FRAME_BYTES == 1 << 20
    assert len(robot.encode_deliver(copy)) < len(frame)  # without metadata: smaller
    assert len(content) == cap


@given(ANY_KEYS, st.integers(0, 2**40), st.integers(0, 2**40))
def test_a_batch_encodes_each_p2p_copy_as_encode_deliver_does(
    content: object, sent: int, received: int
) -> None:
    raw = msgspec.Raw(msgpack.packb(content, use_bin_type=True))
    messages = [Message("a", Kind.P2P, f"b{i}", raw, i, sent) for i in (1, 2)]
    copies = [Copy(m, m.to, received) for m in messages]
    assert robot.encode_delivers(copies, {}) == [robot.encode_deliver(c) for c in copies]


def test_a_batch_encodes_a_broadcast_once_per_received_tick() -> None:
    message = Message("a", Kind.BROADCAST, "broadcast", robot.NIL, 0, 3)
    copies = [Copy(message, "b", 4), Copy(message, "c", 4), Copy(message, "d", 5)]
    shared: robot.SharedFrames = {}
    first, second, later = robot.encode_delivers(copies, shared)
    assert (first is second, first == robot.encode_deliver(copies[0])) == (True, True)
    assert later == robot.encode_deliver(copies[2])
    assert shared == {id(message): (5, later)}  # the round's last tick of the message
