"""'Connected' has one source of truth: the core's registry; the server follows it."""

from __future__ import annotations

from tests.server.harness import Sim


async def test_a_removed_robot_is_no_longer_a_session_of_the_server(sim: Sim) -> None:
    await sim.robot("r1")
    panel = await sim.control()
    await panel.remove_robot("r1")
    # The control handler detaches the session before it answers, so this holds at once.
    assert "r1" not in sim.server.robots
    assert not sim.server.core.is_robot_exist("r1")


async def test_deliver_and_shutdown_skip_a_robot_the_core_no_longer_holds(sim: Sim) -> None:
    # Item 9.6: between remove_robot and the session's close, the three places that
    # kept "connected" disagreed and deliver() raised UnknownRobotError (from shutdown).
    await sim.robot("r1")
    sim.server.core.remove_robot("r1")
    assert sim.server.deliver(list(sim.server.robots)) == 0
    await sim.server.close()


async def test_get_robot_says_connected_as_the_registry_does(sim: Sim) -> None:
    await sim.robot("r1")
    panel = await sim.control()
    assert (await panel.get_robot("r1"))["connected"] is True
    await sim.disconnected("r1")
    assert (await panel.get_robot("r1"))["connected"] is False
    assert sim.server.core.is_connected("r1") is False
