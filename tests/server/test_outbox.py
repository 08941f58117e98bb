"""The outbox against a reference model: put_many accepts exactly what put called once
per frame would, every accepted frame reaches the transport once and in order, the
counts stay true, and a frame is written early (a direct write, or a backlog at the
bound) only to a transport that is flowing."""

from __future__ import annotations

import asyncio
import copy
from collections.abc import Iterator

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, invariant, precondition, rule

from commserver.server.outbox import Outbox

LOW, HIGH = 16, 64  # the fake transport's write buffer limits


class Transport:
    """What the outbox asks of a transport: ``buffered`` bytes not yet taken by the
    kernel (``sent`` lowers it), ``closing`` once closed; each write is recorded with
    the state it found."""

    def __init__(self, buffered: int = 0) -> None:
        self.buffered = buffered
        self.closing = False
        self.written: list[bytes] = []
        self.found: list[tuple[int, bool]] = []  # (buffered, closing) at each write

    def get_write_buffer_limits(self) -> tuple[int, int]:
        return (LOW, HIGH)

    def get_write_buffer_size(self) -> int:
        return self.buffered

    def is_closing(self) -> bool:
        return self.closing

    def sent(self, size: int) -> None:
        self.buffered = max(0, self.buffered - size)


class Writer:
    def __init__(self, buffered: int = 0) -> None:
        self.transport = Transport(buffered)

    def write(self, data: bytes) -> None:
        transport = self.transport
        transport.found.append((transport.buffered, transport.closing))
        transport.written.append(data)
        transport.buffered += len(data)


@pytest.fixture(autouse=True)
def event_loop_set() -> Iterator[None]:
    """The outbox's Events want a current loop (these tests run none)."""
    asyncio.set_event_loop(loop := asyncio.new_event_loop())
    yield
    loop.close()
    asyncio.set_event_loop(None)  # no closed loop left as the current one


def outbox(buffered: int, max_frames: int, max_bytes: int) -> Outbox:
    return Outbox(Writer(buffered), max_frames, max_bytes)  # type: ignore[arg-type]


def transport_of(box: Outbox) -> Transport:
    return box._writer.transport  # type: ignore[return-value]


def stream(box: Outbox) -> bytes:
    """Everything the outbox took, in order: written, then still queued."""
    return b"".join(transport_of(box).written) + b"".join(box._frames)


frames_st = st.lists(st.binary(min_size=1, max_size=40), max_size=30)


@given(
    frames_st, st.integers(0, 5), st.integers(1, 12), st.integers(1, 200), st.sampled_from([0, 100])
)
def test_put_many_is_put_once_per_frame(
    frames: list[bytes], already: int, max_frames: int, max_bytes: int, buffered: int
) -> None:
    """Same frames accepted, same byte stream, same counts and refusal; where put_many
    wrote at once, nothing was queued and the transport was flowing."""
    one, many = outbox(buffered, max_frames, max_bytes), outbox(buffered, max_frames, max_bytes)
    for box in (one, many):
        for _ in range(already):
            box.put(b"queued", force=True)
    accepted = 0
    for frame in frames:
        if not one.put(frame):
            break
        accepted += 1
    assert many.put_many(frames) == accepted
    assert (stream(many), many.enqueued, many._refused) == (stream(one), one.enqueued, one._refused)
    assert many.written + many.unsent() == many.enqueued
    fits = len(frames) <= max_frames and sum(map(len, frames)) <= max_bytes
    if frames and fits and not already and buffered <= HIGH:
        # Within the bounds, nothing queued, flowing: one write, no queued frame.
        assert (transport_of(many).written, many.unsent()) == ([b"".join(frames)], 0)


def test_a_sealed_outbox_takes_no_batch() -> None:
    box = outbox(0, 10, 1000)
    box.seal()
    assert (box.put_many([b"a", b"b"]), box.enqueued) == (0, 0)


def test_a_closing_transport_gets_no_direct_write() -> None:
    """Frames for a transport that is closing are queued (counted as unsent at close),
    never written to it, where asyncio would drop them uncounted."""
    box = outbox(0, 10, 1000)
    transport_of(box).closing = True
    assert box.put_many([b"a", b"b"]) == 2
    assert (transport_of(box).written, box.unsent(), box.written) == ([], 2, 0)


async def test_a_direct_write_needs_no_writer_to_be_written() -> None:
    """wait_written for a batch written at once returns without the writer task."""
    box = outbox(0, 10, 1000)
    assert box.put_many([b"a", b"b"]) == 2
    await asyncio.wait_for(box.wait_written(box.enqueued), 1.0)
    assert not box._wakeup.is_set()  # no wake-up: the writer task was never needed


class OutboxMachine(RuleBasedStateMachine):
    """Random puts, batches, writer steps, kernel progress, seal and close against the
    model: the frames accepted in order (``accepted``) and the rule each refusal and
    each early write must follow."""

    def __init__(self) -> None:
        super().__init__()
        self.box = outbox(0, 4, 100)
        self.accepted: list[bytes] = []
        self.sealed = False

    @property
    def transport(self) -> Transport:
        return transport_of(self.box)

    def _would_take(self, frames: list[bytes]) -> int:
        """put once per frame, on a copy of the outbox: the model of a batch."""
        twin = copy.deepcopy(self.box)
        count = 0
        for frame in frames:
            if not twin.put(frame):
                break
            count += 1
        return count

    @rule(frame=st.binary(min_size=1, max_size=40), force=st.booleans())
    def put(self, frame: bytes, force: bool) -> None:
        writes = len(self.transport.written)
        full = self.box.unsent() >= self.box.max_frames or self.box._bytes >= self.box.max_bytes
        stuck = self.transport.buffered > HIGH or self.transport.closing
        taken = self.box.put(frame, force=force)
        assert taken == (not self.sealed and (force or not (full and stuck)))
        if taken:
            self.accepted.append(frame)
        for buffered, closing in self.transport.found[writes:]:
            assert (buffered <= HIGH, closing) == (True, False)  # early only while flowing

    @rule(frames=st.lists(st.binary(min_size=1, max_size=40), max_size=8))
    def put_many(self, frames: list[bytes]) -> None:
        writes = len(self.transport.written)
        expected = 0 if self.sealed else self._would_take(frames)
        assert self.box.put_many(frames) == expected
        self.accepted.extend(frames[:expected])
        for buffered, closing in self.transport.found[writes:]:
            assert (buffered <= HIGH, closing) == (True, False)

    @precondition(lambda self: self.transport.buffered <= HIGH)
    @rule()
    def writer_step(self) -> None:
        self.box._write_queued()  # what the writer task does when woken, drained

    @rule(size=st.integers(1, 200))
    def kernel_takes(self, size: int) -> None:
        self.transport.sent(size)

    @rule()
    def peer_stalls(self) -> None:
        self.transport.buffered += HIGH  # bytes written before, never read

    @rule()
    def seal(self) -> None:
        self.box.seal()
        self.sealed = True

    @precondition(lambda self: not self.transport.closing)
    @rule()
    def close_transport(self) -> None:
        self.transport.closing = True

    @invariant()
    def every_frame_once_in_order(self) -> None:
        assert stream(self.box) == b"".join(self.accepted)
        assert self.box.enqueued == len(self.accepted)
        assert self.box.written + self.box.unsent() == self.box.enqueued


TestOutboxMachine = OutboxMachine.TestCase
TestOutboxMachine.settings = settings(max_examples=200, stateful_step_count=40, deadline=None)
