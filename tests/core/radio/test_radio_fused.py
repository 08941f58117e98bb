"""The fused radio loop (``core/radio_fused.py``) against the per-copy stages.

The same random scenario runs through two cores: one takes the fused loop wherever its
condition holds, the other is forced through the stages (``FORCE_GENERAL``).  Random
seeds, robot sets and positions (some unknown, some explicit pair distances), radio
values inside their bounds, range on and off, p2p, multicast and broadcast (past the
range index's threshold too), small queue limits, jitter, links and capabilities off,
the thesis's probability and delay, a TTL, and repeated sends so burst chains and FIFO
step.  After every step the SendResults must be equal (drop counts in the same key
order); at the end every queue, counter and link state.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from commserver.bench import swarm
from commserver.core import CommSystem, Kind, radio_fused
from commserver.core.types import SendResult

BROADCAST_ONLY = 0b010  # comm_type bits: p2p 1, broadcast 2, multicast 4


@dataclass
class Scenario:
    """Everything both cores are given, in order."""

    seed: int
    names: list[str]
    comm_types: list[int]
    positions: dict[str, list[float]]
    pairs: list[list[object]]
    system_range: float | None
    robot_range: tuple[int, float] | None
    params: dict[str, dict[str, Any]]
    delay: int
    probability: float | None
    queue_limit: int
    ttl: int | None
    receive_off: list[int]
    ops: list[tuple[Any, ...]]


def floats(low: float, high: float) -> st.SearchStrategy[float]:
    return st.floats(low, high, allow_nan=False, allow_infinity=False)


def radio_params() -> st.SearchStrategy[dict[str, dict[str, Any]]]:
    """The models the fused loop covers, values inside their bounds; some left unset."""
    path_loss = st.fixed_dictionaries(
        {
            "kind": st.sampled_from(["log_distance", "log_distance", "three_log", "friis"]),
            "ref_loss_db": floats(0, 80),
            "ref_distance": floats(0.5, 5),
            "exponent": floats(0, 6),
            "tx_power_dbm": floats(-20, 30),
            "shadowing_sigma_db": st.sampled_from([0.0, 6.0]) | floats(0, 12),
        }
    )
    reception = st.fixed_dictionaries({"sensitivity_dbm": st.just(-200.0) | floats(-110, -20)})
    burst = st.fixed_dictionaries(
        {"p": floats(0, 1), "r": floats(0, 1), "loss_bad": floats(0, 1)},
        optional={"loss_good": floats(0, 1)},
    )
    jitter = st.fixed_dictionaries(
        {"amount": st.sampled_from([0.0, 1.0]) | floats(0, 4)},
        optional={
            "kind": st.sampled_from(["uniform", "normal"]),
            "order": st.sampled_from(["fifo", "reorder"]),
        },
    )
    propagation = st.fixed_dictionaries({"speed": st.sampled_from([0.0]) | floats(1, 60)})
    return st.fixed_dictionaries(
        {"path_loss": path_loss, "reception": reception},
        optional={"burst_loss": burst, "jitter": jitter, "propagation": propagation},
    )


def operations(count: int) -> st.SearchStrategy[list[tuple[Any, ...]]]:
    robot = st.integers(0, count - 1)
    send = st.tuples(
        st.just("send"),
        robot,
        st.sampled_from(["p2p", "broadcast", "broadcast", "multicast"]),
        robot,
    )
    move = st.tuples(st.just("move"), robot, floats(0, 150), floats(0, 150))
    step = st.sampled_from([("tick",), ("take",)])
    return st.lists(send | send | send | move | step, min_size=5, max_size=40)


@st.composite
def scenarios(draw: st.DrawFn) -> Scenario:
    count = draw(st.integers(2, 12) | st.integers(64, 70))
    names = [f"r{i}" for i in range(count)]
    side = draw(floats(5, 200))
    coord = floats(0, side)
    positions = {
        n: [draw(coord), draw(coord)] for n in names if draw(st.integers(0, 9))
    }  # about one in ten unknown
    pair = st.tuples(st.sampled_from(names), st.sampled_from(names), floats(0, 100))
    pairs = [[a, b, d] for a, b, d in draw(st.lists(pair, max_size=3)) if a != b]
    return Scenario(
        seed=draw(st.integers(-(2**63), 2**63 - 1)),
        names=names,
        comm_types=[draw(st.sampled_from([7, 7, 7, BROADCAST_ONLY, 5])) for _ in names],
        positions=positions,
        pairs=pairs,
        system_range=draw(st.none() | floats(0, 150)),
        robot_range=draw(st.none() | st.tuples(st.integers(0, count - 1), floats(0, 50))),
        params=draw(radio_params()),
        delay=draw(st.integers(0, 3)),
        probability=draw(st.none() | floats(0, 100)),
        queue_limit=draw(st.sampled_from([1, 2, 3]) | st.integers(4, 40)),
        ttl=draw(st.none() | st.integers(0, 3)),
        receive_off=draw(st.lists(st.integers(0, count - 1), max_size=2)),
        ops=draw(operations(count)),
    )


@contextmanager
def general(forced: bool) -> Iterator[None]:
    """The per-copy stages for everything inside, when ``forced``."""
    before = radio_fused.FORCE_GENERAL
    radio_fused.FORCE_GENERAL = forced
    try:
        yield
    finally:
        radio_fused.FORCE_GENERAL = before


def build(scenario: Scenario) -> CommSystem:
    core = CommSystem(scenario.seed, queue_limit=scenario.queue_limit)
    for name, comm_type in zip(scenario.names, scenario.comm_types, strict=True):
        core.register(name, comm_type)
        core.add_to_group("g", name)
    for i in scenario.receive_off:
        core.shutdown_receive_link(scenario.names[i])
    core.update_geometry(scenario.pairs, scenario.positions)
    core.set_range(scenario.system_range)
    if scenario.robot_range is not None:
        core.set_robot_range(scenario.names[scenario.robot_range[0]], scenario.robot_range[1])
    for model, values in scenario.params.items():
        core.set_radio_params(model, values)
    core.set_delay(scenario.delay)
    core.set_delivery_prob(scenario.probability)
    if scenario.ttl is not None:
        core.set_medium_params("expiry", {"ttl_ticks": scenario.ttl})
    return core


def answer(result: SendResult) -> tuple[object, ...]:
    """Everything a send answers, drop counts with their key order."""
    return result.rejected, result.queued, result.due_now, list(result.dropped.items())


def step(core: CommSystem, scenario: Scenario, op: tuple[Any, ...]) -> object:
    """One operation; what it answered."""
    names = scenario.names
    if op[0] == "send":
        kind = {"p2p": Kind.P2P, "broadcast": Kind.BROADCAST, "multicast": Kind.MULTICAST}[op[2]]
        to = {"p2p": names[op[3]], "broadcast": "broadcast", "multicast": "g"}[op[2]]
        return answer(core.send(names[op[1]], kind, to, b"x"))
    if op[0] == "move":
        core.update_geometry((), {names[op[1]]: [op[2], op[3]]})
        return None
    if op[0] == "tick":
        return core.advance(core.tick + 1)
    return [(c.sender, c.receiver, c.received_tick) for n in names for c in core.take_due(n, 2)]


def everything(core: CommSystem) -> dict[str, object]:
    """Queues (every copy's fields), counters (key order too), link states."""
    stats = core.stats
    return {
        "queues": {r.name: [tuple(c) for c in r.queue] for r in core.records()},
        "stats": core.snapshot_stats(),
        "dropped": list(stats.dropped.items()),
        "counts": (stats.created, stats.pending, stats.delivered, stats.accepted),
        "links": {
            key: (s.bad, s.last_received, s.since_reorder)
            for key, s in sorted(core.radio.states.items())
        },
    }


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenarios())
def test_fused_loop_decides_as_the_stages(scenario: Scenario) -> None:
    fused, stages = build(scenario), build(scenario)
    for op in scenario.ops:
        got = step(fused, scenario, op)
        with general(True):
            expected = step(stages, scenario, op)
        assert got == expected, op
    assert everything(fused) == everything(stages)


