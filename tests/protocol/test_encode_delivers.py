"""``encode_delivers`` (one delivery round's frames, a broadcast's encoded once) gives
exactly the bytes ``encode_deliver`` gives copy by copy, whatever the mix of kinds,
received ticks and receivers in the round."""

from __future__ import annotations

import msgspec
from hypothesis import given, settings
from hypothesis import strategies as st

from commserver.core.types import Copy, Kind, Message
from commserver.protocol.robot import SharedFrames, encode_deliver, encode_delivers

MESSAGES = [
    Message("s0", Kind.P2P, "r1", msgspec.Raw(b"\xa1a"), 0, 3),
    Message("s0", Kind.BROADCAST, "broadcast", msgspec.Raw(b"\x01"), 1, 3),
    Message("s1", Kind.MULTICAST, "g", msgspec.Raw(b"\xc4\x02xy"), 0, 4),
    Message("s1", Kind.BROADCAST, "broadcast", b"raw bytes", 1, 5),
]
COPY = st.builds(
    lambda m, receiver, delay: Copy(MESSAGES[m], receiver, MESSAGES[m].sent_tick + delay),
    st.integers(0, len(MESSAGES) - 1),
    st.sampled_from(["r1", "r2", "r3"]),
    st.integers(0, 2),  # a pair delay: the same message at another received tick
)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.lists(COPY, max_size=8), max_size=6))
def test_round_equals_copy_by_copy(batches: list[list[Copy]]) -> None:
    shared: SharedFrames = {}  # one round: every batch shares it, as World.deliver's do
    for batch in batches:
        assert encode_delivers(batch, shared) == [encode_deliver(c) for c in batch]
