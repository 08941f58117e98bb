#!/usr/bin/env python3
"""Draw the panel's screenshots from a real run: a swarm moving under a live server, in
Chromium.

A server on ephemeral ports (tracing to a temporary file), 60 robots flying a figure
of eight at 10 ticks/s, broadcasting and talking point to point and in two multicast
groups, a range limit and two lossy links; the web panel is opened in headless
Chromium (Debian's, through Playwright) with ranges and names on, and photographed:
``docs/panel.png`` as before, then each view at 1280x800 and 1920x1080 into
``docs/panel/``: ``map-loss`` (50 % loss: drop marks per reason), ``inspector`` (a link's
effective radio with scope sources), ``coverage`` (log-distance path loss, logistic
reception, the heat map) and ``playback`` (the run's trace, played back).

    .venv/bin/python scripts/panel_screenshot.py [--out docs/panel.png] [--views docs/panel]
"""

from __future__ import annotations

import argparse
import asyncio
import math
import random
import shutil
import tempfile
from contextlib import AsyncExitStack
from pathlib import Path
from typing import Any

from commserver.client import ControlClient, EnvironmentClient, RobotClient
from commserver.config import ServerConfig
from commserver.logs import configure_logging
from commserver.server import CommServer

ROBOTS = 60
TICK_SECONDS = 0.1
SIZES = ((1280, 800), (1920, 1080))


def where(i: int, tick: int) -> list[float]:
    """Robot i on a figure of eight, spread along it, drifting with the tick."""
    phase = 2 * math.pi * i / ROBOTS + 0.02 * tick
    return [round(100 + 80 * math.sin(phase), 3), round(60 + 45 * math.sin(2 * phase), 3)]


async def run(out: Path, views: Path, chromium: str) -> None:
    from playwright.async_api import async_playwright

    configure_logging("console", "warning")
    trace = Path(tempfile.mkdtemp()) / "run.trace"
    config = ServerConfig(
        robot_port=0, environment_port=0, control_port=0, http_port=0, seed=7, trace=str(trace)
    )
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

        url = f"http://127.0.0.1:{server.ports['http']}/"
        async with async_playwright() as p:
            browser = await p.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
            page = await browser.new_page(viewport={"width": 1400, "height": 1000})
            await page.goto(url)
            await page.check("#show-ranges")
            await page.check("#show-names")
            await drive(60)
            await page.wait_for_function("window.commserverPanel.ticksSeen > 40")
            await page.locator('[data-testid="recv-r07"]').uncheck()  # a receive link off
            await drive(8)
            await page.screenshot(path=str(out))  # the first screen: map, charts, table
            await page.close()
            print(f"wrote {out}")
            await panel.set_delivery_prob(50)
            await panel.request("set_path_loss", params={"kind": "log_distance", "exponent": 3.0})
            await panel.request(
                "set_reception", params={"kind": "logistic", "midpoint_dbm": -68, "width_db": 2}
            )
            await panel.request(
                "set_link_path_loss", sender="r10", receiver="r11", params={"exponent": 3.2}
            )
            for width, height in SIZES:
                shot = await browser.new_page(viewport={"width": width, "height": height})
                await shot.goto(url)
                await shot.wait_for_function("window.commserverPanel.connected")
                await views_of(shot, drive, views, f"{width}x{height}")
                await shot.close()
            await panel.set_delivery_prob(None)
            await browser.close()
    await playback_views(trace, views, chromium)


async def save(page: Any, views: Path, name: str, size: str) -> None:
    path = views / f"{name}-{size}.png"
    await page.screenshot(path=str(path))
    print(f"wrote {path}")


async def views_of(page: Any, drive: Any, views: Path, size: str) -> None:
    """The live views: loss on the map, the inspector, the coverage overlay."""
    await drive(12)  # 50 % loss: lost marks on the links
    await save(page, views, "map-loss", size)
    x, y = await page.evaluate("window.commserverPanel.drawn().r10")
    box = await page.locator("#map").bounding_box()
    await page.mouse.click(box["x"] + x, box["y"] + y)
    await page.click('#inspector a[data-link="r10>r11"]')
    await page.wait_for_selector("#link-radio")
    await drive(6)
    await page.locator("#inspector").scroll_into_view_if_needed()
    await save(page, views, "inspector", size)
    await page.evaluate("window.scrollTo(0, 0)")
    await page.uncheck("#show-ranges")
    await page.check("#show-coverage")
    await page.wait_for_function("window.commserverPanel.coverage !== null")
    await drive(4)
    await save(page, views, "coverage", size)


async def playback_views(trace: Path, views: Path, chromium: str) -> None:
    """The run's own trace, played back in the same panel, sought to its middle."""
    from aiohttp import web
    from playwright.async_api import async_playwright

    from commserver.server.playback import make_app

    runner = web.AppRunner(make_app(trace), access_log=None)
    await runner.setup()
    site = web.TCPSite(runner, "127.0.0.1", 0)
    await site.start()
    try:
        async with async_playwright() as p:
            browser = await p.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
            for width, height in SIZES:
                page = await browser.new_page(viewport={"width": width, "height": height})
                await page.goto(f"http://127.0.0.1:{runner.addresses[0][1]}/")
                await page.wait_for_function("window.commserverPanel.playback !== null")
                await page.check("#show-names")
                middle = await page.evaluate("window.commserverPanel.playback.ticks") // 2
                await page.locator("#seek").fill(str(middle))
                await save(page, views, "playback", f"{width}x{height}")
                await page.close()
            await browser.close()
    finally:
        await runner.cleanup()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/panel.png"))
    parser.add_argument("--views", type=Path, default=Path("docs/panel"))
    parser.add_argument("--chromium", default=shutil.which("chromium") or "/usr/bin/chromium")
    args = parser.parse_args()
    args.views.mkdir(parents=True, exist_ok=True)
    asyncio.run(run(args.out, args.views, args.chromium))


if __name__ == "__main__":
    main()
