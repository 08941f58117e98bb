"""The environment's frames, decoded by msgspec, answer bad input as they always did.

Every case's (code, fatal, message) was recorded from the pydantic models this
endpoint used before (70b5c3a), so the move to one-pass decoding changed no word a
peer reads.  None: the frame is valid.
"""

from __future__ import annotations

import math
from typing import Any

import msgpack
import pytest
from hypothesis import given
from hypothesis import strategies as st

from commserver.exceptions import ProtocolError
from commserver.protocol import environment

NAN, INF = math.nan, math.inf
BIG = "x" * 5000
LONG_NAME = "x" * 300

# fmt: off
CASES: list[tuple[Any, tuple[str, bool, str] | None]] = [({'tick': '3', 'type': 'tick'},
  ('invalid_message', False, "'tick' in the 'tick' frame must be an integer, not a string")),
 ({'tick': True, 'type': 'tick'},
  ('invalid_message', False, "'tick' in the 'tick' frame must be an integer, not a boolean")),
 ({'tick': 1.5, 'type': 'tick'},
  ('invalid_message', False, "'tick' in the 'tick' frame must be an integer, not a float")),
 ({'type': 'tick'}, ('invalid_message', False, "the 'tick' frame needs the field 'tick'")),
 ({'type': 'tock'}, ('unknown_type', False, "unknown frame type 'tock'")),
 ({'type': 5}, ('invalid_message', False, "a frame must have a string 'type'")),
 ({'tick': 3}, ('invalid_message', False, "a frame must have a string 'type'")),
 ([1, 2], ('not_msgpack', True, 'a frame must be a msgpack map, not an array')),
 ({'positions': {'a': [1.0]}, 'tick': 3, 'type': 'tick'},
  ('invalid_message',
   False,
   "'positions.a' in the 'tick' frame must be an array of at least 2 items, not 1 items")),
 ({'positions': {'a': [1.0, 2.0, 3.0, 4.0]}, 'tick': 3, 'type': 'tick'},
  ('invalid_message',
   False,
   "'positions.a' in the 'tick' frame must be an array of at most 3 items, not 4 items")),
 ({'positions': {'a': [1.0, NAN]}, 'tick': 3, 'type': 'tick'},
  ('invalid_message',
   False,
   "'positions.a[1]' in the 'tick' frame must be a finite number, not a float")),
 ({'positions': {'a': [INF, 1.0]}, 'tick': 3, 'type': 'tick'},
  ('invalid_message',
   False,
   "'positions.a[0]' in the 'tick' frame must be a finite number, not a float")),
 ({'positions': {'a': [1.0, True]}, 'tick': 3, 'type': 'tick'},
  ('invalid_message',
   False,
   "'positions.a[1]' in the 'tick' frame must be a number, not a boolean")),
 ({'positions': {'a': [1.0, '2']}, 'tick': 3, 'type': 'tick'},
  ('invalid_message',
   False,
   "'positions.a[1]' in the 'tick' frame must be a number, not a string")),
 ({'positions': {'a': 'here'}, 'tick': 3, 'type': 'tick'},
  ('invalid_message',
   False,
   "'positions.a' in the 'tick' frame must be an array, not a string")),
 ({'positions': {'a': {'x': 1}}, 'tick': 3, 'type': 'tick'},
  ('invalid_message', False, "'positions.a' in the 'tick' frame must be an array, not a map")),
 ({'positions': {'a': None}, 'tick': 3, 'type': 'tick'},
  ('invalid_message', False, "'positions.a' in the 'tick' frame must be an array, not null")),
 ({'positions': {'b': [1.0], 'ok': [1.0, 2.0]}, 'tick': 3, 'type': 'tick'},
  ('invalid_message',
   False,
   "'positions.b' in the 'tick' frame must be an array of at least 2 items, not 1 items")),
 ({'positions': {1: [1.0, 2.0]}, 'tick': 3, 'type': 'tick'},
  ('invalid_message',
   False,
   "'positions[1]' in the 'tick' frame must be a string, not an integer")),
 ({'positions': [], 'tick': 3, 'type': 'tick'},
  ('invalid_message', False, "'positions' in the 'tick' frame must be a map, not an array")),
 ({'positions': 5, 'tick': 3, 'type': 'tick'},
  ('invalid_message', False, "'positions' in the 'tick' frame must be a map, not an integer")),
 ({'positions': {LONG_NAME: [1.0]},
   'tick': 3,
   'type': 'tick'},
  ('invalid_message',
   False,
   "'positions.xxxxxxx...xxxxxxxxxxxxxxx...' in the 'tick' frame must be an array of at least "
   '2 items, not 1 items')),
 ({'positions': {'a': [1.0]}, 'type': 'update'},
  ('invalid_message',
   False,
   "'positions.a' in the 'update' frame must be an array of at least 2 items, not 1 items")),
 ({'distances': [['a', 'b', 'far']], 'type': 'update'},
  ('invalid_message',
   False,
   "'distances[0][2]' in the 'update' frame must be a number, not a string")),
 ({'distances': [['a', 'b']], 'type': 'update'},
  ('invalid_message', False, "the 'update' frame needs the field 'distances[0][2]'")),
 ({'distances': [['a', 'b', 1.0, 2.0]], 'type': 'update'},
  ('invalid_message',
   False,
   "'distances[0]' in the 'update' frame must be an array of at most 3 items, not 4 items")),
 ({'distances': [['a', 3, 1.0]], 'type': 'update'},
  ('invalid_message',
   False,
   "'distances[0][1]' in the 'update' frame must be a string, not an integer")),
 ({'distances': [[None, 'b', 1.0]], 'type': 'update'},
  ('invalid_message',
   False,
   "'distances[0][0]' in the 'update' frame must be a string, not null")),
 ({'distances': [['a', 'b', NAN]], 'type': 'update'},
  ('invalid_message',
   False,
   "'distances[0][2]' in the 'update' frame must be a finite number, not a float")),
 ({'distances': [['a', 'b', INF]], 'type': 'update'},
  ('invalid_message',
   False,
   "'distances[0][2]' in the 'update' frame must be a finite number, not a float")),
 ({'distances': [['a', 'b', True]], 'type': 'update'},
  ('invalid_message',
   False,
   "'distances[0][2]' in the 'update' frame must be a number, not a boolean")),
 ({'distances': ['ab'], 'type': 'update'},
  ('invalid_message',
   False,
   "'distances[0]' in the 'update' frame must be an array, not a string")),
 ({'distances': [5], 'type': 'update'},
  ('invalid_message',
   False,
   "'distances[0]' in the 'update' frame must be an array, not an integer")),
 ({'distances': {'a': 1}, 'type': 'update'},
  ('invalid_message', False, "'distances' in the 'update' frame must be an array, not a map")),
 ({'distances': [['a', 'b', 1.0], ['c', 'd', 'x']], 'type': 'update'},
  ('invalid_message',
   False,
   "'distances[1][2]' in the 'update' frame must be a number, not a string")),
 ({'obstructions': {'a': 1}, 'type': 'update'},
  ('invalid_message',
   False,
   "'obstructions' in the 'update' frame must be an array, not a map")),
 ({'obstructions': [5], 'type': 'update'},
  ('invalid_message',
   False,
   "'obstructions[0]' in the 'update' frame must be a map, not an integer")),
 ({'obstructions': [{1: 2}], 'type': 'update'},
  ('invalid_message',
   False,
   "'obstructions[0][1]' in the 'update' frame must be a string, not an integer")),
 ({'obstructions': 'x', 'type': 'update'},
  ('invalid_message',
   False,
   "'obstructions' in the 'update' frame must be an array, not a string")),
 ({'obstructions': [[1]], 'tick': 3, 'type': 'tick'},
  ('invalid_message',
   False,
   "'obstructions[0]' in the 'tick' frame must be a map, not an array")),
 ({'token': 5, 'type': 'hello'},
  ('invalid_message', False, "'token' in the 'hello' frame must be a string, not an integer")),
 ({'type': 'hello', 'world': 5},
  ('invalid_message', False, "'world' in the 'hello' frame must be a string, not an integer")),
 ({'token': BIG,
   'type': 'hello'},
  ('invalid_message',
   False,
   "'token' in the 'hello' frame must be a string of at most 4096 characters, not 5000 "
   'characters')),
 ({'type': 'hello',
   'world': BIG},
  ('invalid_message',
   False,
   "'world' in the 'hello' frame must be a string of at most 4096 characters, not 5000 "
   'characters')),
 ({'extra': [1], 'token': 't', 'type': 'hello'}, None),
 ({'tick': 1, 'type': 'update'}, None)]

