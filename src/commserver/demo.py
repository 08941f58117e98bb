"""``commserver demo``: the whole model at work, tick by tick, over real TCP.

An in-process server on free ports; an environment moving six robots around a plane;
robots broadcasting, talking point-to-point and multicasting; a control panel that
changes delay, range, delivery probability, links and capabilities as it goes; one
robot that drops out and resumes.  Every tick prints what was sent, delivered and
dropped (and why); the run ends with the stats table.
"""

from __future__ import annotations

import asyncio
import dataclasses
import math
import textwrap
from collections import Counter
from collections.abc import Awaitable, Callable
from typing import Any

from commserver.client import ControlClient, EnvironmentClient, RobotClient
from commserver.config import ServerConfig
from commserver.protocol import robot as frames
from commserver.render import COUNTERS, REASONS, render
from commserver.server import CommServer

ROBOTS = {"alpha": 7, "bravo": 7, "charlie": 7, "delta": 3, "echo": 1, "foxtrot": 2}
GROUP = "scouts"
WAIT = 5.0
Step = Callable[[ControlClient], Awaitable[Any]]

# What the control panel does before a tick's messages are sent: (tick, label, call).
SCRIPT: list[tuple[int, str, Step]] = [
    (3, "set_delay(delay=2)", lambda p: p.set_delay(2)),
    (5, "set_delay(delay=0)", lambda p: p.set_delay(0)),
    (5, "set_robot_delay(alpha, bravo, 1)", lambda p: p.set_robot_delay("alpha", "bravo", 1)),
    (6, "set_range(range=12)", lambda p: p.set_range(12)),
    (
        7,
        "set_robot_range(alpha, 8): alpha's range is now 12 + 8",
        lambda p: p.set_robot_range("alpha", 8),
    ),
    (
        8,
        "set_range(-1); set_delivery_prob(60)",
        lambda p: _all(p.set_range(-1), p.set_delivery_prob(60)),
    ),
    (
        9,
        "set_robot_delivery_prob(alpha, charlie, 20): their copies face the average, 40",
        lambda p: p.set_robot_delivery_prob("alpha", "charlie", 20),
    ),
    (
        10,
        "set_delivery_prob(null); shutdown_send_link(delta)",
        lambda p: _all(p.set_delivery_prob(None), p.shutdown_send_link("delta")),
    ),
    (
        11,
        "shutdown_receive_link(echo); disable_p2p(bravo)",
        lambda p: _all(p.shutdown_receive_link("echo"), p.disable_p2p("bravo")),
    ),
    (12, "shutdown_all_links()", lambda p: p.shutdown_all_links()),
    (
        13,
        "startup_all_links(); links and p2p back for delta, echo, bravo",
        lambda p: _all(
            p.startup_all_links(),
            p.startup_send_link("delta"),
            p.startup_receive_link("echo"),
            p.enable_p2p("bravo"),
        ),
    ),
    (15, "disable_broadcast(charlie)", lambda p: p.disable_broadcast("charlie")),
    (16, "enable_broadcast(charlie)", lambda p: p.enable_broadcast("charlie")),
]


async def _all(*calls: Awaitable[Any]) -> None:
    for call in calls:
        await call


def positions(tick: int) -> dict[str, list[float]]:
    """Robots on a slowly turning circle of radius 10, alpha at the centre."""
    out = {"alpha": [0.0, 0.0]}
    for index, name in enumerate(list(ROBOTS)[1:]):
        angle = tick * 0.2 + index * 2 * math.pi / 5
        out[name] = [
            round(10 * math.cos(angle) * (1 + index * 0.3), 2),
            round(10 * math.sin(angle) * (1 + index * 0.3), 2),
        ]
    return out


