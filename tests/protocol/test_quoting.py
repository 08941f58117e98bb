"""Bad values are quoted bounded (issue 18, finding 2): type and a short prefix.

A control argument 979 lists deep made the error message's ``repr`` raise
RecursionError (an ``internal_error`` for the panel); at 978 deep the whole nested
value was written into the message.
"""

from __future__ import annotations

from collections.abc import Callable

import msgpack
import pytest

from commserver.core import CommSystem
from commserver.exceptions import (
    InvalidArgumentError,
    ProtocolError,
    UnknownOpError,
    UnknownRobotError,
)
from commserver.protocol import control_frames as control
from commserver.protocol.codec import decode
from commserver.protocol.ops import run_op
from commserver.quoting import LIMIT, clip, quote

BOUND = 200  # characters an error message may take whatever the bad value was


def nested(depth: int) -> object:
    value: object = None
    for _ in range(depth):
        value = [value]
    return value


@pytest.mark.parametrize(
    ("op", "args"),
    [
        ("get_robot", {"name": nested(979)}),
        ("get_robot", {"name": nested(978)}),
        ("set_delay", {"delay": nested(979)}),
        ("set_range", {"range": nested(979)}),
        ("set_delivery_prob", {"prob": nested(979)}),
        ("set_robot_delay", {"robot1": "a", "robot2": "b", "delay": nested(979)}),
        ("get_robot", {"name": {"k" * 10_000: "v" * 10_000}}),
        ("set_delay", {"delay": "9" * 100_000}),
        ("set_delay", {"delay": 2**64 - 1, "x" * 10_000: 1}),
        ("reset", {"remove_robots": nested(979)}),  # issue 9's reset: found by scripts/fuzz
    ],
    ids=lambda v: v if isinstance(v, str) else "",
)
def test_a_bad_argument_is_named_with_a_bounded_quote(op: str, args: dict[str, object]) -> None:
    system = CommSystem()
    for name in ("a", "b"):
        system.register(name, 7)
    with pytest.raises(InvalidArgumentError) as info:
        run_op(system, op, args)
    assert len(info.value.message) < BOUND, info.value.message


def test_the_message_says_the_type_and_a_prefix() -> None:
    with pytest.raises(InvalidArgumentError) as info:
        run_op(CommSystem(), "get_robot", {"name": nested(979)})
    assert info.value.message == "name: must be a string, not list [[[...]]]"


@pytest.mark.parametrize(
    ("error", "run"),
    [
        (UnknownOpError, lambda s: run_op(s, "x" * 5000, {})),
        (UnknownRobotError, lambda s: run_op(s, "get_robot", {"name": "n" * 5000})),
    ],
)
def test_long_names_are_clipped(
    error: type[Exception], run: Callable[[CommSystem], object]
) -> None:
    with pytest.raises(error) as info:
        run(CommSystem())
    assert len(str(info.value)) < BOUND


def test_a_deep_frame_type_and_a_long_field_key_are_bounded() -> None:
    payload: bytes = msgpack.packb({"type": "x" * 100_000})
    with pytest.raises(ProtocolError) as info:
        decode(control.CLIENT_FRAMES, payload)
    assert (info.value.code, len(info.value.message) < BOUND) == ("unknown_type", True)


def test_quote_is_short_for_anything() -> None:
    samples: list[object] = [nested(5000), "s" * 10**6, b"b" * 10**6, 2**64 - 1, {1: [2, {3}]}]
    assert all(len(quote(v)) <= LIMIT + 10 for v in samples)
    assert (quote(nested(1)), quote("ab"), quote(1.5), clip("c" * 100)[-3:]) == (
        "list [None]",
        "'ab'",
        "1.5",
        "...",
    )
