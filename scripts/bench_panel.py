#!/usr/bin/env python3
"""What watching costs: the server with one web panel open, and with metrics scraped.

Each scenario runs a fresh server process with the same swarm: N robots on a plane
(about 8 neighbours in range each), a rotating tenth of them broadcasting each tick,
the environment moving all of them every tick. Two phases per scenario:

- paced: 10 ticks/s for a number of ticks; the server's CPU per tick (from /proc);
- flat out: ticks as fast as the acks come back; deliveries per second.

Scenarios, side by side in one run (the machine's load hits all of them alike):
``off`` (no panel, metrics off); ``panel`` (one WebSocket subscriber exactly as the
page subscribes, links and positions, reading everything, plus the page's
/api/robots and /api/system polls every 2 s); with ``--browser``, ``panel in
chromium`` (the real page in headless Chromium, which then shares this machine's
cores); ``metrics`` (metrics on, scraped every second); ``metrics+summary`` (metrics
scraped every second and one control-endpoint subscriber at summary level: issue
12's overhead target). The scenarios run interleaved, ``--rounds`` times (two by
default): how far the rounds of one scenario differ is the noise of this machine now.

    .venv/bin/python scripts/bench_panel.py --browser   # 1,000 robots, 60 ticks per phase, 2 rounds
    .venv/bin/python scripts/bench_panel.py --quick     # 40 robots, 10 ticks, 1 round (the suite)
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import math
import random
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field

import aiohttp

from commserver.bench.peers import Peer, barrier, control, push_tick, send_frame
from commserver.bench.targets import Target, free_port, serve_command, wait_listening
from commserver.protocol.codec import pack
from commserver.protocol.framing import encode_frame

RANGE = 15.0
NEIGHBOURS = 8
TICK_SECONDS = 0.1  # 10 ticks/s
SCENARIOS = ("off", "panel", "metrics", "metrics+summary")
SENDING = 10  # one robot in this many broadcasts each tick (a rotating tenth)


@dataclass
class Result:
    """One scenario's figures."""

    scenario: str
    cpu_ms_per_tick: float = 0.0
    paced_ticks_per_s: float = 0.0
    deliveries_per_s: float = 0.0
    watcher: dict[str, int] = field(default_factory=dict)


def launch(scenario: str) -> tuple[Target, int, int | None]:
    """A commserver process for the scenario; its target, HTTP port and metrics port."""
    robot, env, ctl, http = (free_port() for _ in range(4))
    metrics = free_port() if scenario.startswith("metrics") else None
    flags = ("--http-port", str(http), "--metrics-port", "" if metrics is None else str(metrics))
    cmd = serve_command(robot, env, ctl, *flags)
    process = subprocess.Popen(cmd, stdout=subprocess.DEVNULL)
    return Target(scenario, process, robot, env, ctl), http, metrics


class Swarm:
    """The robots, where they are, and one tick of traffic."""

    def __init__(self, robots: list[Peer], seed: int = 1) -> None:
        self.robots = robots
        rng = random.Random(seed)
        side = math.sqrt(len(robots) * math.pi * RANGE**2 / NEIGHBOURS)
        self.side = side
        self.home = {r.name: (rng.uniform(0, side), rng.uniform(0, side)) for r in robots}
        self.frame = send_frame("broadcast", b"x" * 32)
        self.tick = 0

    def positions(self) -> dict[str, list[float]]:
        """Everyone drifts on a small circle around home."""
        a = 0.1 * self.tick
        return {n: [x + 2 * math.cos(a), y + 2 * math.sin(a)] for n, (x, y) in self.home.items()}

    async def step(self, target: Target) -> None:
        """A tenth of the robots broadcast; handled; then the tick with every position."""
        senders = self.robots[self.tick % SENDING :: SENDING]
        for robot in senders:
            robot.send(self.frame)
        await barrier(senders)
        self.tick += 1
        await push_tick(target, self.positions())


async def connect_all(port: int, names: list[str]) -> list[Peer]:
    """Many robots, a hundred handshakes at a time."""
    robots: list[Peer] = []
    for start in range(0, len(names), 100):
        batch = names[start : start + 100]
        robots += await asyncio.gather(*(Peer(name).connect(port) for name in batch))
    return robots


async def panel_like(http: int, counts: dict[str, int], stop: asyncio.Event) -> None:
    """What the web page does: one WebSocket (links, positions) and 2 s polls."""
    base = f"http://127.0.0.1:{http}"
    async with aiohttp.ClientSession() as session, session.ws_connect(base + "/api/events") as ws:
        await ws.send_str(json.dumps({"type": "subscribe", "links": True, "format": "msgpack"}))

        async def poll() -> None:
            while not stop.is_set():
                for path in ("/api/robots", "/api/system"):
                    async with session.get(base + path) as response:
                        await response.read()
                counts["polls"] = counts.get("polls", 0) + 1
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(stop.wait(), 2.0)

        poller = asyncio.create_task(poll())
        try:
            async for message in ws:
                if message.type is aiohttp.WSMsgType.BINARY and b"\xa4kind\xa4tick" in message.data:
                    counts["tick_events"] = counts.get("tick_events", 0) + 1
                if stop.is_set():
                    break
        finally:
            poller.cancel()
            await asyncio.gather(poller, return_exceptions=True)


