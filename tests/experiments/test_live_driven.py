"""serve --scenario --clock with [motion] and [[traffic]]: the server moves the scenario's
robots and sends for them while no environment is connected, exactly as ``commserver
run`` does for the same seed; an environment that connects takes over.  The ticks are
run by hand here (a clock of CLOCK seconds never fires during a test)."""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Any

from commserver.experiments.batch import BatchRun
from commserver.experiments.scenario import load, loads
from commserver.experiments.serve import LiveScenario, driven
from tests.server.harness import WAIT, running

ROOT = Path(__file__).resolve().parents[2]
TICKS = 40
CLOCK = 3600.0  # the server has a clock (so the scenario is driven) that never ticks here
SCENARIO = """
[system]
range = 15.0
delay = 1
delivery_prob = 80
[fleet]
count = 8
[motion]
box = [40.0, 40.0]
speed = [1.0, 3.0]
[[traffic]]
pattern = "broadcast"
every = 2
size = 8
[[traffic]]
pattern = "p2p"
senders = ["r1", "r2"]
to = "r0"
every = 1
size = 8
[[at]]
tick = 10
op = "shutdown_receive_link"
args = { name = "r3" }
"""


async def test_a_driven_scenario_on_the_server_gives_the_batch_runs_counts() -> None:
    # The same seed: the same walk, the same sends, the same draws, so the same counters.
    expected = BatchRun(loads(SCENARIO), seed=3, ticks=TICKS)
    expected.run()
    async with running(seed=3, clock=CLOCK) as sim:
        live = LiveScenario(sim.server, loads(SCENARIO))
        world = sim.server.worlds.get(None)
        for tick in range(1, TICKS + 1):
            await world.run_tick(tick)
        assert live.driver is not None
        assert live.driver.refused == 0
        actual = sim.server.core.snapshot_stats()
    wanted = expected.core.snapshot_stats()
    assert actual["copies"] == wanted["copies"]
    assert actual["messages"] == wanted["messages"]
    copies = actual["copies"]
    assert isinstance(copies, dict)
    assert copies["delivered"] > 100


async def test_a_panel_sees_the_driven_swarm_move_and_deliver() -> None:
    async with running(seed=1, clock=CLOCK) as sim:
        LiveScenario(sim.server, loads(SCENARIO))
        panel = await sim.control()
        await panel.subscribe()
        world = sim.server.worlds.get(None)
        for tick in range(1, 4):
            await world.run_tick(tick)
        events: list[dict[str, Any]] = []
        while len(events) < 3:
            event = await asyncio.wait_for(panel.next_event(), WAIT)
            if event["kind"] == "tick":
                events.append(event)
    assert sum(e["delivered"] for e in events) > 0
    assert events[-1]["positions"]  # the scenario placed its robots


async def test_an_environment_that_connects_takes_over_and_a_client_resumes_a_robot() -> None:
    async with running(clock=CLOCK) as sim:
        live = LiveScenario(sim.server, loads(SCENARIO))
        world = sim.server.worlds.get(None)
        await world.run_tick(1)
        assert live.driver is not None
        assert "r0" in live.driver.own
        env = await sim.environment()
        await asyncio.wait_for(env.tick(2), WAIT)
        assert live.driver.own == set()  # let go: nothing is driven now
        robot = await sim.robot("r0")
        assert robot.welcome.resumed is True


async def test_without_a_clock_the_scenario_is_driven_from_outside_as_before() -> None:
    async with running() as sim:
        live = LiveScenario(sim.server, loads(SCENARIO))
        assert live.driver is None
        robot = await sim.robot("r0")  # the record the scenario prepared, free to resume
        assert robot.welcome.resumed is True


def test_the_live_swarm_example_is_a_driven_scenario() -> None:
    assert driven(load(ROOT / "examples" / "scenarios" / "live-swarm.toml"))
    assert not driven(loads("[fleet]\ncount = 2\n"))
