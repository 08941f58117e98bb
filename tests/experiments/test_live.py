"""serve --scenario: the same scenario and seed through the real TCP server give the same
deliveries as ``commserver run``; timeline entries run before their tick's deliveries."""

from __future__ import annotations

import asyncio
import io
import json
from typing import Any

from commserver.client import EnvironmentClient, RobotClient
from commserver.experiments.batch import BatchRun
from commserver.experiments.motion import motion_for
from commserver.experiments.scenario import Scenario, loads
from commserver.experiments.serve import LiveScenario
from commserver.experiments.traffic import TrafficPlan
from tests.server.harness import WAIT, Sim, running, until_marker

TICKS = 12
SCENARIO = """
[scenario]
seed = 11
[system]
range = 14.0
delay = 1
delivery_prob = 70
[fleet]
count = 6
[robots.hub]
range = 10.0
groups = ["team"]
[groups]
team = ["r0", "r3"]
[[pairs]]
robot1 = "r0"
robot2 = "hub"
delay = 2
delivery_prob = 40
[[at]]
tick = 4
op = "set_delay"
args = { delay = 0 }
[[at]]
tick = 5
every = 3
until = 11
op = "shutdown_receive_link"
args = { name = "r2" }
[[at]]
tick = 6
every = 3
op = "startup_receive_link"
args = { name = "r2" }
[motion]
box = [30.0, 30.0]
speed = [1.0, 3.0]
[[traffic]]
pattern = "broadcast"
every = 1
size = 8
[[traffic]]
pattern = "p2p"
senders = ["r1", "r4"]
to = "hub"
every = 2
size = 8
[[traffic]]
pattern = "group"
senders = ["hub", "r5"]
group = "team"
every = 3
size = 8
"""

Delivery = tuple[int, str, str, str, int]  # received tick, from, to, content, sent tick


def batch_deliveries(scenario: Scenario) -> set[Delivery]:
    trace = io.StringIO()
    BatchRun(scenario, ticks=TICKS, trace=trace).run()
    records = [json.loads(line) for line in trace.getvalue().splitlines()]
    return {
        (r["tick"], r["from"], r["to"], r["content"], r["sent_tick"])
        for r in records
        if r["event"] == "deliver"
    }


async def server_deliveries(sim: Sim, scenario: Scenario) -> set[Delivery]:
    LiveScenario(sim.server, scenario)
    names = list(scenario.robots)
    robots = {n: await sim.robot(n) for n in names}
    env = await sim.environment()
    motion = motion_for(names, scenario.file.motion, scenario.file.scenario.seed, scenario.base_dir)
    traffic = TrafficPlan(scenario.file.traffic, names)
    got: set[Delivery] = set()
    for tick in range(1, TICKS + 2):
        await asyncio.wait_for(env.tick(tick, positions=motion.positions(tick)), WAIT)
        for name, robot in robots.items():
            for d in await until_marker(robot, tick):
                got.add((d.received_tick, d.from_, name, str(d.content), d.sent_tick))
        if tick > TICKS:
            break
        for send, size in traffic.sends(tick):
            await _send(robots[send.sender], send.kind, send.to, traffic.content(send.sender, size))
        for robot in robots.values():  # every send handled before the next tick frame
            await asyncio.wait_for(robot.ping(), WAIT)
    return {d for d in got if d[0] <= TICKS}  # tick TICKS + 1 only flushed the last sends


async def _send(robot: RobotClient, kind: Any, to: str, content: str) -> None:
    if kind == "multicast":
        await robot.multicast(to, content)
    else:
        await robot.send(to, content)


async def test_run_equals_the_same_scenario_through_the_tcp_server() -> None:
    scenario = loads(SCENARIO)
    expected = batch_deliveries(scenario)
    async with running(seed=11) as sim:
        actual = await server_deliveries(sim, scenario)
        live = sim.server.scenario
        assert isinstance(live, LiveScenario)
        assert (live.applied, live.errors) == (7, 0)
    assert len(expected) > 50  # the scenario exercises range, loss, delay and the timeline
    assert expected == actual


async def test_an_entry_runs_before_its_ticks_deliveries_on_the_server() -> None:
    text = (
        "[system]\ndelay = 1\n[robots.a]\n[robots.b]\n"
        '[[at]]\ntick = 2\nop = "shutdown_receive_link"\nargs = { name = "b" }\n'
    )
    async with running() as sim:
        LiveScenario(sim.server, loads(text))
        a, b = await sim.robot("a"), await sim.robot("b")
        await sim.step()  # tick 1
        await a.send("b", "cut before delivery")  # due at tick 2
        at_two = await sim.step()
        assert at_two["b"] == []
        assert sim.server.core.snapshot_stats()["copies"] == {
            "created": 1,
            "delivered": 0,
            "pending": 0,
            "dropped": {"receive_link_down": 1},
        }
        assert b.welcome.resumed is True  # b connected to the record the scenario prepared


async def test_get_config_shows_the_scenario_and_its_next_pending_entry() -> None:
    text = '[[at]]\ntick = 3\nevery = 2\nop = "set_delay"\nargs = { delay = 2 }\n'
    async with running() as sim:
        panel = await sim.control()
        assert (await panel.get_config())["timeline"] is None
        LiveScenario(sim.server, loads(text, source="s.toml"))
        for _ in range(3):
            await sim.step()  # tick 3: the entry runs once
        config = await panel.get_config()
        assert (await panel.get_system())["delay"] == 2
    assert config["timeline"] == {
        "name": "",
        "world": "default",
        "entries": 1,
        "applied": 1,
        "errors": 0,
        "next": {"tick": 5, "op": "set_delay", "args": {"delay": 2}, "entry": 1},
    }


async def test_a_scenario_runs_on_the_world_scenario_world_names() -> None:
    text = (
        "[system]\ndelay = 1\n[robots.a]\n[robots.b]\n"
        '[[at]]\ntick = 2\nop = "shutdown_receive_link"\nargs = { name = "b" }\n'
    )
    async with running(scenario_world="env-3", seed=5) as sim:
        live = LiveScenario(sim.server, loads(text))  # creates env-3, its setup there
        port = sim.server.ports
        env3 = sim.server.worlds.get("env-3")
        assert (env3.seed, sorted(env3.core.list_robots())) == (5, ["a", "b"])
        assert sim.server.core.list_robots() == []  # the default world is untouched
        async with (
            RobotClient("a", port=port["robot"], world="env-3") as a,
            RobotClient("b", port=port["robot"], world="env-3", step_markers=True) as b,
            EnvironmentClient(port=port["environment"], world="env-3") as env,
        ):
            await env.tick(1)
            await a.send("b", "cut before delivery")  # due at tick 2, when b's link goes
            await a.ping()
            await env.tick(2)
            assert await until_marker(b, 2) == []
            assert b.welcome.resumed is True  # the record the scenario prepared
        await sim.step()  # the default world's clock moves on its own: no entry runs there
        await sim.step()
        assert (live.applied, live.errors, live.describe()["world"]) == (1, 0, "env-3")
        stats = env3.core.snapshot_stats()["copies"]
        assert isinstance(stats, dict)
        assert stats["dropped"] == {"receive_link_down": 1}