class Demo:
    """Drives the clients and prints each tick as a section a researcher can follow."""

    def __init__(self, server: CommServer) -> None:
        self.server = server
        self.robots: dict[str, RobotClient] = {}
        self.panel = ControlClient(port=server.ports["control"])
        self.env = EnvironmentClient(port=server.ports["environment"])
        self.last_stats: dict[str, Any] = {}
        self.early: dict[str, list[frames.Deliver]] = {}  # arrivals stamped a later tick

    async def connect(self, name: str) -> str:
        """Connect (or reconnect) a robot; a line to print when it resumed."""
        waiting = 0
        if await self.panel.is_robot_exist(name):
            waiting = (await self.panel.get_robot(name))["queued"]
        robot = RobotClient(name, ROBOTS[name], port=self.server.ports["robot"], step_markers=True)
        await robot.connect()
        self.robots[name] = robot
        if not robot.welcome.resumed:
            return ""
        return f"{name} reconnects and resumes its record: {waiting} copies were waiting for it"

    async def run(self, ticks: int) -> None:
        await self.panel.connect()
        await self.env.connect()
        for name in ROBOTS:
            await self.connect(name)
        for name in ("alpha", "bravo", "charlie"):
            await self.robots[name].join(GROUP)
        print(INTRO)
        await self.env.tick(1, positions=positions(1))
        for robot in self.robots.values():
            await asyncio.wait_for(robot.until_tick(1), WAIT)
        self.last_stats = await self.panel.stats()
        for tick in range(1, ticks + 1):
            await self.tick(tick)
        print("\nfinal stats (every counter since the start)")
        print(render(await self.panel.stats()))
        print(COUNTERS)

    async def tick(self, tick: int) -> None:
        """One section: where the robots are, what changed, what each sent, what arrived."""
        print(f"\n== tick {tick} " + "=" * 60)
        print("  robots at: " + "  ".join(f"{n} {_xy(p)}" for n, p in positions(tick).items()))
        for line in await self.control(tick):
            print(f"  control: {line}")
        if tick == 12:
            await self.robots.pop("charlie").close()
            print("  charlie's connection drops (copies for it wait in its queue)")
        if tick == 14:
            print("  " + await self.connect("charlie"))
        sends = "; ".join(await self.send_all(tick))
        print(textwrap.fill(sends, 88, initial_indent="  sends: ", subsequent_indent="    "))
        await self.env.tick(tick + 1, positions=positions(tick + 1))
        arrived = await self.collect(tick)
        print(f"  arrived at tick {tick}:" + ("" if any(arrived.values()) else " nothing"))
        for name, got in arrived.items():
            if got:
                print(f"    {name:8s} <- " + ", ".join(_describe(d) for d in got))
        await self.print_counts(sum(len(got) for got in arrived.values()))

    async def control(self, tick: int) -> list[str]:
        """Run this tick's control changes; each with a note when a setting overrides it."""
        lines = []
        for when, label, call in SCRIPT:
            if when == tick:
                await call(self.panel)
                lines.append(label)
                lines += [f"  note: {note}" for note in await self.overrides(label)]
        return lines

    async def overrides(self, label: str) -> list[str]:
        """Robot or pair settings that keep a system change from applying everywhere."""
        pairs = await self.panel.request("list_pairs")
        notes = []
        if label.startswith(("set_delivery_prob", "set_range(-1); set_delivery_prob")):
            notes += [
                f"the pair {p['robot1']}-{p['robot2']} keeps its own probability "
                f"{p['delivery_prob']:g}, which still applies to the copies between them"
                for p in pairs
                if p["delivery_prob"] is not None
            ]
        if label.startswith("set_range"):
            system = (await self.panel.get_system())["range"]
            for name in ROBOTS:
                own = (await self.panel.get_robot(name))["range"]
                if own is not None:
                    reach = own if system is None else own + system
                    notes.append(
                        f"{name} keeps its own range {own:g}: a range is the sum of the set "
                        f"ones, so {name}'s broadcasts still reach only {reach:g}"
                    )
        return notes

    async def send_all(self, tick: int) -> list[str]:
        """Every connected robot sends what its capabilities allow; one line per robot."""
        names, lines = list(self.robots), []
        for name, robot in self.robots.items():
            caps, sent = ROBOTS[name], []
            if caps & 1:
                await robot.broadcast(f"{name} says hi at {tick}")
                sent.append("broadcast")
            if caps & 2:
                peer = names[(names.index(name) + 1) % len(names)]
                await robot.send(peer, f"{name} -> {peer}")
                sent.append(f"p2p->{peer}")
            if name == "alpha":
                await robot.multicast(GROUP, "scouts, regroup")
                sent.append(f"multicast->{GROUP}")
            lines.append(f"{name} {', '.join(sent)}")
        for robot in self.robots.values():
            await robot.ping()
        return lines

    async def collect(self, tick: int) -> dict[str, list[frames.Deliver]]:
        """Copies stamped ``tick`` for each robot: those that arrived when it began and
        those sent during it with delay 0 (they follow its marker); later ones wait."""
        arrived: dict[str, list[frames.Deliver]] = {}
        for name, robot in self.robots.items():
            got = self.early.pop(name, []) + await asyncio.wait_for(
                robot.until_tick(tick + 1), WAIT
            )
            arrived[name] = [d for d in got if d.received_tick <= tick]
            self.early[name] = [d for d in got if d.received_tick > tick]
        return arrived

    async def print_counts(self, delivered: int) -> None:
        stats = await self.panel.stats()
        dropped = _diff(stats["copies"]["dropped"], self.last_stats["copies"]["dropped"])
        rejected = _diff(stats["messages"]["rejected"], self.last_stats["messages"]["rejected"])
        self.last_stats = stats
        pending = stats["copies"]["pending"]
        print(f"  delivered: {delivered}; pending: {pending} (for a later tick or an absent robot)")
        for reason, count in sorted(rejected.items()):
            print(f"  rejected at the sender: {count} x {reason} ({REASONS.get(reason, '')})")
        for reason, count in sorted(dropped.items()):
            print(f"  copies dropped: {count} x {reason} ({REASONS.get(reason, '')})")

    async def close(self) -> None:
        for robot in self.robots.values():
            await robot.close()
        await self.env.close()
        await self.panel.close()