def test_the_common_profiles_take_the_fused_loop(monkeypatch: pytest.MonkeyPatch) -> None:
    """The swarm profile and workload 7's (scripts/core_cost.py RADIO) are covered,
    with and without a range, from ``MIN_COPIES`` receivers on: the comparison above is
    not vacuous for them."""
    taken: list[tuple[Any, ...]] = []
    original = radio_fused.fan_out

    def counting(*args: Any) -> None:
        taken.append(args)
        original(*args)

    monkeypatch.setattr(radio_fused, "fan_out", counting)
    radio7: dict[str, dict[str, object]] = {
        "path_loss": {"kind": "log_distance", "shadowing_sigma_db": 6.0},
        "burst_loss": {"p": 0.05, "r": 0.3},
        "jitter": {"amount": 1.0},
    }
    for profile in (swarm.profile(), radio7):
        for range_limit in (None, 50.0):
            core = CommSystem(1)
            for model, values in profile.items():
                core.set_radio_params(model, values)
            core.set_range(range_limit)
            count = radio_fused.MIN_COPIES + 1  # the sender and MIN_COPIES receivers
            for i in range(count):
                core.register(f"r{i}", 7)
            core.update_geometry((), {f"r{i}": [5.0 * i, 0.0] for i in range(count)})
            before = len(taken)
            core.send("r0", Kind.BROADCAST, "broadcast", b"x")
            assert len(taken) == before + 1, (profile, range_limit)
