"""The plain fan-out (a broadcast or multicast with no range, pair or probability set:
one loop, ``Traffic._fan_out_plain``) and the plain p2p send (``_offer`` inline in
``_send_p2p``) do exactly what the per-receiver path does.

The reference is the same model with the plain cases routed through ``_offer`` (the
broadcast through ``_fan_out_each``, the p2p send as it was before): both
run the same random operations, and after each one the answers, the counters (their
key order too), every queue's copies and order, and what is handed out must agree.
"""

from __future__ import annotations

from typing import Any

from hypothesis import example, given, settings
from hypothesis import strategies as st

from commserver.core import BROADCAST_ADDRESS, CommSystem, Kind, Reason
from commserver.core.records import RobotRecord
from commserver.core.system import Parts
from commserver.core.traffic import Traffic
from commserver.core.types import Message, SendResult

NAMES = [f"r{i}" for i in range(6)]
GROUPS = ["g0", "g1"]


class EachTraffic(Traffic):
    """The reference: the plain case through ``_offer``, one receiver at a time."""

    def _fan_out_plain(self, message: Message, result: SendResult) -> None:
        self._fan_out_each(message, result, None)

    def _send_p2p(self, record: RobotRecord, message: Message) -> SendResult:
        """The p2p send as it was before its plain case was inlined: through ``_offer``."""
        to, state = message.to, self._state
        state.stats.created += 1
        outcome = self._offer(message, self._robots[to], self._rules.effective_range(record))
        if isinstance(outcome, Reason):
            state.stats.drop(outcome)
            return SendResult(None, [], [], {outcome: 1})
        due = [to] if outcome <= state.tick and to in self._connected else []
        return SendResult(None, [to], due)


NAME = st.sampled_from(NAMES)
PLAIN = st.one_of(
    st.tuples(st.just("broadcast"), NAME),
    st.tuples(st.just("multicast"), NAME, st.sampled_from(GROUPS)),
    st.tuples(st.just("p2p"), NAME, NAME),
    st.tuples(st.just("join"), NAME, st.sampled_from(GROUPS)),
    st.tuples(st.just("receive_link"), NAME, st.booleans()),
    st.tuples(st.just("disconnect"), NAME),
    st.tuples(st.just("register"), NAME, st.integers(1, 7)),
    st.tuples(st.just("delay"), st.integers(0, 3)),  # lowering it queues behind later copies
    st.tuples(st.just("advance")),
    st.tuples(st.just("take"), NAME, st.sampled_from([None, 1, 2])),
    st.tuples(st.just("drop_due"), NAME),
)
# Each of these leaves the plain case while set (rarer, so most sends stay plain): the
# two paths must still agree.
LEAVING = st.one_of(
    st.tuples(st.just("probability"), st.sampled_from([None, 50.0])),
    st.tuples(st.just("pair_delay"), NAME, NAME, st.sampled_from([None, 2])),
    st.tuples(st.just("range"), st.sampled_from([None, 5.0])),
    st.tuples(st.just("robot_range"), NAME, st.sampled_from([None, 5.0])),
    st.tuples(st.just("distance"), NAME, NAME, st.sampled_from([1.0, 9.0])),
)
OP = st.one_of(PLAIN, PLAIN, PLAIN, PLAIN, LEAVING)


