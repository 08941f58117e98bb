"""reset and get_config over the control endpoint."""

from __future__ import annotations

import asyncio

import pytest

from commserver.exceptions import ServerReplyError
from tests.server.harness import WAIT, running


async def test_get_config_reports_the_seed_and_settings_but_never_a_token() -> None:
    async with running(seed=11, control_token="s3cret") as sim:
        panel = await sim.control(token="s3cret")
        config = await panel.get_config()
    assert (config["seed"], config["control_token"], config["robot_token"]) == (11, "<set>", None)
    assert config["ports"] == sim.server.ports
    assert "s3cret" not in str(config)


async def test_reset_with_remove_robots_closes_their_connections() -> None:
    async with running() as sim:
        robot = await sim.robot("r1")
        panel = await sim.control()
        await panel.set_delay(4)
        assert await panel.reset(remove_robots=True) == {"removed": ["r1"]}
        with pytest.raises(ServerReplyError) as closed:
            await asyncio.wait_for(robot.receive(), WAIT)
        assert closed.value.code == "removed"
        assert (await panel.get_system())["delay"] == 0
        assert await panel.list_robots() == []
