"""Drive one world with the real clients over TCP (its host's shared ports, ``world=`` in
every hello) and record what every robot received."""

from __future__ import annotations

import asyncio
from contextlib import AsyncExitStack

from commserver.client import ControlClient, EnvironmentClient, RobotClient
from commserver.ray import Endpoints

WAIT = 10.0  # seconds one awaited reply may take (2 loaded cores, a Ray host in between)
Received = dict[str, list[tuple[int, str, object]]]


async def drive(ends: Endpoints, ticks: int = 5, robots: int = 4, prob: float = 50.0) -> Received:
    """Every robot broadcasts every tick with delivery probability ``prob``; who got what."""
    got: Received = {}
    async with AsyncExitStack() as stack:
        panel = await stack.enter_async_context(
            ControlClient(ends.host, ends.control, world=ends.world)
        )
        await asyncio.wait_for(panel.set_delivery_prob(prob), WAIT)
        env = await stack.enter_async_context(
            EnvironmentClient(ends.host, ends.environment, world=ends.world)
        )
        clients = [
            await stack.enter_async_context(
                RobotClient(
                    f"r{i}", host=ends.host, port=ends.robot, world=ends.world, step_markers=True
                )
            )
            for i in range(robots)
        ]
        got = {c.name: [] for c in clients}
        for tick in range(1, ticks + 1):
            for c in clients:
                await c.broadcast(f"{c.name}@{tick}")
                await asyncio.wait_for(c.ping(), WAIT)  # the server has the send
            await asyncio.wait_for(env.tick(tick), WAIT)
            for c in clients:
                for d in await asyncio.wait_for(c.until_tick(tick), WAIT):
                    got[c.name].append((tick, d.from_, d.content))
    return got
