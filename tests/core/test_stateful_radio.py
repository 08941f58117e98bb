"""The stateful test with radio v2: every model set at random scopes (good values and
bad), obstruction rows, link statistics on from the start.  After each step the OCL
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
