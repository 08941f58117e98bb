"""A live server on ephemeral ports, and clients that wait on events, never on sleep."""

from __future__ import annotations

import asyncio
import dataclasses
from collections.abc import AsyncIterator, Awaitable, Callable
from contextlib import AsyncExitStack, asynccontextmanager
from typing import Any

from commserver.client import ControlClient, EnvironmentClient, RobotClient
from commserver.config import ServerConfig
from commserver.protocol import robot as frames
from commserver.server import CommServer

WAIT = 5.0  # seconds any awaited event may take before the test fails


def make_config(**overrides: Any) -> ServerConfig:
    # No HTTP endpoint unless a test asks for one (http_port=0): 7180 is never bound.
    base = ServerConfig(robot_port=0, environment_port=0, control_port=0, http_port=None)
    return dataclasses.replace(base, **overrides)


class Sim:
    """A running server with helpers to add robots and drive ticks."""

    def __init__(self, server: CommServer, stack: AsyncExitStack) -> None:
        self.server = server
        self.stack = stack
        self.robots: dict[str, RobotClient] = {}
        self.env: EnvironmentClient | None = None
        self.panel: ControlClient | None = None

    async def robot(self, name: str, comm_type: int = 7, **kwargs: Any) -> RobotClient:
        kwargs.setdefault("step_markers", True)
        client = RobotClient(name, comm_type, port=self.server.ports["robot"], **kwargs)
        await self.stack.enter_async_context(client)
        self.robots[name] = client
        return client

    def server_robot(self, name: str, comm_type: int = 7, **kwargs: Any) -> RobotClient:
        """A robot client not tracked by the harness (e.g. one that resumes)."""
        return RobotClient(name, comm_type, port=self.server.ports["robot"], **kwargs)

    async def environment(self, **kwargs: Any) -> EnvironmentClient:
        client = EnvironmentClient(port=self.server.ports["environment"], **kwargs)
        return await self.stack.enter_async_context(client)

    async def control(self, **kwargs: Any) -> ControlClient:
        client = ControlClient(port=self.server.ports["control"], **kwargs)
        return await self.stack.enter_async_context(client)

    async def disconnected(self, name: str) -> None:
        """Close a robot's client and return once the server has seen it go."""
        await self.robots.pop(name).close()
        panel = self.panel = self.panel or await self.control()

        async def gone() -> None:
            while (await panel.get_robot(name))["connected"]:
                pass  # each round trip is an acknowledged request, not a sleep

        await asyncio.wait_for(gone(), WAIT)

    async def step(self, **geometry: Any) -> dict[str, list[frames.Deliver]]:
        """Sync every robot, push the next tick, collect each robot's deliveries of it."""
        if self.env is None:
            self.env = await self.environment()
        for robot in self.robots.values():
            await asyncio.wait_for(robot.ping(), WAIT)
        tick = self.server.core.tick + 1
        await asyncio.wait_for(self.env.tick(tick, **geometry), WAIT)
        return {name: await until_marker(r, tick) for name, r in self.robots.items()}


async def until_marker(robot: RobotClient, tick: int) -> list[frames.Deliver]:
    """Deliveries before the step marker of ``tick``, within the test's wait bound."""
    return await asyncio.wait_for(robot.until_tick(tick), WAIT)


@asynccontextmanager
async def running(**overrides: Any) -> AsyncIterator[Sim]:
    async with AsyncExitStack() as stack:
        server = CommServer(make_config(**overrides))
        await server.start()
        stack.push_async_callback(server.close)
        yield Sim(server, stack)


async def until(check: Callable[[], Awaitable[bool]], wait: float = WAIT) -> None:
    """Repeat an acknowledged check (a control round trip, never a sleep) until it
    holds; fail after ``wait`` seconds instead of spinning forever."""
    async with asyncio.timeout(wait):
        while not await check():
            pass


def senders(deliveries: list[frames.Deliver]) -> list[str]:
    return [d.from_ for d in deliveries]
