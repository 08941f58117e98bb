"""The six workloads; each returns its figures for one target."""

from __future__ import annotations

import asyncio
import math
import random
import statistics
import time
from dataclasses import dataclass

from commserver.bench.peers import (
    PAYLOAD,
    Peer,
    barrier,
    control,
    control_many,
    peers,
    push_tick,
    send_frame,
    windowed,
)
from commserver.bench.targets import Target
from commserver.protocol.codec import pack
from commserver.protocol.framing import encode_frame

RANGE = 10.0
NEIGHBOURS = 10


@dataclass
class Sizes:
    """How big each workload is (the default run, or ``--quick``)."""

    p2p_messages: int = 20_000  # per pair
    window: int = 200
    broadcasts: int = 2_000
    receivers: int = 100
    latency_seconds: float = 3.0
    rate: int = 5_000
    scale: tuple[int, ...] = (10, 100, 1000)
    burst: int = 5  # broadcasts each robot sends per round, at every swarm size
    scale_cpu_seconds: float = 1.0  # rounds go on until the server spent this much CPU
    scale_max_messages: int = 200_000
    tick_positions: int = 10_000
    tick_smaller: tuple[int, ...] = (100, 1000)  # smaller ticks, measured first
    ticks: int = 10
    idle_robots: int = 1000
    repeats: int = 3  # throughput runs per target; the best is reported
    radio_robots: int = 100
    radio_rounds: int = 10


QUICK = Sizes(
    p2p_messages=300,
    window=50,
    broadcasts=50,
    receivers=10,
    latency_seconds=0.3,
    rate=1000,
    scale=(10, 50),
    burst=2,
    scale_cpu_seconds=0.05,
    scale_max_messages=2_000,
    tick_positions=500,
    tick_smaller=(50,),
    ticks=3,
    idle_robots=50,
    repeats=1,
    radio_robots=10,
    radio_rounds=2,
)


# --- processes --------------------------------------------------------------------


async def p2p_throughput(target: Target, sizes: Sizes) -> float:
    """10 sender->receiver pairs, 64-byte contents, windowed; deliveries per second.

    Also records the target's CPU microseconds per delivery in ``target.notes``.
    """
    pairs = [
        (
            await Peer(f"s{i}").connect(target.robot_port),
            await Peer(f"r{i}").connect(target.robot_port),
        )
        for i in range(10)
    ]
    start, cpu = time.perf_counter(), target.cpu_seconds()
    total, window = sizes.p2p_messages, sizes.window
    await asyncio.gather(*(windowed(s, r, r.name, total, window) for s, r in pairs))
    elapsed = time.perf_counter() - start
    cpu_us = (target.cpu_seconds() - cpu) * 1e6 / (10 * sizes.p2p_messages)
    for s, r in pairs:
        await s.close()
        await r.close()
    rate = 10 * sizes.p2p_messages / elapsed
    if rate > target.notes.get("p2p_rate", 0.0):  # keep the CPU of the best run
        target.notes.update(p2p_rate=rate, p2p_cpu_us=cpu_us)
    return rate


