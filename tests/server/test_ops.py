"""The one op dispatcher (server/ops.py): each face's policy, over a real server."""

from __future__ import annotations

import asyncio

import aiohttp
import pytest

from commserver.exceptions import ServerReplyError
from commserver.server.host import VIA_SCENARIO
from tests.server.harness import WAIT, running


async def test_a_panels_reset_kicks_with_the_panels_message_and_is_counted() -> None:
    async with running() as sim:
        robot = await sim.robot("r1")
        panel = await sim.control()
        assert await panel.reset(remove_robots=True) == {"removed": ["r1"]}
        with pytest.raises(ServerReplyError) as closed:
            await asyncio.wait_for(robot.receive(), WAIT)
        assert closed.value.server_message == "the control panel reset the server"
        assert sim.server.op_counts[("reset", "ok")] == 1


async def test_the_scenarios_ops_kick_with_its_message_and_are_not_a_peers_ops() -> None:
    # serve --scenario's timeline runs through the same dispatcher as the panel, on the
    # model only: not counted in commserver_control_ops, not published as control events.
    async with running() as sim:
        robot = await sim.robot("r1")
        server = sim.server
        server.run_op(server.world(), "remove_robot", {"name": "r1"}, VIA_SCENARIO)
        assert server.world().core.list_robots() == []
        with pytest.raises(ServerReplyError) as closed:
            await asyncio.wait_for(robot.receive(), WAIT)
        assert (closed.value.code, closed.value.server_message) == (
            "removed",
            "the scenario removed this robot",
        )
        assert server.op_counts == {}
        stats = server.run_op(server.world(), "stats", {}, VIA_SCENARIO)
        assert isinstance(stats, dict)
        assert "server" not in stats  # the model's own stats, as commserver run has them


async def test_http_and_control_count_into_the_same_table() -> None:
    async with running(http_port=0) as sim:
        panel = await sim.control()
        await panel.set_delay(2)
        url = f"http://127.0.0.1:{sim.server.ports['http']}"
        async with aiohttp.ClientSession(url) as session:
            async with session.post("/api/ops/set_delay", json={"delay": 3}) as response:
                assert response.status == 200
            async with session.post("/api/ops/set_delay", json={"delay": -5}) as response:
                assert response.status == 400
        assert sim.server.op_counts[("set_delay", "ok")] == 2
        assert sim.server.op_counts[("set_delay", "invalid_args")] == 1