# fmt: on


@pytest.mark.parametrize(("frame", "answer"), CASES)
def test_every_bad_frame_gets_the_words_it_always_got(
    frame: Any, answer: tuple[str, bool, str] | None
) -> None:
    payload = msgpack.packb(frame, use_bin_type=True)
    try:
        environment.CLIENT_FRAMES(payload)
        actual = None
    except ProtocolError as exc:
        actual = (exc.code, exc.fatal, exc.message)
    assert answer == actual


def test_positions_decode_as_tuples_of_floats() -> None:
    payload = msgpack.packb(
        {"type": "tick", "tick": 2, "positions": {"a": [1, 2.5], "b": [0, 1, 2]}}
    )
    frame = environment.CLIENT_FRAMES(payload)
    assert frame == environment.Tick(tick=2, positions={"a": (1.0, 2.5), "b": (0.0, 1.0, 2.0)})
    assert [type(c) for p in frame.positions.values() for c in p] == [float] * 5


values = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**63), 2**64 - 1) | st.floats() | st.text()
    | st.binary(max_size=4),
    lambda inner: st.lists(inner, max_size=4)
    | st.dictionaries(st.text(max_size=3) | st.integers(0, 3), inner, max_size=4),
    max_leaves=12,
)  # fmt: skip
FIELDS = ("tick", "positions", "distances", "obstructions", "token", "world")
frames = st.fixed_dictionaries(
    {"type": st.sampled_from(["hello", "tick", "update"])}, optional=dict.fromkeys(FIELDS, values)
)


@given(frames)
def test_any_frame_is_decoded_or_refused_with_a_protocol_error(frame: dict[str, Any]) -> None:
    message = ""
    try:
        environment.CLIENT_FRAMES(msgpack.packb(frame, use_bin_type=True))
        message = "decoded"
    except ProtocolError as exc:  # anything else (an internal error) fails the test
        message = exc.message
    assert message
    assert "Expected" not in message  # msgspec's own words never reach a peer
