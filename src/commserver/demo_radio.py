"""The radio part of ``commserver demo``: path loss with shadowing, a burst, jitter.

A base station broadcasts to three robots at 100, 400 and 640 m; log-distance path loss
with 6 dB shadowing (one draw per link per 3 ticks) makes the far one come and go;
jitter of +-2 ticks on a 2-tick delay spreads arrival times (FIFO keeps each link in
order); from tick 4 to 8 a Gilbert-Elliott burst hits base -> near.  Every delivery
shows its radio metadata; every tick, the drops per link and reason.
"""

from __future__ import annotations

import asyncio
import dataclasses
from typing import Any

from commserver.client import ControlClient, EnvironmentClient, RobotClient
from commserver.config import ServerConfig
from commserver.protocol import robot as frames
from commserver.server import CommServer

WAIT = 5.0
PLACES = {"base": [0.0, 0.0], "near": [100.0, 0.0], "mid": [400.0, 0.0], "far": [640.0, 0.0]}
BURST = {"p": 1.0, "r": 0.3}  # into the bad state at once; bad runs of ~3 copies
# (tick, what the panel says, op, args): before that tick's messages are sent
SCRIPT: list[tuple[int, str, str, dict[str, Any]]] = [
    (
        4,
        "burst on base->near",
        "set_link_burst_loss",
        {"sender": "base", "receiver": "near", "params": BURST},
    ),
    (
        8,
        "burst off",
        "set_link_burst_loss",
        {"sender": "base", "receiver": "near", "params": dict.fromkeys(BURST)},
    ),
]


async def _setup(panel: ControlClient) -> None:
    await panel.request(
        "set_path_loss",
        params={"kind": "log_distance", "shadowing_sigma_db": 6.0, "coherence_ticks": 3},
    )
    await panel.request("set_jitter", params={"amount": 2.0})
    await panel.request("set_delay", delay=2)
    await panel.request("set_link_stats", enabled=True)


def _describe(d: frames.Deliver) -> str:
    radio = d.radio or {}
    delay = radio.get("delay", {})
    return (
        f"{d.content}: {radio.get('rx_power_dbm', 0):.1f} dBm, "
        f"delay {delay.get('base')}{delay.get('jitter', 0):+d}"
    )


class RadioDemo:
    """Clients for the base, three robots, the environment and a panel."""

    def __init__(self, server: CommServer) -> None:
        port = server.ports
        self.robots = {
            n: RobotClient(n, 7, port=port["robot"], step_markers=True, radio_metadata=True)
            for n in PLACES
        }
        self.panel = ControlClient(port=port["control"])
        self.env = EnvironmentClient(port=port["environment"])
        self.drops: dict[tuple[str, str], dict[str, int]] = {}

    async def run(self, ticks: int) -> None:
        await self.panel.connect()
        await self.env.connect()
        for robot in self.robots.values():
            await robot.connect()
        await _setup(self.panel)
        await self.env.update(positions=PLACES)
        print(
            "\nradio v2: log-distance path loss (tx 20 dBm, exponent 2.5, threshold -90 dBm)"
            " + 6 dB shadowing, jitter +-2 on a 2-tick delay"
        )
        print("  base at 0 m; near at 100 m, mid at 400 m, far at 640 m (mean rx -90.1 dBm)")
        for tick in range(1, ticks + 1):
            await self.tick(tick)

    async def tick(self, tick: int) -> None:
        print(f"radio tick {tick:2d} " + "-" * 56)
        for when, label, op, args in SCRIPT:
            if when == tick:
                await self.panel.request(op, **args)
                print(f"  control: {label}")
        for label in "ab":  # two messages per tick, sent at tick - 1
            await self.robots["base"].broadcast(f"{tick - 1}{label}")
        await self.robots["base"].ping()
        await self.env.tick(tick)
        for name, robot in self.robots.items():
            got = await asyncio.wait_for(robot.until_tick(tick), WAIT)
            if got:
                print(f"  {name:5s} <- " + "; ".join(_describe(d) for d in got))
        await self.print_drops()

    async def print_drops(self) -> None:
        rows = (await self.panel.request("link_stats", query={"robot": "base"}))["links"]
        for row in rows:
            key = (row["sender"], row["receiver"])
            new = {r: n - self.drops.get(key, {}).get(r, 0) for r, n in row["dropped"].items()}
            new = {r: n for r, n in new.items() if n}
            self.drops[key] = row["dropped"]
            if new:
                said = ", ".join(f"{r}={n}" for r, n in sorted(new.items()))
                print(f"  dropped on {key[0]}->{key[1]}: {said}")

    async def close(self) -> None:
        for robot in self.robots.values():
            await robot.close()
        await self.env.close()
        await self.panel.close()


async def run_radio_demo(ticks: int = 10, seed: int = 2004) -> int:
    """Run the radio demo against a fresh in-process server; 0 on success."""
    config = dataclasses.replace(
        ServerConfig(),
        robot_port=0,
        environment_port=0,
        control_port=0,
        http_port=None,  # a demo needs no panel, and must not hold the fixed port 7180
        seed=seed,
        log_level="warning",
    )
    async with CommServer(config) as server:
        demo = RadioDemo(server)
        try:
            await demo.run(ticks)
        finally:
            await demo.close()
    return 0
