"""The soak's load: a fleet that comes and goes, an environment, a panel, a probe pair."""

from __future__ import annotations

import asyncio
import contextlib
import json
import random
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from commserver.client import ControlClient, EnvironmentClient, RobotClient
from commserver.exceptions import ServerReplyError
from commserver.protocol import robot as frames
from commserver.tools.fuzz.health import identities_hold
from commserver.tools.process import ServerProcess
from commserver.tools.soak.report import Sample, Tally, percentiles

PROBES = ("probe-a", "probe-b")
GROUPS = ("north", "south", "relay")


@dataclass(frozen=True)
class Load:
    """How heavy the load is (the defaults: what ``scripts/soak`` runs)."""

    robots: int = 30  # robots connected at a time, about
    send_hz: float = 4.0  # messages per second per robot
    tick_hz: float = 10.0
    control_hz: float = 2.0
    lifetime_s: float = 20.0  # mean life of a robot's connection
    probe_hz: float = 50.0


class Soak:
    """The load's tasks and the sampler, against one server process."""

    def __init__(
        self,
        server: ServerProcess,
        load: Load,
        seed: int = 0,
        *,
        verbose: bool = False,
        trace: bool = False,
    ) -> None:
        self.server = server
        self.verbose = verbose
        self.load = load
        self.rng = random.Random(seed)
        self.tally = Tally()
        self.live: dict[str, RobotClient] = {}
        self.names = [f"r{i}" for i in range(load.robots * 2)]
        self.samples: list[Sample] = []
        self.probes_received = 0
        self.trace = trace  # tracemalloc snapshots (the server runs under memtrace)
        self.snapshots: list[Path] = []

    def port(self, endpoint: str) -> int:
        return self.server.ports[endpoint]

    async def run(self, minutes: float, interval: float) -> list[Sample]:
        """Load the server for ``minutes``, sampling every ``interval`` seconds."""
        async with (
            ControlClient(port=self.port("control")) as panel,
            EnvironmentClient(port=self.port("environment")) as env,
            RobotClient(PROBES[0], 7, port=self.port("robot")) as a,
            RobotClient(PROBES[1], 7, port=self.port("robot")) as b,
        ):
            start = time.monotonic()
            loops = [
                self.fleet(),
                self.environment(env),
                self.control(panel),
                self.probe_send(a),
                self.probe_receive(b),
            ]
            tasks = [asyncio.create_task(loop) for loop in loops]
            try:
                while (elapsed := time.monotonic() - start) < minutes * 60:
                    await asyncio.sleep(min(interval, minutes * 60 - elapsed))
                    self.samples.append(await self.sample(panel, start))
                    if self.trace and len(self.samples) == 1:  # warmed up: the baseline
                        self.snapshots.append(await asyncio.to_thread(self.server.snapshot))
                    if self.verbose:  # one line a minute, as it happens
                        print(json.dumps(asdict(self.samples[-1])), flush=True)
                if self.trace:  # under load still, then after a full collection
                    for collect in (False, True):
                        path = await asyncio.to_thread(self.server.snapshot, collect)
                        self.snapshots.append(path)
            finally:
                for task in tasks:
                    task.cancel()
                await asyncio.gather(*tasks, return_exceptions=True)
                await asyncio.gather(*(r.close() for r in list(self.live.values())))
        return self.samples

    # --- the load ----------------------------------------------------------------
    async def fleet(self) -> None:
        """Keep about ``robots`` robots alive, each living a random while."""
        lives: set[asyncio.Task[None]] = set()
        while True:
            free = [n for n in self.names if n not in self.live]
            if len(lives) < self.load.robots and free:
                task = asyncio.create_task(self.life(self.rng.choice(free)))
                lives.add(task)
                task.add_done_callback(lives.discard)
            await asyncio.sleep(0.05)  # paced arrivals: about 20 connections a second at most

    async def life(self, name: str) -> None:
        """One connection of one robot: send at its rate, then leave."""
        rng, load = self.rng, self.load
        robot = RobotClient(name, 7, port=self.port("robot"))
        try:
            await robot.connect()
        except (ServerReplyError, OSError):
            return  # its previous connection is still being closed: next time
        self.live[name] = robot
        self.tally.connects += 1
        drain = asyncio.create_task(_drain(robot))
        try:
            deadline = time.monotonic() + rng.expovariate(1 / load.lifetime_s)
            while time.monotonic() < deadline and not drain.done():
                await self.act(robot, rng)
                await asyncio.sleep(rng.expovariate(load.send_hz))
            how = "bye" if rng.random() < 0.5 else "abrupt"
            await (robot.bye() if how == "bye" else robot.close())
            self.tally.leaves[how if not drain.done() else "kicked"] += 1
        except (ServerReplyError, ConnectionError):
            self.tally.leaves["kicked"] += 1
        finally:
            self.live.pop(name, None)
            drain.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await drain
            await robot.close()

    async def act(self, robot: RobotClient, rng: random.Random) -> None:
        roll = rng.random()
        content = {"t": time.time(), "n": rng.randrange(1000), "pad": "x" * rng.randrange(200)}
        if roll < 0.55:
            await robot.broadcast(content)
        elif roll < 0.8 and self.live:
            await robot.send(rng.choice(list(self.live)), content)
        elif roll < 0.92:
            await robot.multicast(rng.choice(GROUPS), content)
        elif roll < 0.96:
            await robot.join(rng.choice(GROUPS))
        else:
            await robot.leave(rng.choice(GROUPS))

    async def environment(self, env: EnvironmentClient) -> None:
        """Tick at ``tick_hz``, moving every robot a little (the probes stay put)."""
        where: dict[str, tuple[float, float]] = {}
        tick = env.welcome.tick
        while True:
            for name in list(self.live):
                x, y = where.get(name, (self.rng.uniform(-100, 100), self.rng.uniform(-100, 100)))
                where[name] = (x + self.rng.uniform(-2, 2), y + self.rng.uniform(-2, 2))
            positions = {n: where[n] for n in self.live if n in where}
            positions |= dict.fromkeys(PROBES, (0.0, 0.0))
            tick += 1
            await env.tick(tick, positions=positions)
            await asyncio.sleep(1 / self.load.tick_hz)

    async def control(self, panel: ControlClient) -> None:
        """Change parameters of fleet robots (never the probes) at ``control_hz``."""
        rng = self.rng
        while True:
            await asyncio.sleep(rng.expovariate(self.load.control_hz))
            names = list(self.live) or ["r0"]
            a, b = rng.choice(names), rng.choice(self.names)
            choices: list[tuple[str, dict[str, Any]]] = [
                ("set_range", {"range": rng.choice((None, 60.0, 150.0))}),
                ("set_robot_range", {"name": a, "range": rng.choice((None, 20.0))}),
                ("set_robot_delay", {"robot1": a, "robot2": b, "delay": rng.randrange(3)}),
                ("set_robot_delivery_prob", {"robot1": a, "robot2": b, "prob": 80.0}),
                ("shutdown_receive_link", {"name": a}),
                ("startup_receive_link", {"name": a}),
                ("add_to_group", {"group": rng.choice(GROUPS), "name": a}),
                ("remove_robot", {"name": a}),
                ("stats", {}),
            ]
            op, args = rng.choice(choices)
            try:
                await panel.request(op, **args)
                self.tally.control[op] += 1
            except ServerReplyError as exc:  # a robot that just left: refused, counted
                self.tally.control[f"refused.{exc.code}"] += 1

    async def probe_send(self, robot: RobotClient) -> None:
        while True:
            await robot.send(PROBES[1], time.perf_counter())
            self.tally.probes_sent += 1
            await asyncio.sleep(1 / self.load.probe_hz)

    async def probe_receive(self, robot: RobotClient) -> None:
        async for event in robot:
            if isinstance(event, frames.Deliver) and event.from_ == PROBES[0]:
                latency = (time.perf_counter() - float(event.content)) * 1000
                self.tally.latencies.append(latency)
                self.tally.all_latencies.append(latency)
                self.probes_received += 1

    # --- the sampler -------------------------------------------------------------
    async def sample(self, panel: ControlClient, start: float) -> Sample:
        stats = await panel.request("stats")
        server = stats["server"]
        window, self.tally.latencies = self.tally.latencies, []
        self.server.log.scan()
        return Sample(
            minute=round((time.monotonic() - start) / 60, 2),
            rss_mb=round(self.server.rss_mb(), 1),
            fds=self.server.fds(),
            tasks=int(server.get("tasks", -1)),
            connections=sum(server["open_connections"].values()),
            latency_ms=percentiles(window),
            identities=identities_hold(stats),
            accepted=stats["messages"]["accepted"],
            delivered=stats["copies"]["delivered"],
            connects=self.tally.connects,
            control_ops=sum(self.tally.control.values()),
            internal_errors=server["counters"].get("errors.internal_error", 0),
            tracebacks=self.server.log.tracebacks,
            robots=stats["robots"],
            pending=stats["copies"]["pending"],
        )


async def _drain(robot: RobotClient) -> None:
    with contextlib.suppress(ServerReplyError):  # removed or kicked: the life ends
        async for _event in robot:
            pass
