"""The stateful test with radio v2: every model set at random scopes (good values and
bad), the medium's models at system and robot scope (part 2), obstruction rows, link
statistics on from the start.  After each step the OCL
invariants and both identities hold (duplicates count as created copies), and the
per-link counters sum exactly to the global ones.

The reference (``medium_reference.py``) models the thesis and the shared medium:
transmit queues, air time, contention, receive capacity and expiry.  It tells what
every queue must hold until a radio part 1 model or an obstruction is accepted
(``RadioCommModel``), and always in ``MediumCommModel``, which has the medium on from
the start and no part 1 rules; test_mutants shows it catches a medium that lets a
message rejected at the tick boundary collide."""

from __future__ import annotations

from typing import Any

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import initialize, invariant, rule

from tests.core.medium_reference import MediumReference
from tests.core.test_stateful import NAMES, QUEUE_LIMIT, SEED, CommModel

MODEL_PARAMS: dict[str, st.SearchStrategy[dict[str, Any]]] = {
    "ramp": st.fixed_dictionaries({"full_range": st.floats(0, 20), "zero_range": st.floats(0, 40)}),
    "path_loss": st.fixed_dictionaries(
        {
            "kind": st.sampled_from(["off", "log_distance", "three_log", "friis", "bad"]),
            "shadowing_sigma_db": st.floats(-1, 8),
            "coherence_ticks": st.integers(0, 3),
        }
    ),
    "reception": st.fixed_dictionaries(
        {
            "kind": st.sampled_from(["threshold", "logistic", "ber_qpsk"]),
            "sensitivity_dbm": st.floats(-120, -20),
        }
    ),
    "burst_loss": st.fixed_dictionaries({"p": st.floats(0, 1.2), "r": st.floats(0, 1)}),
    "duplication": st.fixed_dictionaries({"prob": st.floats(0, 2.5)}),
    "propagation": st.fixed_dictionaries({"speed": st.floats(0, 10)}),
    "jitter": st.fixed_dictionaries(
        {"amount": st.floats(0, 3), "order": st.sampled_from(["fifo", "reorder"])}
    ),
    "reorder": st.fixed_dictionaries({"prob": st.floats(0, 1), "gap": st.integers(0, 3)}),
}
SCOPES = st.sampled_from(["system", "pair", "link", "robot"])
MEDIUM_PARAMS: dict[str, st.SearchStrategy[dict[str, Any]]] = {
    "bandwidth": st.fixed_dictionaries(
        {
            "tx_bits_per_tick": st.integers(-1, 40),
            "overhead_bytes": st.integers(0, 4),
            "queue_messages": st.integers(0, 4),
            "queue_bytes": st.integers(0, 30),
            "overflow": st.sampled_from(["reject_new", "drop_oldest", "bad"]),
        }
    ),
    "rx_capacity": st.fixed_dictionaries({"rx_bits_per_tick": st.integers(-1, 40)}),
    "contention": st.fixed_dictionaries(
        {
            "model": st.sampled_from(["none", "collision"]),
            "interference_range": st.floats(-1, 30),
            "capture_margin_db": st.one_of(st.just("none"), st.floats(-1, 10)),
            "half_duplex": st.booleans(),
        }
    ),
    "expiry": st.fixed_dictionaries({"ttl_ticks": st.one_of(st.just("none"), st.integers(-1, 6))}),
}


SMALL = st.integers(-32, 300)  # one to three bytes of msgpack
# What refuses a's waiting p2p message when it leaves (issue 23 item 4), or None.
CUTS = ["shutdown_send_link", "disable_p2p", "remove_receiver"]