def apply(core: CommSystem, op: tuple[Any, ...]) -> object:
    """One operation; what it answered, as plain values (an error by its type)."""
    kind = op[0]
    try:
        if kind in ("broadcast", "multicast", "p2p"):
            if kind == "broadcast":
                result = core.send(op[1], Kind.BROADCAST, BROADCAST_ADDRESS, b"x")
            elif kind == "multicast":
                result = core.send(op[1], Kind.MULTICAST, op[2], b"x")
            else:
                result = core.send(op[1], Kind.P2P, op[2], b"x")
            return (
                result.rejected,
                result.queued,
                result.due_now,
                list(result.dropped.items()),
            )
        if kind == "join":
            core.add_to_group(op[2], op[1])
        elif kind == "receive_link":
            (core.startup_receive_link if op[2] else core.shutdown_receive_link)(op[1])
        elif kind == "disconnect":
            core.disconnect(op[1])
        elif kind == "register":
            return core.register(op[1], op[2])
        elif kind == "delay":
            core.set_delay(op[1])
        elif kind == "advance":
            return core.advance(core.tick + 1)
        elif kind == "take":
            return core.take_due(op[1], op[2])
        elif kind == "drop_due":
            return core.drop_due(op[1], Reason.SLOW_CONSUMER)
        elif kind == "probability":
            core.set_delivery_prob(op[1])
        elif kind == "pair_delay":
            core.set_robot_delay(op[1], op[2], op[3])
        elif kind == "range":
            core.set_range(op[1])
        elif kind == "robot_range":
            core.set_robot_range(op[1], op[2])
        elif kind == "distance":
            core.update_geometry(distances=[[op[1], op[2], op[3]]])
    except Exception as exc:  # the same refusal on both sides
        return type(exc).__name__
    return None


def observed(core: CommSystem) -> object:
    """Everything the two models must agree on after an operation."""
    stats = core.stats
    queues = {r.name: (list(r.queue), r.queue.received_ticks()) for r in core.records()}
    return (
        stats.copies_snapshot(),
        stats.messages_snapshot(),
        list(stats.dropped.items()),
        queues,
    )


@settings(max_examples=300, deadline=None)
@example(  # a lowered delay: the second copy goes before the first, in every queue
    comm_types=[7] * len(NAMES),
    limit=4,
    ops=[("delay", 3), ("broadcast", "r0"), ("delay", 0), ("broadcast", "r1"), ("take", "r2", 1)],
)
@example(  # a disconnected receiver: queued, not due
    comm_types=[7] * len(NAMES),
    limit=4,
    ops=[("disconnect", "r2"), ("broadcast", "r0"), ("multicast", "r1", "g0"), ("p2p", "r0", "r2")],
)
@given(
    comm_types=st.lists(st.integers(1, 7), min_size=len(NAMES), max_size=len(NAMES)),
    limit=st.integers(1, 4),
    ops=st.lists(OP, min_size=10, max_size=80),
)
def test_plain_fan_out_equals_per_receiver(
    comm_types: list[int], limit: int, ops: list[tuple[Any, ...]]
) -> None:
    plain = CommSystem(5, queue_limit=limit)
    each = CommSystem(5, queue_limit=limit, parts=Parts(traffic=EachTraffic))
    for core in (plain, each):
        for name, comm_type in zip(NAMES, comm_types, strict=True):
            core.register(name, comm_type)
    for op in ops:
        assert apply(plain, op) == apply(each, op), op
        assert observed(plain) == observed(each), op


def test_plain_fan_out_is_taken() -> None:
    """The reference differs from the model under test: a plain broadcast does not go
    through ``_offer`` (so the property above compares two paths, not one twice)."""
    calls: list[str] = []

    class Counting(Traffic):
        def _offer(self, message: Message, receiver: Any, range_limit: float | None) -> Any:
            calls.append(receiver.name)
            return super()._offer(message, receiver, range_limit)

    core = CommSystem(1, parts=Parts(traffic=Counting))
    for name in NAMES:
        core.register(name, 7)
    result = core.send("r0", Kind.BROADCAST, BROADCAST_ADDRESS, b"x")
    assert result.queued == NAMES[1:]
    assert core.send("r0", Kind.P2P, "r1", b"x").queued == ["r1"]
    assert calls == []
    core.set_delivery_prob(100)  # a probability set: the per-receiver path again
    core.send("r0", Kind.BROADCAST, BROADCAST_ADDRESS, b"x")
    core.send("r0", Kind.P2P, "r1", b"x")
    assert calls == [*NAMES[1:], "r1"]
