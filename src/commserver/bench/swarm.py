"""``--swarm``: how many robots one server process serves in real time.

N robots in a square sized for about ``NEIGHBOURS`` neighbours each within ``RANGE``,
every robot broadcasting 64-byte contents at 10 Hz with the radio profile
``swarm-radio.toml`` on (path loss with 6 dB shadowing, threshold reception, burst
loss) and the range limit set; the environment (this process) pushes every position
in a tick frame at 10 Hz, half a period after the robots' broadcasts.  The robots are
lean peers spread over ``DRIVERS`` driver processes (``swarm_driver``).  On a machine
with two cores or more the server is pinned to CPU 0 and the drivers and this process
to CPU 1, so the drivers never take the server's core.

A tick is *held* when its ``tick_ack`` arrives within its own period (before the next
tick is due); the swarm is held in real time when every tick is.  The sizes run one after
another on one server, each size's robots removed before the next size connects.  The
counts are checked against each other: the server accepted every broadcast the drivers
sent, and the drivers received every copy the server delivered.
"""

from __future__ import annotations

import asyncio
import json
import math
import os
import random
import statistics
import subprocess
import sys
import time
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import IO, Any

from commserver.bench.peers import control, control_many, forget_environment, push_tick
from commserver.bench.targets import Target, launch_commserver, spawn, wait_listening

PROFILE = Path(__file__).with_name("swarm-radio.toml")
RANGE = 50.0
NEIGHBOURS = 20
STEP = 1.0  # distance units a robot moves per tick, each axis, at most
WAIT_SECONDS = 120.0


@dataclass(frozen=True)
class SwarmSizes:
    """The sizes of one swarm run."""

    robots: tuple[int, ...] = (250, 500, 1000, 2000)
    ticks: int = 100  # measured ticks (10 s at 10 Hz) per size
    period: float = 0.1
    drivers: int = 2
    pin: bool = True  # server on CPU 0, drivers on CPU 1 (where there are two)
    radio: bool = True  # the radio profile on (off: range only, the delivery path alone)


# Unpinned: on a loaded machine one pinned core makes start-up take many seconds.
QUICK_SWARM = SwarmSizes(robots=(20, 40), ticks=10, drivers=2, pin=False)


def side(robots: int) -> float:
    """The square's side giving ``NEIGHBOURS`` expected neighbours within ``RANGE``."""
    return math.sqrt(robots * math.pi * RANGE**2 / NEIGHBOURS)


def profile() -> dict[str, dict[str, object]]:
    """The ``[radio]`` table of the shipped profile."""
    radio: dict[str, dict[str, object]] = tomllib.loads(PROFILE.read_text())["radio"]
    return radio


def pinning(sizes: SwarmSizes) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """taskset prefixes for the server and the drivers (none on one core)."""
    if not sizes.pin or (os.cpu_count() or 1) < 2:
        return (), ()
    return ("taskset", "-c", "0"), ("taskset", "-c", "1")


class Driver:
    """A driver process and its line protocol (see ``swarm_driver``)."""

    def __init__(self, port: int, first: int, count: int, prefix: tuple[str, ...]) -> None:
        # The file, not ``-m``: importing the bench package would cost seconds a driver.
        script = str(Path(__file__).with_name("swarm_driver.py"))
        cmd = [*prefix, sys.executable, "-P", script, str(port), str(first), str(count)]
        self.process = spawn(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE)

    async def ask(self, line: str | None) -> dict[str, Any]:
        """Send a command (None: only read) and read its one-line JSON answer."""
        assert self.process.stdin is not None
        assert self.process.stdout is not None
        if line is not None:
            self.process.stdin.write(line.encode() + b"\n")
            self.process.stdin.flush()
        stdout: IO[bytes] = self.process.stdout
        async with asyncio.timeout(WAIT_SECONDS):
            answer = await asyncio.to_thread(stdout.readline)
        if not answer:
            raise RuntimeError(f"swarm driver {self.process.pid} exited (rc {self.process.poll()})")
        result: dict[str, Any] = json.loads(answer)
        if "error" in result:
            raise RuntimeError(f"swarm driver: {result['error']}")
        return result

    def stop(self) -> None:
        """``quit`` and reap."""
        from commserver.bench.targets import reap

        if self.process.poll() is None and self.process.stdin is not None:
            try:
                self.process.stdin.write(b"quit\n")
                self.process.stdin.close()
            except (BrokenPipeError, ValueError):
                pass
        reap(self.process, 10.0)


