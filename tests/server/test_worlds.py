"""Many worlds in one server: isolation, the default world, the world ops, errors."""

from __future__ import annotations

import asyncio
from contextlib import AsyncExitStack

import pytest

from commserver.client import ControlClient, EnvironmentClient, RobotClient
from commserver.client.base import BaseClient
from commserver.exceptions import ServerReplyError
from tests.server.harness import WAIT, Sim, running, until_marker

TICKS = 12
RECEIVERS = ("r1", "r2", "r3")


async def drive_world(sim: Sim, world: str, stack: AsyncExitStack) -> list[tuple[int, str, bytes]]:
    """A lossy broadcast run in ``world``: (tick, receiver, content) of every delivery."""
    port = sim.server.ports
    panel = await stack.enter_async_context(ControlClient(port=port["control"], world=world))
    await panel.request("set_delivery_prob", prob=0.5)  # seeded per-copy draws decide
    sender = await stack.enter_async_context(
        RobotClient("s", port=port["robot"], world=world, step_markers=True)
    )
    robots = {
        name: await stack.enter_async_context(
            RobotClient(name, port=port["robot"], world=world, step_markers=True)
        )
        for name in RECEIVERS
    }
    env = await stack.enter_async_context(EnvironmentClient(port=port["environment"], world=world))
    got: list[tuple[int, str, bytes]] = []
    for tick in range(1, TICKS + 1):
        for n in range(4):
            await sender.send("broadcast", f"{tick}.{n}".encode())
        await asyncio.wait_for(sender.ping(), WAIT)  # the sends are in before the tick
        await asyncio.wait_for(env.tick(tick), WAIT)
        for name, robot in robots.items():
            got += [(tick, name, d.content) for d in await until_marker(robot, tick)]
    return got


async def busy_world(sim: Sim, world: str, stop: asyncio.Event, stack: AsyncExitStack) -> int:
    """Another world's traffic, until ``stop``: a robot broadcasting to a listener."""
    port = sim.server.ports["robot"]
    a = await stack.enter_async_context(RobotClient("s", port=port, world=world))
    await stack.enter_async_context(RobotClient("r1", port=port, world=world))
    sent = 0
    while not stop.is_set():
        await a.send("broadcast", b"noise")
        await asyncio.wait_for(a.ping(), WAIT)  # an acknowledged round, never a sleep
        sent += 1
    return sent


async def test_a_worlds_deliveries_do_not_depend_on_other_worlds() -> None:
    async with running() as sim, AsyncExitStack() as stack:
        panel = await sim.control()
        await panel.request("create_world", name="alone", seed=11)
        alone = await drive_world(sim, "alone", stack)
        await panel.request("create_world", name="beside", seed=11)
        for i in range(63):
            await panel.request("create_world", name=f"busy{i}", seed=i)
        stop = asyncio.Event()
        busy = [asyncio.create_task(busy_world(sim, f"busy{i}", stop, stack)) for i in range(63)]
        beside = await drive_world(sim, "beside", stack)
        stop.set()
        sent = await asyncio.wait_for(asyncio.gather(*busy), WAIT * 4)
    # The 0.5 loss keeps some and drops some: the comparison is not vacuous.
    assert 0 < len(alone) < TICKS * 4 * len(RECEIVERS)
    assert sum(sent) >= 63  # every busy world sent at least once while "beside" ran
    assert alone == beside


async def test_hello_without_world_joins_default(sim: Sim) -> None:
    await sim.robot("a")
    panel = await sim.control()
    worlds = (await panel.request("list_worlds"))["worlds"]
    assert [(w["name"], w["robots"]) for w in worlds] == [("default", 1)]
    assert (await panel.request("stats"))["world"] == "default"