class MediumModel(CommModel):
    """The thesis's rules and the medium's, checked against the medium reference."""

    ref: MediumReference

    def __init__(self) -> None:
        super().__init__()
        self.ref = MediumReference(SEED, QUEUE_LIMIT)
        self.system.set_link_stats(True)

    def set_medium(self, model: str, params: dict[str, Any], robot: str | None = None) -> bool:
        """Set a medium model on both; the reference follows what the model accepted."""
        setter = self.system.set_medium_params
        args = (model, params) if robot is None else (model, params, "robot", robot)
        if not self.attempt(setter, *args):
            return False
        self.ref.set_medium(model, params, robot)
        return True

    @rule(
        data=st.data(),
        model=st.sampled_from(sorted(MEDIUM_PARAMS)),
        robot=st.one_of(st.none(), NAMES),
        off=st.booleans(),
    )
    def medium_params(self, data: st.DataObject, model: str, robot: str | None, off: bool) -> None:
        """A medium model at system or robot scope; ``off`` unsets what it sets."""
        params: dict[str, Any] = data.draw(MEDIUM_PARAMS[model])
        if off:
            params = dict.fromkeys(params)
        if robot is not None:
            params.pop("model", None)  # system-wide only
        self.set_medium(model, params, robot)

    @invariant()
    def transmit_queues_hold_what_the_reference_says(self) -> None:
        if not self.reference_applies():
            return
        actual = {
            n: [(e.message.seq, e.size) for e in r.queue.entries]
            for n, r in self.system.medium.robots.items()
            if r.queue.entries
        }
        expected = {n: [(w.seq, w.size) for w in q] for n, q in self.ref.transmit.items() if q}
        assert actual == expected

    @invariant()
    def nothing_waits_past_its_ttl(self) -> None:
        tick = self.system.tick
        for record in self.system.records():
            assert all(c.expires is None or c.expires >= tick for c in record.queue)

    @invariant()
    def transmit_queues_hold_what_stats_say(self) -> None:
        queues = self.system.medium.robots.values()
        assert self.system.stats.transmitting == sum(len(r.queue) for r in queues)
        for robot in queues:
            assert robot.queue.bytes == sum(e.size for e in robot.queue.entries)

    @invariant()
    def link_counters_sum_to_the_global_ones(self) -> None:
        attempts, delivered, dropped = self.system.link_stats.totals()
        stats = self.system.stats
        assert (attempts, delivered) == (stats.created, stats.delivered)
        assert +dropped == +stats.dropped


class RadioCommModel(MediumModel):
    def __init__(self) -> None:
        super().__init__()
        self.radio_set = False  # a radio part 1 model or an obstruction was accepted

    def reference_applies(self) -> bool:
        # The reference models the thesis and the medium, not part 1's channel models:
        # until one of those is accepted the radio path must decide exactly as it does.
        return not self.radio_set

    @rule(
        data=st.data(), model=st.sampled_from(sorted(MODEL_PARAMS)), scope=SCOPES, a=NAMES, b=NAMES
    )
    def radio_params(self, data: st.DataObject, model: str, scope: str, a: str, b: str) -> None:
        params = data.draw(MODEL_PARAMS[model])
        names = {"system": (), "robot": (a,), "pair": (a, b), "link": (a, b)}[scope]
        if scope == "robot":
            params = {
                k: v
                for k, v in params.items()
                if k in ("tx_power_dbm", "amount", "sensitivity_dbm")
            }
        if self.attempt(self.system.set_radio_params, model, params, scope, *names):
            self.radio_set = True

    @rule(a=NAMES, b=NAMES, blocked=st.booleans(), loss=st.floats(-1, 20), directed=st.booleans())
    def obstruction(self, a: str, b: str, blocked: bool, loss: float, directed: bool) -> None:
        row = {"a": a, "b": b, "blocked": blocked, "extra_loss_db": loss, "directed": directed}
        if self.attempt(self.system.update_geometry, (), None, [row]):
            self.radio_set = True


RadioCommModel.TestCase.settings = settings(
    max_examples=100,
    stateful_step_count=50,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
TestRadioCommModel = RadioCommModel.TestCase


class MediumCommModel(MediumModel):
    """The medium on from the start, so every send goes through the transmit queues
    and the tick boundary; the rules then change it at random.  No part 1 model is
    ever set, so the reference always applies."""

    def __init__(self) -> None:
        super().__init__()
        # A small content (one to three bytes) takes a tick or less on the air and two
        # or three fit a receiver's tick: most copies get through unless they collide.
        assert self.set_medium("bandwidth", {"tx_bits_per_tick": 24, "queue_messages": 3})
        assert self.set_medium("rx_capacity", {"rx_bits_per_tick": 64})
        assert self.set_medium("contention", {"model": "collision", "half_duplex": True})
        assert self.set_medium("expiry", {"ttl_ticks": 4})

    @initialize()
    def register_everyone(self) -> None:
        # Every robot can send and receive every kind, so that most sends reach the air.
        for index in range(5):
            self.system.register(f"r{index}", 7)
            self.ref.register(f"r{index}", 7)

    @rule(
        a=NAMES,
        b=NAMES,
        to=NAMES,
        content=SMALL,
        cut=st.sampled_from([None, *CUTS]),
        step=st.integers(1, 3),
    )
    def contend(self, a: str, b: str, to: str, content: int, cut: str | None, step: int) -> None:
        """Two senders in one tick (a p2p and a broadcast), maybe a change that makes
        a's message refused when it leaves, then the clock moves on: what contention,
        half-duplex and air time are about."""
        self.send_p2p(a, to, content)
        self.send_broadcast(b, content)
        if cut == "remove_receiver":
            self.remove(to)
        elif cut is not None:
            self.robot_op(cut, a)
        self.advance(step)


MediumCommModel.TestCase.settings = settings(
    max_examples=60,
    stateful_step_count=50,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
TestMediumCommModel = MediumCommModel.TestCase