async def measure(target: Target, robots: int, sizes: SwarmSizes) -> dict[str, Any]:
    """One swarm of ``robots`` on the server: its figures and counts; afterwards the
    robots are removed, so the next size starts from an empty world."""
    _, driver_pin = pinning(sizes)
    drivers: list[Driver] = []
    try:
        share = -(-robots // sizes.drivers)
        for first in range(0, robots, share):
            count = min(share, robots - first)
            drivers.append(Driver(target.robot_port, first, count, driver_pin))
        for driver in drivers:
            await driver.ask(None)  # ready: every robot connected and welcomed
        return await _run(target, drivers, robots, sizes)
    finally:
        for driver in drivers:
            driver.stop()
        names = [f"swarm{i}" for i in range(robots)]
        await control_many(target, [("remove_robot", {"name": name}) for name in names])


async def _run(
    target: Target, drivers: list[Driver], robots: int, sizes: SwarmSizes
) -> dict[str, Any]:
    rng = random.Random(robots)
    length = side(robots)
    names = [f"swarm{i}" for i in range(robots)]
    where = {name: [rng.uniform(0, length), rng.uniform(0, length)] for name in names}
    await push_tick(target, where)  # places every robot (unmeasured)
    before = await control(target, "stats")
    cpu = target.cpu_seconds()
    period = sizes.period
    t0 = time.monotonic() + 0.5  # room for every driver to get the command
    sending = [asyncio.create_task(d.ask(f"go {t0} {sizes.ticks} {period}")) for d in drivers]
    latencies, held = [], 0
    for k in range(sizes.ticks):
        due = t0 + (k + 0.5) * period  # between two rounds of broadcasts
        delay = due - time.monotonic()
        if delay > 0:
            await asyncio.sleep(delay)  # the environment's 10 Hz schedule
        _walk(where, rng, length)
        latency = await push_tick(target, where)
        latencies.append(latency * 1000)
        held += time.monotonic() <= due + period
    sent = [await task for task in sending]
    for _ in range(2):  # hand out what the last broadcasts left pending
        await push_tick(target, {})
    elapsed = time.monotonic() - t0
    spent = target.cpu_seconds() - cpu
    after = await control(target, "stats")
    received = await _received(
        drivers, after["copies"]["delivered"] - before["copies"]["delivered"]
    )
    return _figures(robots, sizes, before, after, spent, elapsed, latencies, held, sent, received)


def _walk(where: dict[str, list[float]], rng: random.Random, length: float) -> None:
    """Every robot moves up to ``STEP`` on each axis, kept inside the square."""
    for position in where.values():
        position[0] = min(length, max(0.0, position[0] + rng.uniform(-STEP, STEP)))
        position[1] = min(length, max(0.0, position[1] + rng.uniform(-STEP, STEP)))


async def _received(drivers: list[Driver], delivered: int) -> int:
    """What the drivers received, once it reaches what the server delivered (or the
    wait runs out: then the shortfall shows in the counts)."""
    deadline = time.monotonic() + 30.0
    while True:
        received = sum([(await d.ask("count"))["received"] for d in drivers])
        if received >= delivered or time.monotonic() > deadline:
            return int(received)
        await asyncio.sleep(0.05)  # the deliveries are in flight on loopback


def _delta(after: dict[str, Any], before: dict[str, Any], *keys: str) -> int:
    """after[keys...] - before[keys...] (a count missing before is 0)."""
    a: Any = after
    b: Any = before
    for key in keys:
        a, b = a.get(key, {}), b.get(key, {})
    return int(a or 0) - int(b or 0)


def _figures(
    robots: int,
    sizes: SwarmSizes,
    before: dict[str, Any],
    after: dict[str, Any],
    spent: float,
    elapsed: float,
    latencies: list[float],
    held: int,
    sent: list[dict[str, Any]],
    received: int,
) -> dict[str, Any]:
    created = _delta(after, before, "copies", "created")
    delivered = _delta(after, before, "copies", "delivered")
    dropped = {
        reason: _delta(after, before, "copies", "dropped", reason)
        for reason in after["copies"]["dropped"]
    }
    pending = _delta(after, before, "copies", "pending")
    in_range = created - dropped.get("out_of_range", 0)
    ordered = sorted(latencies)
    counters = after["server"]["counters"]
    return {
        "robots": robots,
        "ticks": sizes.ticks,
        "side": side(robots),
        "server_cpu_us_per_copy": spent * 1e6 / max(created, 1),
        "server_cpu_us_per_in_range_copy": spent * 1e6 / max(in_range, 1),
        "server_cpu_share": spent / elapsed,
        "tick_ack_ms_p50": statistics.median(ordered),
        "tick_ack_ms_p99": ordered[max(0, math.ceil(len(ordered) * 0.99) - 1)],
        "tick_ack_ms_max": ordered[-1],
        "ticks_held": held,
        "real_time": held == sizes.ticks,
        "deliveries_per_s": delivered / elapsed,
        "sent": sum(int(s["sent"]) for s in sent),
        "driver_late_ms": max(float(s["late_ms"]) for s in sent),
        "accepted": _delta(after, before, "messages", "accepted"),
        "created": created,
        "in_range": in_range,
        "delivered": delivered,
        "received": received,
        "pending": pending,
        "dropped": dropped,
        "slow_consumer_drops": dropped.get("slow_consumer", 0),
        "slow_consumer_episodes": int(counters.get("connections.slow_consumer_episodes", 0)),
    }


async def run(sizes: SwarmSizes, loop_kind: str = "asyncio") -> list[dict[str, Any]]:
    """Every size, smallest first, on one server with the profile and range set."""
    server_pin, driver_pin = pinning(sizes)
    if driver_pin:
        os.sched_setaffinity(0, {1})  # the environment shares the drivers' core
    target = launch_commserver(loop_kind, prefix=server_pin)
    try:
        assert target.control_port is not None
        await wait_listening(target.control_port)
        await wait_listening(target.robot_port)
        for model, params in profile().items() if sizes.radio else ():
            await control(target, f"set_{model}", params=params)
        await control(target, "set_range", range=RANGE)
        return [await measure(target, n, sizes) for n in sizes.robots]
    finally:
        forget_environment(target)
        target.stop()
        if driver_pin:
            os.sched_setaffinity(0, set(range(os.cpu_count() or 1)))


def table(results: list[dict[str, Any]]) -> str:
    """The swarm figures as a fixed-width table, and the headline."""
    head = (
        f"{'robots':>7s} {'CPU us/copy':>11s} {'us/in-range':>11s} {'CPU share':>9s} "
        f"{'ack p50 ms':>10s} {'ack p99 ms':>10s} {'deliveries/s':>12s} "
        f"{'slow drops':>10s} {'held':>9s}"
    )
    lines = [head]
    for r in results:
        lines.append(
            f"{r['robots']:7d} {r['server_cpu_us_per_copy']:11.2f} "
            f"{r['server_cpu_us_per_in_range_copy']:11.2f} {r['server_cpu_share']:9.2f} "
            f"{r['tick_ack_ms_p50']:10.2f} {r['tick_ack_ms_p99']:10.2f} "
            f"{r['deliveries_per_s']:12.0f} {r['slow_consumer_drops']:10d} "
            f"{r['ticks_held']:4d}/{r['ticks']:<4d}"
        )
    real = [r["robots"] for r in results if r["real_time"]]
    lines.append(
        f"\nlargest swarm held in real time: {max(real) if real else 'none'} robots"
        f" (of {', '.join(str(r['robots']) for r in results)}); keyed draws: {draws_in_use()};"
        " load average " + " ".join(f"{x:.2f}" for x in os.getloadavg())
    )
    return "\n".join(lines)


def draws_in_use() -> str:
    """ "C" or "pure Python": the keyed draws the server runs (it is this interpreter, with
    this environment: ``launch_commserver``), which change its cost, never its numbers."""
    from commserver.core import draws

    return "C" if draws.COMPILED else "pure Python"


def report(
    quick: bool, robots: tuple[int, ...] | None, json_path: Path | None, radio: bool = True
) -> str:
    """Run the swarm sizes and return the table (and write the JSON)."""
    sizes = replace(QUICK_SWARM if quick else SwarmSizes(), radio=radio)
    if robots:
        sizes = replace(sizes, robots=robots)
    load = os.getloadavg()
    results = asyncio.run(run(sizes))
    if json_path is not None:
        document = {
            "load_before": load,
            "load_after": os.getloadavg(),
            "draws": draws_in_use(),
            "radio": radio,
            "sizes": results,
        }
        json_path.write_text(json.dumps(document, indent=2) + "\n")
    return table(results)