async def real_panel(http: int, counts: dict[str, int], stop: asyncio.Event, chromium: str) -> None:
    """The web page itself in headless Chromium; how smoothly it drew meanwhile."""
    from playwright.async_api import async_playwright

    async with async_playwright() as p:
        browser = await p.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        page = await browser.new_page(viewport={"width": 1400, "height": 1000})
        await page.goto(f"http://127.0.0.1:{http}/")
        await page.wait_for_function("window.commserverPanel.connected", timeout=60_000)
        await page.evaluate(
            "window.frames_ = []; (function f(t) { window.frames_.push(t);"
            " requestAnimationFrame(f); })(performance.now())"
        )
        await stop.wait()
        seen = await page.evaluate(
            "(() => { const f = window.frames_, gaps = f.slice(1).map((t, i) => t - f[i]);"
            " return {frames: f.length, ms: f[f.length - 1] - f[0],"
            " worst: Math.max(...gaps), ticks: window.commserverPanel.ticksSeen}; })()"
        )
        await browser.close()
    counts["tick_events"] = seen["ticks"]
    counts["page_fps"] = round(seen["frames"] * 1000 / seen["ms"])
    counts["page_worst_frame_ms"] = round(seen["worst"])


async def scraper(port: int, counts: dict[str, int], stop: asyncio.Event) -> None:
    """Prometheus, once a second."""
    async with aiohttp.ClientSession() as session:
        while True:  # at least one scrape, however short the run (or slow our start)
            async with session.get(f"http://127.0.0.1:{port}/metrics") as response:
                await response.read()
            counts["scrapes"] = counts.get("scrapes", 0) + 1
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(stop.wait(), 1.0)
            if stop.is_set():
                return


async def summary_subscriber(port: int, counts: dict[str, int], stop: asyncio.Event) -> None:
    """A control-endpoint subscriber at summary level (no positions, links or detail)."""
    reader, writer = await asyncio.open_connection("127.0.0.1", port)
    request = {"type": "request", "id": 1, "op": "subscribe", "args": {"positions": False}}
    writer.write(encode_frame(pack({"type": "hello"})) + encode_frame(pack(request)))
    while not stop.is_set():
        chunk = await reader.read(1 << 16)
        if not chunk:
            break
        counts["tick_events"] = counts.get("tick_events", 0) + chunk.count(b"\xa4kind\xa4tick")
    writer.close()


async def watch(
    scenario: str, http: int, metrics: int | None, control_port: int, chromium: str | None
) -> dict[str, int]:
    """The watcher process's work: watch until stdin closes, then say what it saw."""
    counts: dict[str, int] = {}
    stop = asyncio.Event()
    tasks = []
    if scenario == "panel in chromium" and chromium is not None:
        tasks.append(asyncio.create_task(real_panel(http, counts, stop, chromium)))
    elif scenario == "panel":
        tasks.append(asyncio.create_task(panel_like(http, counts, stop)))
    scraping = None
    if metrics is not None:
        scraping = asyncio.create_task(scraper(metrics, counts, stop))
        tasks.append(scraping)
    if scenario == "metrics+summary":
        tasks.append(asyncio.create_task(summary_subscriber(control_port, counts, stop)))
    await asyncio.get_running_loop().run_in_executor(None, sys.stdin.read)  # until closed
    stop.set()
    if scenario == "panel in chromium":
        await asyncio.wait_for(asyncio.gather(*tasks), 60)  # it reports as it closes
    if scraping is not None:
        await asyncio.wait_for(scraping, 60)  # its scrape under way ends, then it stops
    for task in tasks:
        task.cancel()
    await asyncio.gather(*tasks, return_exceptions=True)
    return counts


async def start_watchers(
    scenario: str, target: Target, http: int, metrics: int | None, chromium: str | None
) -> asyncio.subprocess.Process:
    """The watchers in a process of their own, so they take no CPU from the load."""
    assert target.control_port is not None
    args = [__file__, "--watcher", scenario, "--http", str(http)]
    args += ["--control", str(target.control_port)]
    args += ["--metrics", str(metrics)] if metrics is not None else []
    args += ["--browser", chromium] if chromium is not None else []
    return await asyncio.create_subprocess_exec(
        sys.executable, *args, stdin=subprocess.PIPE, stdout=subprocess.PIPE
    )


async def stop_watchers(process: asyncio.subprocess.Process) -> dict[str, int]:
    assert process.stdin is not None
    process.stdin.close()
    out, _ = await asyncio.wait_for(process.communicate(), 120)
    counts: dict[str, int] = json.loads(out.decode().strip().splitlines()[-1])
    return counts


