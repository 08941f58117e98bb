"""Random sequences of every operation, checked against a reference model.

After each step: every queue holds exactly the copies the obviously-correct reference
(tests/core/reference.py) says it should, every take_due hands out exactly the copies
the reference says are due, all OCL invariants hold and both accounting identities
hold (an h2-style RuleBasedStateMachine).  test_mutants shows that a model which loses
every copy, ignores delays or multicasts to everyone fails it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import (
    RuleBasedStateMachine,
    initialize,
    invariant,
    precondition,
    rule,
)

from commserver.core import BROADCAST_ADDRESS, CommSystem, Copy, Kind
from commserver.exceptions import ModelError
from tests.core.invariants import identities, violations
from tests.core.reference import Entry, Reference

SEED, QUEUE_LIMIT = 7, 6
NAMES = st.sampled_from(["r0", "r1", "r2", "r3", "r4"])
GROUPS = st.sampled_from(["g0", "g1"])
PROB = st.one_of(st.none(), st.integers(0, 100), st.floats(0, 100))
RANGE = st.one_of(st.none(), st.floats(0, 30))
DELAY = st.integers(0, 4)
ROBOT_OPS = [
    "startup_send_link",
    "shutdown_send_link",
    "startup_receive_link",
    "shutdown_receive_link",
    "enable_broadcast",
    "disable_broadcast",
    "enable_p2p",
    "disable_p2p",
    "enable_multicast",
    "disable_multicast",
]


def as_entry(copy: Copy) -> tuple[object, ...]:
    """What the reference keeps of a copy, without its arrival number."""
    m = copy.message
    return (copy.received_tick, m.sender, m.seq, str(m.kind), m.to, m.content)


def strip(entry: Entry) -> tuple[object, ...]:
    return (entry[0], *entry[2:])


class CommModel(RuleBasedStateMachine):
    factory: Callable[..., CommSystem] = CommSystem

    def __init__(self) -> None:
        super().__init__()
        self.system = type(self).factory(seed=SEED, queue_limit=QUEUE_LIMIT)
        self.ref = Reference(SEED, QUEUE_LIMIT)

    @initialize(comm_types=st.lists(st.integers(1, 7), min_size=5, max_size=5))
    def register_everyone(self, comm_types: list[int]) -> None:
        # Start populated so that most random steps meet robots that can talk.
        for index, comm_type in enumerate(comm_types):
            self.system.register(f"r{index}", comm_type)
            self.ref.register(f"r{index}", comm_type)

    def registered(self) -> bool:
        return bool(self.system.list_robots())

    def reference_applies(self) -> bool:
        """The reference models the thesis's rules only: a subclass that switches other
        models on says here when it no longer tells what the queues must hold."""
        return True

    def attempt(self, call: Callable[..., Any], *args: object) -> bool:
        """Call the model; True if it accepted.  A refused call must change nothing."""
        before = self.system.snapshot_stats()
        try:
            call(*args)
        except ModelError:
            assert self.system.snapshot_stats() == before
            return False
        return True

    @rule(name=NAMES, comm_type=st.integers(0, 8))
    def register(self, name: str, comm_type: int) -> None:
        if self.attempt(self.system.register, name, comm_type):
            self.ref.register(name, comm_type)

    @rule(name=NAMES)
    def disconnect(self, name: str) -> None:
        if self.attempt(self.system.disconnect, name):
            self.ref.disconnect(name)

    @rule(name=NAMES)
    def remove(self, name: str) -> None:
        if self.attempt(self.system.remove_robot, name):
            self.ref.remove(name)

    @rule(sender=NAMES, receiver=NAMES, content=st.integers())
    def send_p2p(self, sender: str, receiver: str, content: int) -> None:
        if self.attempt(self.system.send, sender, Kind.P2P, receiver, content):
            self.ref.send(sender, "p2p", receiver, content)

    @rule(sender=NAMES, content=st.integers())
    def send_broadcast(self, sender: str, content: int) -> None:
        if self.attempt(self.system.send, sender, Kind.BROADCAST, BROADCAST_ADDRESS, content):
            self.ref.send(sender, "broadcast", BROADCAST_ADDRESS, content)

    @rule(sender=NAMES, group=GROUPS, content=st.integers())
    def send_multicast(self, sender: str, group: str, content: int) -> None:
        if self.attempt(self.system.send, sender, Kind.MULTICAST, group, content):
            self.ref.send(sender, "multicast", group, content)

    @rule(group=GROUPS, name=NAMES, join=st.booleans())
    def membership(self, group: str, name: str, join: bool) -> None:
        call = self.system.add_to_group if join else self.system.remove_from_group
        if self.attempt(call, group, name):
            self.ref.membership(group, name, join)

    @rule(op=st.sampled_from(ROBOT_OPS), name=NAMES)
    def robot_op(self, op: str, name: str) -> None:
        if self.attempt(getattr(self.system, op), name):
            self.ref.robot_op(op, name)

    @rule(up=st.booleans())
    def system_link(self, up: bool) -> None:
        (self.system.startup_all_links if up else self.system.shutdown_all_links)()
        self.ref.system_link(up)

    @rule(delay=DELAY, prob=PROB, range_=RANGE)
    def system_params(self, delay: int, prob: float | None, range_: float | None) -> None:
        if self.attempt(self.system.set_delay, delay):
            self.ref.delay = delay
        if self.attempt(self.system.set_delivery_prob, prob):
            self.ref.prob = prob
        if self.attempt(self.system.set_range, range_):
            self.ref.range = range_

    @rule(a=NAMES, b=NAMES, delay=st.one_of(st.none(), DELAY), prob=PROB, range_=RANGE)
    def pair_params(
        self, a: str, b: str, delay: int | None, prob: float | None, range_: float | None
    ) -> None:
        if self.attempt(self.system.set_robot_delay, a, b, delay):
            self.ref.set_pair_delay(a, b, delay)
        if self.attempt(self.system.set_robot_delivery_prob, a, b, prob):
            self.ref.set_pair_prob(a, b, prob)
        if self.attempt(self.system.set_robot_range, a, range_):
            self.ref.settable(a).range = range_

    @rule(
        a=NAMES,
        b=NAMES,
        d=st.one_of(st.none(), st.floats(0, 40)),
        x=st.floats(-20, 20),
        y=st.floats(-20, 20),
    )
    def geometry(self, a: str, b: str, d: float | None, x: float, y: float) -> None:
        if self.attempt(self.system.update_geometry, [[a, b, d]], {a: [x, y]}):
            self.ref.geometry(a, b, d, (x, y))

    @rule(step=st.integers(-1, 3))
    def advance(self, step: int) -> None:
        if self.attempt(self.system.advance, self.system.tick + step):
            self.ref.advance(self.system.tick)

    @precondition(registered)
    @rule(data=st.data())
    def take_due(self, data: st.DataObject) -> None:
        name = data.draw(st.sampled_from(self.system.list_robots()))
        handed = [as_entry(c) for c in self.system.take_due(name)]
        expected = [strip(e) for e in self.ref.take_due(name)]
        if self.reference_applies():
            assert handed == expected

    @invariant()
    def every_queue_holds_what_the_reference_says(self) -> None:
        if not self.reference_applies():
            return
        actual = {r.name: [as_entry(c) for c in r.queue] for r in self.system.records()}
        expected = {n: [strip(e) for e in sorted(q)] for n, q in self.ref.queues.items()}
        assert actual == expected

    @invariant()
    def ocl_invariants_hold(self) -> None:
        assert violations(self.system) == []

    @invariant()
    def accounting_identities_hold(self) -> None:
        ok, snapshot = identities(self.system)
        assert ok, snapshot


CommModel.TestCase.settings = settings(
    max_examples=200,
    stateful_step_count=50,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
TestCommModel = CommModel.TestCase


def test_the_reference_forgets_a_removed_robots_geometry_too() -> None:
    # Found by the stateful test: remove r2, preset its range, register it again and
    # broadcast.  The model had forgotten the r1-r2 distance with r2; the reference
    # had not, and expected the copy delivered.
    machine = CommModel()
    machine.register_everyone([7, 7, 7, 7, 7])
    machine.geometry("r1", "r2", 5.0, 0.0, 0.0)
    machine.remove("r2")
    machine.pair_params("r2", "r3", None, None, 10.0)  # r2's range, set before it registers
    machine.register("r2", 7)
    machine.send_broadcast("r2", 1)
    machine.advance(1)
    machine.every_queue_holds_what_the_reference_says()
    machine.accounting_identities_hold()
