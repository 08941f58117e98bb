"""Outbox.put_many queues and refuses exactly as put called once per frame does."""

from __future__ import annotations

import asyncio

from hypothesis import given
from hypothesis import strategies as st

from commserver.server.outbox import Outbox


class Transport:
    """What the outbox asks of a transport; ``buffered`` says how full it is."""

    def __init__(self, buffered: int) -> None:
        self.buffered = buffered
        self.written: list[bytes] = []

    def get_write_buffer_limits(self) -> tuple[int, int]:
        return (16, 64)

    def get_write_buffer_size(self) -> int:
        return self.buffered

    def is_closing(self) -> bool:
        return False


class Writer:
    def __init__(self, buffered: int) -> None:
        self.transport = Transport(buffered)

    def write(self, data: bytes) -> None:
        self.transport.written.append(data)


def outbox(buffered: int, max_frames: int, max_bytes: int) -> Outbox:
    return Outbox(Writer(buffered), max_frames, max_bytes)  # type: ignore[arg-type]


def state(box: Outbox) -> tuple[object, ...]:
    written = box._writer.transport.written  # type: ignore[attr-defined]
    return (box.enqueued, box.unsent(), box.queued_bytes, box._refused, written)


@given(
    st.lists(st.binary(min_size=1, max_size=40), max_size=30),
    st.integers(0, 5),
    st.integers(1, 12),
    st.integers(1, 200),
    st.sampled_from([0, 100]),  # flowing, or over the high-water mark (congested)
)
def test_put_many_is_put_once_per_frame(
    frames: list[bytes], already: int, max_frames: int, max_bytes: int, buffered: int
) -> None:
    asyncio.set_event_loop(loop := asyncio.new_event_loop())  # the outbox's Events
    try:
        one, many = outbox(buffered, max_frames, max_bytes), outbox(buffered, max_frames, max_bytes)
        for box in (one, many):
            for _ in range(already):
                box.put(b"queued", force=True)
        accepted = 0
        for frame in frames:
            if not one.put(frame):
                break
            accepted += 1
        assert (many.put_many(frames), state(many)) == (accepted, state(one))
    finally:
        loop.close()
        asyncio.set_event_loop(None)  # no closed loop left as the current one


def test_a_sealed_outbox_takes_no_batch() -> None:
    asyncio.set_event_loop(loop := asyncio.new_event_loop())
    try:
        box = outbox(0, 10, 1000)
        box.seal()
        assert (box.put_many([b"a", b"b"]), box.enqueued) == (0, 0)
    finally:
        loop.close()
        asyncio.set_event_loop(None)  # no closed loop left as the current one
