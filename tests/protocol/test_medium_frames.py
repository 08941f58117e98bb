"""The robot endpoint's medium frames: get_tx_queue and its tx_queue answer."""

from __future__ import annotations

import msgspec
import pytest
from hypothesis import given
from hypothesis import strategies as st

from commserver.exceptions import ProtocolError
from commserver.protocol import robot
from commserver.protocol.codec import pack

COUNT = st.integers(0, 2**40)


def test_get_tx_queue_decodes() -> None:
    assert robot.CLIENT_FRAMES(pack({"type": "get_tx_queue"})) == robot.GetTxQueue()


@given(COUNT, COUNT, COUNT, COUNT, COUNT, COUNT)
def test_tx_queue_round_trips(
    tick: int, messages: int, size: int, rate: int, max_messages: int, max_bytes: int
) -> None:
    frame = {
        "type": "tx_queue",
        "tick": tick,
        "messages": messages,
        "bytes": size,
        "tx_bits_per_tick": rate,
        "queue_messages": max_messages,
        "queue_bytes": max_bytes,
    }
    decoded = robot.SERVER_FRAMES(pack(frame))
    assert isinstance(decoded, robot.TxQueue)
    assert {"type": decoded.type, **msgspec.structs.asdict(decoded)} == frame


def test_a_tx_queue_with_a_bad_count_is_one_protocol_error_naming_it() -> None:
    bad = {"type": "tx_queue", "tick": 1, "messages": "3", "bytes": 0}
    with pytest.raises(ProtocolError, match="messages"):
        robot.SERVER_FRAMES(pack(bad))
