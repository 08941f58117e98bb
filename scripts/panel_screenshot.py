#!/usr/bin/env python3
"""Draw docs/panel.png from a real run: a swarm moving under a live server, in Chromium.

A server on ephemeral ports, 60 robots flying a figure of eight at 10 ticks/s,
broadcasting and talking point to point and in two multicast groups, a range limit
and two lossy links; the web panel is opened in headless Chromium (Debian's, through
Playwright) with ranges and names on, and photographed.

    .venv/bin/python scripts/panel_screenshot.py [--out docs/panel.png] [--chromium PATH]
"""

from __future__ import annotations

import argparse
import asyncio
import math
import random
import shutil
from contextlib import AsyncExitStack
from pathlib import Path

from commserver.client import ControlClient, EnvironmentClient, RobotClient
from commserver.config import ServerConfig
from commserver.logs import configure_logging
from commserver.server import CommServer

ROBOTS = 60
TICK_SECONDS = 0.1


def where(i: int, tick: int) -> list[float]:
    """Robot i on a figure of eight, spread along it, drifting with the tick."""
    phase = 2 * math.pi * i / ROBOTS + 0.02 * tick
    return [round(100 + 80 * math.sin(phase), 3), round(60 + 45 * math.sin(2 * phase), 3)]


async def run(out: Path, chromium: str) -> None:
    from playwright.async_api import async_playwright

    configure_logging("console", "warning")
    config = ServerConfig(robot_port=0, environment_port=0, control_port=0, http_port=0, seed=7)
    async with AsyncExitStack() as stack:
        server = await stack.enter_async_context(CommServer(config))
        port = server.ports["robot"]
        robots = [
            await stack.enter_async_context(RobotClient(f"r{i:02d}", 7, port=port))
            for i in range(ROBOTS)
        ]
        panel = await stack.enter_async_context(ControlClient(port=server.ports["control"]))
        env = await stack.enter_async_context(EnvironmentClient(port=server.ports["environment"]))
        await panel.set_range(30)
        await panel.set_robot_delivery_prob("r03", "r04", 30)
        await panel.set_robot_delivery_prob("r20", "r21", 10)
        for i, robot in enumerate(robots):
            await robot.join("north" if i % 2 else "south")
        rng = random.Random(7)

        async def drive(ticks: int) -> None:
            for _ in range(ticks):
                tick = server.core.tick + 1
                for i, robot in enumerate(robots):
                    roll = rng.random()
                    if roll < 0.05:
                        await robot.broadcast(tick)
                    elif roll < 0.25:
                        await robot.send(f"r{(i + 1) % ROBOTS:02d}", tick)
                    elif roll < 0.27:
                        await robot.multicast("north" if i % 2 else "south", tick)
                await env.tick(tick, positions={f"r{i:02d}": where(i, tick) for i in range(ROBOTS)})
                await asyncio.sleep(TICK_SECONDS)  # the simulated environment's pace

        async with async_playwright() as p:
            browser = await p.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
            page = await browser.new_page(viewport={"width": 1400, "height": 1000})
            await page.goto(f"http://127.0.0.1:{server.ports['http']}/")
            await page.check("#show-ranges")
            await page.check("#show-names")
            await drive(60)
            await page.wait_for_function("window.commserverPanel.ticksSeen > 40")
            await page.locator('[data-testid="recv-r07"]').uncheck()  # a receive link off
            await drive(8)
            await page.screenshot(path=str(out))  # the first screen: map, charts, table
            await browser.close()
    print(f"wrote {out}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/panel.png"))
    parser.add_argument("--chromium", default=shutil.which("chromium") or "/usr/bin/chromium")
    args = parser.parse_args()
    asyncio.run(run(args.out, args.chromium))


if __name__ == "__main__":
    main()
