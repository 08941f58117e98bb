"""Random sequences of every operation; after each step all OCL invariants and both
accounting identities hold (h2-style RuleBasedStateMachine)."""

from __future__ import annotations

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import (
    RuleBasedStateMachine,
    initialize,
    invariant,
    precondition,
    rule,
)

from commserver.core import BROADCAST_ADDRESS, CommSystem, Kind
from commserver.exceptions import ModelError
from tests.core.invariants import identities, violations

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


class CommModel(RuleBasedStateMachine):
    def __init__(self) -> None:
        super().__init__()
        self.system = CommSystem(seed=7, queue_limit=6)

    @initialize(comm_types=st.lists(st.integers(1, 7), min_size=5, max_size=5))
    def register_everyone(self, comm_types: list[int]) -> None:
        # Start populated so that most random steps meet robots that can talk.
        for index, comm_type in enumerate(comm_types):
            self.system.register(f"r{index}", comm_type)

    def registered(self) -> bool:
        return bool(self.system.list_robots())

    def attempt(self, call, *args: object) -> None:  # type: ignore[no-untyped-def]
        # Refused calls are part of the space explored; they must change nothing.
        before = self.system.snapshot_stats()
        try:
            call(*args)
        except ModelError:
            assert self.system.snapshot_stats() == before

    @rule(name=NAMES, comm_type=st.integers(0, 8))
    def register(self, name: str, comm_type: int) -> None:
        self.attempt(self.system.register, name, comm_type)

    @rule(name=NAMES)
    def disconnect(self, name: str) -> None:
        self.attempt(self.system.disconnect, name)

    @rule(name=NAMES)
    def remove(self, name: str) -> None:
        self.attempt(self.system.remove_robot, name)

    @rule(sender=NAMES, receiver=NAMES, content=st.integers())
    def send_p2p(self, sender: str, receiver: str, content: int) -> None:
        self.attempt(self.system.send, sender, Kind.P2P, receiver, content)

    @rule(sender=NAMES, content=st.integers())
    def send_broadcast(self, sender: str, content: int) -> None:
        self.attempt(self.system.send, sender, Kind.BROADCAST, BROADCAST_ADDRESS, content)

    @rule(sender=NAMES, group=GROUPS, content=st.integers())
    def send_multicast(self, sender: str, group: str, content: int) -> None:
        self.attempt(self.system.send, sender, Kind.MULTICAST, group, content)

    @rule(group=GROUPS, name=NAMES, join=st.booleans())
    def membership(self, group: str, name: str, join: bool) -> None:
        call = self.system.add_to_group if join else self.system.remove_from_group
        self.attempt(call, group, name)

    @rule(op=st.sampled_from(ROBOT_OPS), name=NAMES)
    def robot_op(self, op: str, name: str) -> None:
        self.attempt(getattr(self.system, op), name)

    @rule(up=st.booleans())
    def system_link(self, up: bool) -> None:
        (self.system.startup_all_links if up else self.system.shutdown_all_links)()

    @rule(delay=DELAY, prob=PROB, range_=RANGE)
    def system_params(self, delay: int, prob: float | None, range_: float | None) -> None:
        self.attempt(self.system.set_delay, delay)
        self.attempt(self.system.set_delivery_prob, prob)
        self.attempt(self.system.set_range, range_)

    @rule(a=NAMES, b=NAMES, delay=st.one_of(st.none(), DELAY), prob=PROB, range_=RANGE)
    def pair_params(
        self, a: str, b: str, delay: int | None, prob: float | None, range_: float | None
    ) -> None:
        self.attempt(self.system.set_robot_delay, a, b, delay)
        self.attempt(self.system.set_robot_delivery_prob, a, b, prob)
        self.attempt(self.system.set_robot_range, a, range_)

    @rule(
        a=NAMES,
        b=NAMES,
        d=st.one_of(st.none(), st.floats(0, 40)),
        x=st.floats(-20, 20),
        y=st.floats(-20, 20),
    )
    def geometry(self, a: str, b: str, d: float | None, x: float, y: float) -> None:
        self.attempt(self.system.update_geometry, [[a, b, d]], {a: [x, y]})

    @rule(step=st.integers(-1, 3))
    def advance(self, step: int) -> None:
        self.attempt(self.system.advance, self.system.tick + step)

    @precondition(registered)
    @rule(data=st.data())
    def take_due(self, data: st.DataObject) -> None:
        name = data.draw(st.sampled_from(self.system.list_robots()))
        for copy in self.system.take_due(name):
            assert copy.received_tick <= self.system.tick
            assert copy.sender != name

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