async def measure(scenario: str, robots: int, ticks: int, chromium: str | None) -> Result:
    target, http, metrics = launch(scenario)
    result = Result(scenario)
    try:
        await wait_listening(http)
        await control(target, "set_range", range=RANGE)
        swarm = Swarm(await connect_all(target.robot_port, [f"b{i}" for i in range(robots)]))
        await swarm.step(target)
        watcher = await start_watchers(scenario, target, http, metrics, chromium)
        while await _subscribers(target) < _expected(scenario):
            await swarm.step(target)  # until the watchers are in (a browser takes seconds)
        for _ in range(3):  # warm up
            await swarm.step(target)
        cpu, start = target.cpu_seconds(), time.perf_counter()
        for i in range(ticks):
            await swarm.step(target)
            delay = start + (i + 1) * TICK_SECONDS - time.perf_counter()
            if delay > 0:
                await asyncio.sleep(delay)  # the 10 ticks/s pace of a simulator
        wall = time.perf_counter() - start
        result.cpu_ms_per_tick = (target.cpu_seconds() - cpu) * 1000 / ticks
        result.paced_ticks_per_s = ticks / wall
        delivered = (await control(target, "stats"))["copies"]["delivered"]
        start = time.perf_counter()
        for _ in range(ticks):
            await swarm.step(target)
        wall = time.perf_counter() - start
        delivered = (await control(target, "stats"))["copies"]["delivered"] - delivered
        result.deliveries_per_s = delivered / wall
        result.watcher = await stop_watchers(watcher)
        for robot in swarm.robots:
            await robot.close()
    finally:
        target.stop()
    return result


async def _subscribers(target: Target) -> int:
    subscribers: int = (await control(target, "stats"))["server"]["event_subscribers"]
    return subscribers


def _expected(scenario: str) -> int:
    return 1 if scenario in ("panel", "panel in chromium", "metrics+summary") else 0


def table(results: list[Result], robots: int, ticks: int, rounds: int) -> str:
    """Every run in order, then each scenario's mean against the mean of ``off``."""
    lines = [
        f"{robots} robots, a tenth broadcasting each tick (~{NEIGHBOURS} in range), "
        f"{ticks} ticks per phase, {rounds} rounds, scenarios interleaved",
        "| run | scenario | server CPU per tick, paced | ticks/s reached (of 10) "
        "| deliveries/s flat out | watcher saw |",
        "|---|---|---|---|---|---|",
    ]
    for i, r in enumerate(results, 1):
        saw = ", ".join(f"{k} {v}" for k, v in sorted(r.watcher.items())) or "-"
        lines.append(
            f"| {i} | {r.scenario} | {r.cpu_ms_per_tick:.1f} ms | {r.paced_ticks_per_s:.1f} "
            f"| {r.deliveries_per_s:,.0f} | {saw} |"
        )
    by: dict[str, list[Result]] = {}
    for r in results:
        by.setdefault(r.scenario, []).append(r)

    def mean(rows: list[Result], key: str) -> float:
        return sum(float(getattr(r, key)) for r in rows) / len(rows)

    lines += [
        "",
        "| scenario | mean CPU per tick | vs off | mean deliveries/s | vs off |",
        "|---|---|---|---|---|",
    ]
    off_cpu, off_rate = mean(by["off"], "cpu_ms_per_tick"), mean(by["off"], "deliveries_per_s")
    for scenario, rows in by.items():
        cpu, rate = mean(rows, "cpu_ms_per_tick"), mean(rows, "deliveries_per_s")
        lines.append(
            f"| {scenario} | {cpu:.1f} ms | {100 * (cpu / off_cpu - 1):+.0f} % | {rate:,.0f} "
            f"| {100 * (rate / off_rate - 1):+.0f} % |"
        )
    return "\n".join(lines)


async def run(robots: int, ticks: int, rounds: int, chromium: str | None) -> list[Result]:
    order: list[str] = []
    for round_ in range(rounds):
        order += SCENARIOS
        if chromium is not None and round_ == 0:  # the real page once: it shares our cores
            order.insert(2, "panel in chromium")
    return [await measure(scenario, robots, ticks, chromium) for scenario in order]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=1000)
    parser.add_argument("--ticks", type=int, default=60)
    parser.add_argument("--rounds", type=int, default=2, help="times each scenario runs")
    parser.add_argument("--quick", action="store_true", help="40 robots, 10 ticks, 1 round")
    parser.add_argument("--json", action="store_true", help="print the results as JSON too")
    parser.add_argument(
        "--browser",
        nargs="?",
        const=shutil.which("chromium") or "/usr/bin/chromium",
        default=None,
        metavar="CHROMIUM",
        help="open the real page in headless Chromium for the panel scenario (else emulate it)",
    )
    parser.add_argument("--watcher", help=argparse.SUPPRESS)  # the watcher process's mode
    parser.add_argument("--http", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--metrics", type=int, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--control", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.watcher is not None:
        counts = asyncio.run(
            watch(args.watcher, args.http, args.metrics, args.control, args.browser)
        )
        print(json.dumps(counts))
        return 0
    robots, ticks, rounds = (40, 10, 1) if args.quick else (args.robots, args.ticks, args.rounds)
    results = asyncio.run(run(robots, ticks, rounds, args.browser))
    print(table(results, robots, ticks, rounds))
    if args.json:
        print(json.dumps([r.__dict__ for r in results]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
