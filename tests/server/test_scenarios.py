"""The thesis's integration scenarios 1-16 (Chapter 7 §7.2), end to end over TCP:
robots, an environment feeding ticks and geometry, and a control panel."""

from __future__ import annotations

import pytest

from tests.server.harness import Sim, senders

NAMES = ["a", "b", "c", "d"]
LINE = {"a": [0, 0], "b": [5, 0], "c": [10, 0], "d": [20, 0]}


async def robots(sim: Sim, comm_type: int) -> None:
    for name in NAMES:
        await sim.robot(name, comm_type)


async def everyone_broadcasts(sim: Sim) -> dict[str, list[str]]:
    for name in NAMES:
        await sim.robots[name].broadcast(name)
    return {n: sorted(senders(d)) for n, d in (await sim.step()).items()}


async def test_scenario_01_default_broadcast(sim: Sim) -> None:
    await robots(sim, 1)
    assert await everyone_broadcasts(sim) == {n: sorted(set(NAMES) - {n}) for n in NAMES}


async def test_scenario_02_disable_broadcast_capability(sim: Sim) -> None:
    await robots(sim, 1)
    panel = await sim.control()
    await panel.disable_broadcast("d")
    heard = await everyone_broadcasts(sim)
    assert heard == {"a": ["b", "c"], "b": ["a", "c"], "c": ["a", "b"], "d": []}


async def test_scenario_03_default_point_to_point(sim: Sim) -> None:
    await robots(sim, 2)
    await sim.robots["a"].send("c", "hello c")
    got = await sim.step()
    assert {n: [x.content for x in d] for n, d in got.items()} == {
        "a": [],
        "b": [],
        "c": ["hello c"],
        "d": [],
    }


async def test_scenario_04_disable_point_to_point_capability(sim: Sim) -> None:
    await robots(sim, 2)
    panel = await sim.control()
    await panel.disable_p2p("d")
    await sim.robots["a"].send("d", "to d")
    await sim.robots["d"].send("a", "from d")
    got = await sim.step()
    assert got == {n: [] for n in NAMES}


async def test_scenario_05_disable_system_link(sim: Sim) -> None:
    await robots(sim, 3)
    panel = await sim.control()
    await panel.shutdown_all_links()
    await sim.robots["a"].send("b", "p2p")
    assert await everyone_broadcasts(sim) == {n: [] for n in NAMES}


async def test_scenario_06_disable_outgoing_link(sim: Sim) -> None:
    await robots(sim, 3)
    panel = await sim.control()
    await panel.shutdown_send_link("a")
    heard = await everyone_broadcasts(sim)
    assert [n for n, s in heard.items() if "a" in s] == []


async def test_scenario_07_disable_incoming_link(sim: Sim) -> None:
    await robots(sim, 3)
    panel = await sim.control()
    await panel.shutdown_receive_link("b")
    heard = await everyone_broadcasts(sim)
    assert (heard["b"], heard["a"]) == ([], ["b", "c", "d"])


async def received_at(sim: Sim, sender: str, receiver: str) -> list[tuple[int, int, int]]:
    """Send p2p now; step until it arrives; (tick it arrived, sent_tick, received_tick)."""
    await sim.robots[sender].send(receiver, "timed")
    for _ in range(10):
        got = await sim.step()
        if got[receiver]:
            d = got[receiver][0]
            return [(sim.server.core.tick, d.sent_tick, d.received_tick)]
    return []


@pytest.mark.parametrize(
    ("system_delay", "pair_delay", "expected"),
    [(3, None, 3), (None, 2, 2), (3, 2, 5)],
    ids=["scenario_08_system_delay", "scenario_09_robot_delay", "scenario_10_both"],
)
async def test_scenarios_08_to_10_delay(
    sim: Sim, system_delay: int | None, pair_delay: int | None, expected: int
) -> None:
    await robots(sim, 3)
    panel = await sim.control()
    await sim.step()  # tick 1: the message is sent at tick 1
    if system_delay is not None:
        await panel.set_delay(system_delay)
    if pair_delay is not None:
        await panel.set_robot_delay("b", "a", pair_delay)
    assert await received_at(sim, "a", "b") == [(1 + expected, 1, 1 + expected)]


@pytest.mark.parametrize(
    ("system_range", "robot_range", "expected"),
    [(10, None, ["b", "c"]), (None, 5, ["b"]), (5, 5, ["b", "c"])],
    ids=["scenario_11_system_range", "scenario_12_robot_range", "scenario_13_sum"],
)
async def test_scenarios_11_to_13_range(
    sim: Sim, system_range: int | None, robot_range: int | None, expected: list[str]
) -> None:
    await robots(sim, 3)
    panel = await sim.control()
    await sim.step(positions=LINE)
    if system_range is not None:
        await panel.set_range(system_range)
    if robot_range is not None:
        await panel.set_robot_range("a", robot_range)
    await sim.robots["a"].broadcast("x")
    got = await sim.step()
    assert sorted(n for n, d in got.items() if d) == expected


DRAWS = 2000
# Binomial sd at n = 2,000 is at most 0.0112; 0.035 is just over three of them.
TOLERANCE = 0.035


@pytest.mark.parametrize(
    ("system_prob", "pair_prob", "expected"),
    [(30, None, 0.30), (None, 70, 0.70), (30, 70, 0.50)],
    ids=["scenario_14_system_prob", "scenario_15_robot_prob", "scenario_16_average"],
)
async def test_scenarios_14_to_16_probability(
    sim: Sim, system_prob: int | None, pair_prob: int | None, expected: float
) -> None:
    a = await sim.robot("a")
    await sim.robot("b")
    panel = await sim.control()
    if system_prob is not None:
        await panel.set_delivery_prob(system_prob)
    if pair_prob is not None:
        await panel.set_robot_delivery_prob("a", "b", pair_prob)
    for i in range(DRAWS):
        await a.send("b", i)
    got = await sim.step()
    assert len(got["b"]) / DRAWS == pytest.approx(expected, abs=TOLERANCE)
    stats = await panel.stats()
    assert stats["copies"]["delivered"] + stats["copies"]["dropped"]["lost"] == DRAWS