async def broadcast_fanout(target: Target, sizes: Sizes) -> float:
    """1 sender, N receivers; deliveries per second."""
    sender = await Peer("bsender").connect(target.robot_port)
    receivers = await peers(target.robot_port, [f"b{i}" for i in range(sizes.receivers)])
    frame = send_frame("broadcast", PAYLOAD)
    window = max(1, sizes.window // 10)
    start = time.perf_counter()
    sent = 0
    while sent < sizes.broadcasts:
        slowest = min(r.count for r in receivers)
        room = min(window - (sent - slowest), sizes.broadcasts - sent)
        if room > 0:
            sender.send(frame * room)
            sent += room
            await sender.writer.drain()
        else:
            await min(receivers, key=lambda r: r.count).wait_count(slowest + 1)
    for r in receivers:
        await r.wait_count(sizes.broadcasts)
    elapsed = time.perf_counter() - start
    for p in [sender, *receivers]:
        await p.close()
    return sizes.broadcasts * sizes.receivers / elapsed


async def latency(target: Target, sizes: Sizes) -> dict[str, float]:
    """A fixed offered rate at delay 0; send -> deliver p50, p99, max in ms."""
    sender = await Peer("lsender").connect(target.robot_port)
    receiver = await Peer("lreceiver", decode=True).connect(target.robot_port)
    per_ms = sizes.rate / 1000
    total = int(sizes.rate * sizes.latency_seconds)
    start = time.perf_counter()
    sent = 0
    while sent < total:
        due = min(total, int((time.perf_counter() - start) * 1000 * per_ms) + 1)
        while sent < due:
            sender.send(
                encode_frame(
                    pack(
                        {
                            "type": "send",
                            "to": "lreceiver",
                            "content": [time.perf_counter(), PAYLOAD],
                        }
                    )
                )
            )
            sent += 1
        await sender.writer.drain()
        await asyncio.sleep(0.0005)  # pacing the offered rate, not waiting for a result
    await receiver.wait_count(total)
    await sender.close()
    await receiver.close()
    ms = sorted(x * 1000 for x in receiver.latencies)
    return {"p50": statistics.median(ms), "p99": ms[int(len(ms) * 0.99) - 1], "max": ms[-1]}


async def range_broadcast(target: Target, sizes: Sizes) -> dict[int, tuple[float, float]]:
    """Robots on a plane, ~10 neighbours each: (server CPU ms per broadcast, receivers)."""
    out: dict[int, tuple[float, float]] = {}
    await control(target, "set_range", range=RANGE)
    for n in sizes.scale:
        side = math.sqrt(n * math.pi * RANGE**2 / NEIGHBOURS)
        rng = random.Random(n)
        names = [f"g{n}_{i}" for i in range(n)]
        robots = await peers(target.robot_port, names)
        positions = {name: [rng.uniform(0, side), rng.uniform(0, side)] for name in names}
        await push_tick(target, positions)
        delivered = (await control(target, "stats"))["copies"]["delivered"]
        sent, spent = await _broadcast_rounds(target, robots, sizes)
        delivered = (await control(target, "stats"))["copies"]["delivered"] - delivered
        out[n] = (spent * 1000 / sent, delivered / sent)
        # Removing them (which also closes them) keeps them out of the next size's swarm.
        await control_many(target, [("remove_robot", {"name": name}) for name in names])
        for robot in robots:
            await robot.close()
    await control(target, "set_range", range=-1)
    return out


async def _broadcast_rounds(target: Target, robots: list[Peer], sizes: Sizes) -> tuple[int, float]:
    """Rounds in which every robot broadcasts a burst, until the server has spent enough
    CPU to measure; (messages sent, server CPU seconds).

    Every robot sends the same burst at every swarm size, so the sizes differ only in
    how many robots there are, not in how many messages arrive per read.
    """
    frame = send_frame("broadcast", PAYLOAD) * sizes.burst
    sent, before = 0, target.cpu_seconds()
    while True:
        for robot in robots:
            robot.send(frame)
        for robot in robots:
            await robot.writer.drain()
        await barrier(robots)  # the pings it sends cost far less than the broadcasts
        sent += len(robots) * sizes.burst
        spent = target.cpu_seconds() - before
        if spent >= sizes.scale_cpu_seconds or sent >= sizes.scale_max_messages:
            return sent, spent


# Path loss with shadowing, burst loss and jitter (radio v2): the radio workload's models.
RADIO_MODELS: dict[str, dict[str, object]] = {
    "path_loss": {"kind": "log_distance", "shadowing_sigma_db": 6.0},
    "burst_loss": {"p": 0.05, "r": 0.3},
    "jitter": {"amount": 1.0},
}


async def radio_broadcast(target: Target, sizes: Sizes) -> dict[str, float]:
    """N robots on a 1 km square, all broadcasting with the radio models on; per round a
    tick delivers what is due.  Server CPU us per created copy, and the delivered share."""
    # Earlier workloads' robots are closed but still registered: a broadcast would make
    # (cheap, undeliverable) copies for them too, so they go first.
    stale = await control(target, "list_robots")
    await control_many(target, [("remove_robot", {"name": name}) for name in stale])
    for model, params in RADIO_MODELS.items():
        await control(target, f"set_{model}", params=params)
    rng = random.Random(10)
    names = [f"radio{i}" for i in range(sizes.radio_robots)]
    robots = await peers(target.robot_port, names)
    positions = {name: [rng.uniform(0, 1000), rng.uniform(0, 1000)] for name in names}
    await push_tick(target, positions)
    before = (await control(target, "stats"))["copies"]
    frame = send_frame("broadcast", PAYLOAD) * sizes.burst
    cpu = target.cpu_seconds()
    for _ in range(sizes.radio_rounds):
        for robot in robots:
            robot.send(frame)
        for robot in robots:
            await robot.writer.drain()
        await barrier(robots)
        await push_tick(target, {})
    spent = target.cpu_seconds() - cpu
    after = (await control(target, "stats"))["copies"]
    created = after["created"] - before["created"]
    delivered = after["delivered"] - before["delivered"]
    await control_many(target, [("remove_robot", {"name": name}) for name in names])
    for robot in robots:
        await robot.close()
    for model, params in RADIO_MODELS.items():  # back to the thesis's radio
        await control(target, f"set_{model}", params=dict.fromkeys(params))
    return {"cpu_us_per_copy": spent * 1e6 / created, "delivered_share": delivered / created}


# The shared medium (radio v2, part 2): bandwidth and contention on, range 100.
MEDIUM_MODELS: dict[str, dict[str, object]] = {
    "bandwidth": {"tx_bits_per_tick": 4000, "overhead_bytes": 28},
    "contention": {"model": "collision"},
}


async def medium_broadcast(target: Target, sizes: Sizes) -> dict[str, float]:
    """N robots on a 1 km square, range 100, bandwidth and contention on; per round a
    tenth of them broadcast a burst and a tick resolves the medium.  Server CPU us per
    created copy, the tick's ms to ack (median: the medium is resolved inside it), and
    of the copies in range the shares delivered and lost to collisions."""
    stale = await control(target, "list_robots")
    await control_many(target, [("remove_robot", {"name": name}) for name in stale])
    for model, params in MEDIUM_MODELS.items():
        await control(target, f"set_{model}", params=params)
    await control(target, "set_range", range=100)
    rng = random.Random(11)
    names = [f"medium{i}" for i in range(sizes.radio_robots)]
    robots = await peers(target.robot_port, names)
    await push_tick(target, {n: [rng.uniform(0, 1000), rng.uniform(0, 1000)] for n in names})
    before = (await control(target, "stats"))["copies"]
    frame = send_frame("broadcast", PAYLOAD) * sizes.burst
    cpu, ticks = target.cpu_seconds(), []
    for round_ in range(sizes.radio_rounds * 3):  # a burst takes ~3 ticks to leave
        for index, robot in enumerate(robots):
            if (index + round_) % 10 == 0:
                robot.send(frame)
                await robot.writer.drain()
        await barrier(robots)
        ticks.append(await push_tick(target, {}) * 1000)
    spent = target.cpu_seconds() - cpu
    after = (await control(target, "stats"))["copies"]
    created = after["created"] - before["created"]
    delivered = after["delivered"] - before["delivered"]
    dropped = {
        r: after["dropped"].get(r, 0) - before["dropped"].get(r, 0)
        for r in ("out_of_range", "collision")
    }
    in_range = max(created - dropped["out_of_range"], 1)  # most copies are out of range
    await control_many(target, [("remove_robot", {"name": name}) for name in names])
    for robot in robots:
        await robot.close()
    for model, params in MEDIUM_MODELS.items():  # back to the thesis's radio
        await control(target, f"set_{model}", params=dict.fromkeys(params))
    await control(target, "set_range", range=-1)
    return {
        "cpu_us_per_copy": spent * 1e6 / max(created, 1),
        "tick_ms": statistics.median(ticks),
        "in_range_delivered": delivered / in_range,
        "in_range_collided": dropped["collision"] / in_range,
    }


async def tick_cost(
    target: Target, sizes: Sizes, positions: int | None = None, prefix: str = "t"
) -> dict[str, float]:
    """Positions of many robots (``positions``, default ``sizes.tick_positions``) in one
    tick frame, all moving; ms until tick_ack (median, max) and the server's CPU ms per
    tick (on a loaded machine the wall-clock figure also holds the time it waited)."""
    return (await tick_series([target], sizes, positions, prefix))[0]


async def tick_series(
    targets: list[Target], sizes: Sizes, positions: int | None = None, prefix: str = "t"
) -> list[dict[str, float]]:
    """``tick_cost`` of several targets, their ticks alternating (a neighbour's burst
    of load then falls on all of them alike).

    One tick places the robots first, unmeasured (their names are new then).  A smaller
    tick runs more often, so its CPU time is above the clock's 10 ms resolution.
    """
    count = sizes.tick_positions if positions is None else positions
    ticks = sizes.ticks * max(1, min(10, sizes.tick_positions // max(count, 1)))
    rng = random.Random(7)

    def frame() -> dict[str, list[float]]:
        return {f"{prefix}{i}": [rng.uniform(0, 1000), rng.uniform(0, 1000)] for i in range(count)}

    frames = [frame() for _ in range(ticks + 1)]
    for target in targets:
        await push_tick(target, frames[0])
    times: list[list[float]] = [[] for _ in targets]
    cpu = [target.cpu_seconds() for target in targets]
    for positions_now in frames[1:]:
        for index, target in enumerate(targets):
            times[index].append(await push_tick(target, positions_now) * 1000)
    return [
        {
            "median": statistics.median(times[index]),
            "max": max(times[index]),
            "cpu_ms": (target.cpu_seconds() - cpu[index]) * 1000 / ticks,
        }
        for index, target in enumerate(targets)
    ]


async def idle_memory(target: Target, sizes: Sizes) -> float:
    """RSS in MB with many idle connected robots."""
    robots = await peers(target.robot_port, [f"idle{i}" for i in range(sizes.idle_robots)])
    await barrier(robots[-1:])
    rss = target.rss_mb()
    for robot in robots:
        await robot.close()
    return rss


# --- the run ----------------------------------------------------------------------
