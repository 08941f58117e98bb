"""A live server with an environment moving robots in circles, for the browser tests."""

from __future__ import annotations

import asyncio
import math
from typing import Any

from tests.server.harness import Sim

ROBOTS = [f"r{i}" for i in range(8)]
FRAME_SECONDS = 0.05  # the simulated environment's pace: 20 ticks/s, as a simulator would


def positions_at(tick: int) -> dict[str, list[float]]:
    """Where each robot is at ``tick``: on a circle, turning slowly."""
    out = {}
    for i, name in enumerate(ROBOTS):
        angle = 2 * math.pi * i / len(ROBOTS) + 0.05 * tick
        out[name] = [round(50 + 40 * math.cos(angle), 3), round(50 + 40 * math.sin(angle), 3)]
    return out


class Scene:
    """Robots that talk, an environment that ticks; pause it to compare with the page."""

    def __init__(self, sim: Sim) -> None:
        self.sim = sim
        self.history: dict[int, dict[str, list[float]]] = {}
        self.running = asyncio.Event()
        self.running.set()
        self.paused = asyncio.Event()
        self.task: asyncio.Task[None] | None = None

    async def start(self) -> None:
        for name in ROBOTS:
            await self.sim.robot(name)
        await self.sim.robot("beacon", comm_type=1)  # broadcasts only, with no position
        panel = await self.sim.control()
        await panel.set_robot_delivery_prob("r0", "r1", 50)  # a lossy link to colour
        self.task = asyncio.create_task(self._run())

    async def _run(self) -> None:
        while True:
            if not self.running.is_set():
                self.paused.set()
                await self.running.wait()
                self.paused.clear()
            tick = self.sim.server.core.tick + 1
            for i, name in enumerate(ROBOTS):
                if tick % 4 == i % 4:  # a few p2p messages per tick
                    await self.sim.robots[name].send(ROBOTS[(i + 1) % len(ROBOTS)], tick)
            self.history[tick] = positions_at(tick)
            await self.sim.step(positions=self.history[tick])
            await asyncio.sleep(FRAME_SECONDS)  # the environment's frame pace, not a wait

    async def pause(self) -> int:
        """Stop ticking; the last tick pushed."""
        self.running.clear()
        await asyncio.wait_for(self.paused.wait(), 10)
        return self.sim.server.core.tick

    def resume(self) -> None:
        self.running.set()

    async def stop(self) -> None:
        if self.task is not None:
            self.task.cancel()
            await asyncio.gather(self.task, return_exceptions=True)

    def __repr__(self) -> str:
        return f"Scene(tick={self.sim.server.core.tick})"


def as_dict(value: Any) -> dict[str, Any]:
    assert isinstance(value, dict)
    return value