INTRO = f"""commserver demo: six robots on one emulated radio, tick by tick.
robots: {", ".join(f"{n} (comm_type {c})" for n, c in ROBOTS.items())}
  comm_type bits: 1 broadcast, 2 point-to-point, 4 multicast; group {GROUP!r}: alpha,
  bravo, charlie.  alpha sits at the centre; the others circle it.  Each tick every
  robot sends what its bits allow; a control panel changes the radio as it goes.
  Each section is headed by the tick its copies arrive at: a copy sent at tick t with
  delay d arrives at t + d (shown as 'sent->arrived' when d > 0)."""


def _xy(p: list[float]) -> str:
    return f"({p[0]:g}, {p[1]:g})"


def _describe(d: frames.Deliver) -> str:
    when = "" if d.received_tick == d.sent_tick else f" {d.sent_tick}->{d.received_tick}"
    return f"{d.from_}({d.kind}{when})"


def _diff(now: dict[str, int], before: dict[str, int]) -> Counter[str]:
    return Counter({k: v - before.get(k, 0) for k, v in now.items() if v - before.get(k, 0)})


async def run_demo(ticks: int = 16, seed: int = 2004) -> int:
    """Run the demo against a fresh in-process server; 0 on success."""
    config = dataclasses.replace(
        ServerConfig(),
        robot_port=0,
        environment_port=0,
        control_port=0,
        http_port=None,
        seed=seed,
        log_level="warning",
    )
    from commserver.logs import configure_logging

    configure_logging(config.log_format, config.log_level)
    async with CommServer(config) as server:
        demo = Demo(server)
        try:
            await demo.run(ticks)
        finally:
            await demo.close()
    from commserver.demo_radio import run_radio_demo  # the radio models' part

    return await run_radio_demo(seed=seed)
