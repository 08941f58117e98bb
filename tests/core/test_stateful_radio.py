"""The stateful test with radio v2: every model set at random scopes (good values and
bad), the medium's models at system and robot scope (part 2), obstruction rows, link
statistics on from the start.  After each step the OCL
invariants and both identities hold (duplicates count as created copies), and the
per-link counters sum exactly to the global ones."""

from __future__ import annotations

from typing import Any

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import invariant, rule

from commserver.core import CommSystem
from tests.core.test_stateful import NAMES, CommModel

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


class RadioCommModel(CommModel):
    def __init__(self) -> None:
        super().__init__()
        self.system = CommSystem(seed=7, queue_limit=6)
        self.system.set_link_stats(True)
        self.radio_set = False  # a radio model or an obstruction was accepted

    def reference_applies(self) -> bool:
        # The reference is the thesis's model: until a radio setting is accepted the
        # radio path (forced by the link counters) must decide exactly as it does.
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
        if robot is None:
            accepted = self.attempt(self.system.set_medium_params, model, params)
        else:
            params.pop("model", None)  # system-wide only
            accepted = self.attempt(self.system.set_medium_params, model, params, "robot", robot)
        self.radio_set = self.radio_set or bool(accepted)  # the reference is the thesis's

    @invariant()
    def transmit_queues_hold_what_stats_say(self) -> None:
        queues = self.system.medium.robots.values()
        assert self.system.stats.transmitting == sum(len(r.queue) for r in queues)
        for robot in queues:
            assert robot.queue.bytes == sum(e.size for e in robot.queue.entries)

    @invariant()
    def nothing_waits_past_its_ttl(self) -> None:
        tick = self.system.tick
        for record in self.system.records():
            assert all(c.expires is None or c.expires >= tick for c in record.queue)

    @rule(a=NAMES, b=NAMES, blocked=st.booleans(), loss=st.floats(-1, 20), directed=st.booleans())
    def obstruction(self, a: str, b: str, blocked: bool, loss: float, directed: bool) -> None:
        row = {"a": a, "b": b, "blocked": blocked, "extra_loss_db": loss, "directed": directed}
        if self.attempt(self.system.update_geometry, (), None, [row]):
            self.radio_set = True

    @invariant()
    def link_counters_sum_to_the_global_ones(self) -> None:
        attempts, delivered, dropped = self.system.link_stats.totals()
        stats = self.system.stats
        assert (attempts, delivered) == (stats.created, stats.delivered)
        assert +dropped == +stats.dropped


RadioCommModel.TestCase.settings = settings(
    max_examples=100,
    stateful_step_count=50,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
TestRadioCommModel = RadioCommModel.TestCase


class MediumCommModel(RadioCommModel):
    """As above with the medium on from the start, so every send goes through the
    transmit queues and the tick boundary; the rules then change it at random."""

    def __init__(self) -> None:
        super().__init__()
        medium = self.system.set_medium_params
        medium("bandwidth", {"tx_bits_per_tick": 24, "queue_messages": 3})
        medium("rx_capacity", {"rx_bits_per_tick": 32})
        medium("contention", {"model": "collision", "half_duplex": True})
        medium("expiry", {"ttl_ticks": 4})
        self.radio_set = True  # the thesis's reference does not model the medium


MediumCommModel.TestCase.settings = settings(
    max_examples=60,
    stateful_step_count=50,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
TestMediumCommModel = MediumCommModel.TestCase
