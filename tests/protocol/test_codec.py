"""msgpack codec: round trips, and one ProtocolError for every bad payload."""

from __future__ import annotations

import math

import msgpack
import pytest
from hypothesis import given
from hypothesis import strategies as st

from commserver.exceptions import ProtocolError
from commserver.protocol import control, environment, robot
from commserver.protocol.codec import decode, pack, unpack

CONTENT = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**63), 2**64 - 1)
    | st.text()
    | st.binary()
    | st.floats(allow_nan=False),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(), inner, max_size=4),
    max_leaves=20,
)


@given(CONTENT)
def test_send_content_round_trips(content: object) -> None:
    frame = decode(robot.CLIENT_FRAMES, pack({"type": "send", "to": "b", "content": content}))
    assert isinstance(frame, robot.Send)
    assert frame.content == content


@given(
    st.integers(0, 2**40),
    st.dictionaries(
        st.text(min_size=1),
        st.tuples(st.floats(-1e6, 1e6), st.floats(-1e6, 1e6)).map(list),
        max_size=5,
    ),
)
def test_tick_round_trips(tick: int, positions: dict[str, list[float]]) -> None:
    frame = decode(
        environment.CLIENT_FRAMES, pack({"type": "tick", "tick": tick, "positions": positions})
    )
    assert (frame.type, frame.tick, frame.positions) == ("tick", tick, positions)  # type: ignore[union-attr]


def test_unknown_keys_are_ignored() -> None:
    frame = decode(robot.CLIENT_FRAMES, pack({"type": "bye", "extra": [1, 2]}))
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
    with pytest.raises(ProtocolError) as info:
        unpack(payload)
    assert info.value.code == code


def test_deep_nesting_is_refused_not_crashing() -> None:
    payload = b"\x81\xa4type\xa4send" + b"\x91" * 5000 + b"\x00"
    with pytest.raises(ProtocolError) as info:
        unpack(payload)
    assert info.value.code == "not_msgpack"


def test_unknown_type_is_not_fatal() -> None:
    with pytest.raises(ProtocolError) as info:
        decode(robot.CLIENT_FRAMES, pack({"type": "teleport"}))
    assert (info.value.code, info.value.fatal) == ("unknown_type", False)


@pytest.mark.parametrize(
    ("frame", "field"),
    [
        ({"type": "hello", "name": "a", "comm_type": "3"}, "comm_type"),
        ({"type": "hello", "name": "a", "comm_type": 3.0}, "comm_type"),
        ({"type": "hello", "comm_type": 3}, "name"),
        ({"type": "send", "content": 1}, "exactly one of 'to'"),
        ({"type": "join", "group": 5}, "group"),
    ],
)
def test_invalid_robot_frames_name_the_field(frame: dict[str, object], field: str) -> None:
    with pytest.raises(ProtocolError, match=field) as info:
        decode(robot.CLIENT_FRAMES, pack(frame))
    assert info.value.code == "invalid_message"


@pytest.mark.parametrize("bad", [math.nan, math.inf, "1"])
def test_tick_distance_must_be_a_finite_number(bad: object) -> None:
    with pytest.raises(ProtocolError, match="distances"):
        decode(
            environment.CLIENT_FRAMES,
            pack({"type": "tick", "tick": 1, "distances": [["a", "b", bad]]}),
        )


def test_request_args_default_to_empty() -> None:
    frame = decode(control.CLIENT_FRAMES, pack({"type": "request", "id": 1, "op": "stats"}))
    assert frame == control.Request(id=1, op="stats", args={})


def test_hand_built_deliver_frame_matches_the_model() -> None:
    import msgpack as _msgpack

    from commserver.core import Copy, Kind, Message
    from commserver.protocol.framing import FrameDecoder

    copy = Copy(Message("a", Kind.MULTICAST, "team", {"x": 1}, 4, 7), "b", 9)
    decoder = FrameDecoder()
    decoder.receive_data(robot.encode_deliver(copy, _msgpack.Packer(use_bin_type=True)))
    frame = decode(robot.SERVER_FRAMES, decoder.frames_received()[0])
    assert frame == robot.Deliver.model_validate(
        {
            "kind": "multicast",
            "from": "a",
            "to": "team",
            "content": {"x": 1},
            "sent_tick": 7,
            "received_tick": 9,
        }
    )
