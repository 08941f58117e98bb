"""Chaos: 20 robots connecting, sending, dropping abruptly and resuming in random order
while a control panel toggles links.  Afterwards the accounting identities hold
exactly, no task or socket leaked, and every resumed robot got its pending copies."""

from __future__ import annotations

import asyncio
import os
import random

import pytest

from commserver.client import RobotClient
from tests.reliability.test_slow_consumer import disconnected
from tests.server.harness import WAIT, Sim, running, until

ROBOTS = [f"c{i:02d}" for i in range(20)]
ROUNDS = 1500


def open_fds() -> int:
    return len(os.listdir("/proc/self/fd"))


class Chaos:
    def __init__(self, sim: Sim, seed: int) -> None:
        self.sim = sim
        self.rng = random.Random(seed)
        self.live: dict[str, RobotClient] = {}
        self.resumes = 0
        self.resumed_with_due = 0
        self.comm_types: dict[str, int] = {}
        self.resumed_short: list[tuple[str, int, int]] = []

    async def connect(self, name: str) -> None:
        core = self.sim.server.core
        due = core.count_due(name) if core.is_robot_exist(name) else 0
        comm_type = self.comm_types.setdefault(name, self.rng.choice([3, 7]))
        client = RobotClient(name, comm_type, port=self.sim.server.ports["robot"])
        await client.connect()
        await client.ping()  # the pong comes after the resume's deliveries
        if client.welcome.resumed:
            self.resumes += 1
            self.resumed_with_due += bool(due)
            if client.waiting() != due:
                self.resumed_short.append((name, due, client.waiting()))
        self.live[name] = client

    async def drop(self, name: str, abrupt: bool) -> None:
        client = self.live.pop(name)
        if abrupt:
            client.abort()  # a reset, no goodbye
        else:
            await client.send_frame({"type": "bye"})
        await client.close()
        panel = self.sim.panel
        assert panel is not None
        await until(lambda: disconnected(panel, name))  # until the server saw it go

    async def step(self) -> None:
        rng, panel = self.rng, self.sim.panel
        assert panel is not None
        action = rng.random()
        offline = [n for n in ROBOTS if n not in self.live]
        if offline and (action < 0.15 or not self.live):
            await self.connect(rng.choice(offline))
        elif action < 0.25:
            await self.drop(rng.choice(list(self.live)), abrupt=rng.random() < 0.7)
        elif action < 0.8:
            name = rng.choice(list(self.live))
            to = rng.choice(["broadcast", *ROBOTS])
            await self.live[name].send(to, rng.random())
            await self.live[name].ping()
        elif action < 0.95:
            op = rng.choice(
                [
                    "shutdown_send_link",
                    "startup_send_link",
                    "shutdown_receive_link",
                    "startup_receive_link",
                ]
            )
            name = rng.choice(ROBOTS)
            if await panel.is_robot_exist(name):
                await panel.request(op, name=name)
            await panel.set_delay(rng.choice([0, 0, 1, 2]))
        else:
            env = self.sim.env = self.sim.env or await self.sim.environment()
            await asyncio.wait_for(env.tick(self.sim.server.core.tick + 1), WAIT)


@pytest.mark.parametrize("seed", [2004, 11])
async def test_chaos_keeps_accounting_exact_and_leaks_nothing(seed: int) -> None:
    tasks_before = len(asyncio.all_tasks())
    fds_before = open_fds()
    async with running() as sim:
        sim.panel = await sim.control()
        chaos = Chaos(sim, seed)
        for _ in range(ROUNDS):
            await asyncio.wait_for(chaos.step(), WAIT)
        for name in list(chaos.live):
            await chaos.drop(name, abrupt=True)
        stats = await sim.panel.stats()
        pending = sum(len(r.queue) for r in sim.server.core.records())
        open_connections = sim.server.server_stats()["open_connections"]
        assert isinstance(open_connections, dict)
        open_robots = open_connections.get("robot", 0)
    m, c = stats["messages"], stats["copies"]
    assert m["accepted"] == m["fanned_out"] + sum(m["rejected"].values())
    assert c["created"] == c["delivered"] + c["pending"] + sum(c["dropped"].values())
    assert (c["pending"], chaos.resumed_short, open_robots) == (pending, [], 0)
    assert (chaos.resumes > 5, chaos.resumed_with_due > 2) == (True, True)  # it did resume
    assert len(asyncio.all_tasks()) == tasks_before
    assert open_fds() == fds_before