@pytest.mark.parametrize("endpoint", ["robot", "environment", "control"])
async def test_unknown_world_is_a_clear_fatal_error(sim: Sim, endpoint: str) -> None:
    port = sim.server.ports[endpoint]
    client: BaseClient
    if endpoint == "robot":
        client = RobotClient("a", port=port, world="nowhere")
    elif endpoint == "environment":
        client = EnvironmentClient(port=port, world="nowhere")
    else:
        client = ControlClient(port=port, world="nowhere")
    with pytest.raises(ServerReplyError) as info:
        await client.connect()
    assert info.value.code == "unknown_world"
    assert "'nowhere'" in info.value.message


async def test_worlds_keep_robots_and_environments_apart(sim: Sim) -> None:
    panel = await sim.control()
    created = await panel.request("create_world", name="w1", seed=7)
    assert (created["name"], created["seed"], created["robots"]) == ("w1", 7, 0)
    await sim.robot("a")
    port = sim.server.ports
    async with (
        RobotClient("a", port=port["robot"], world="w1"),  # the same name, another world
        EnvironmentClient(port=port["environment"], world="w1") as env1,
        EnvironmentClient(port=port["environment"]),  # one environment per world
        ControlClient(port=port["control"], world="w1") as panel1,
    ):
        assert await panel1.request("list_robots") == ["a"]
        assert (await env1.tick(5)).tick == 5
        assert (await panel1.request("get_config"))["seed"] == 7
        listed = {w["name"]: w for w in (await panel.request("list_worlds"))["worlds"]}
        assert (listed["w1"]["tick"], listed["default"]["tick"]) == (5, 0)
        assert listed["w1"]["environment"]
        assert listed["default"]["environment"]


async def test_world_op_errors(sim: Sim) -> None:
    panel = await sim.control()
    await panel.request("create_world", name="w1")
    cases = [
        ("create_world", {"name": "w1"}, "world_exists"),
        ("create_world", {"name": "bad name"}, "invalid_args"),
        ("create_world", {"name": "w2", "seed": "x"}, "invalid_args"),
        ("remove_world", {"name": "default"}, "invalid_args"),
        ("remove_world", {"name": "nowhere"}, "unknown_world"),
    ]
    for op, args, code in cases:
        with pytest.raises(ServerReplyError) as info:
            await panel.request(op, **args)
        assert (op, info.value.code) == (op, code)
    assert [w["name"] for w in (await panel.request("list_worlds"))["worlds"]] == [
        "default",
        "w1",
    ]


async def test_remove_world_closes_its_connections_only(sim: Sim) -> None:
    panel = await sim.control()
    await panel.request("create_world", name="w1")
    keep = await sim.robot("a")
    gone = RobotClient("a", port=sim.server.ports["robot"], world="w1")
    await gone.connect()
    answer = await panel.request("remove_world", name="w1")
    assert answer == {"removed": "w1", "connections_closed": 1}
    with pytest.raises(ServerReplyError) as info:
        await asyncio.wait_for(gone.until_tick(10**9), WAIT)
    assert info.value.code == "world_removed"
    await gone.close()
    await asyncio.wait_for(keep.ping(), WAIT)  # the default world's robot still answers
    assert await panel.request("list_robots") == ["a"]
    assert [w["name"] for w in (await panel.request("list_worlds"))["worlds"]] == ["default"]


async def test_the_number_of_worlds_is_bounded() -> None:
    async with running(max_worlds=2) as sim:  # default and one more
        panel = await sim.control()
        await panel.request("create_world", name="w1")
        with pytest.raises(ServerReplyError) as info:
            await panel.request("create_world", name="w2")
        assert info.value.code == "too_many_worlds"
        assert "--max-worlds" in info.value.message
        await panel.request("remove_world", name="w1")
        assert (await panel.request("create_world", name="w2"))["name"] == "w2"


def test_the_world_errors_are_the_exceptions_modules_re_exported_here() -> None:
    from commserver import exceptions
    from commserver.server import worlds

    names = ["UnknownWorldError", "WorldExistsError", "TooManyWorldsError"]
    names += ["WorldRemovedError", "WorldLostError"]
    assert [getattr(worlds, n) for n in names] == [getattr(exceptions, n) for n in names]
    assert set(names) <= set(worlds.__all__)
