"""``commserver bench`` / ``scripts/bench.py``: commserver against a bare relay.

Both run as separate processes on loopback; this process drives them with the same
lean clients, so the ratio is the cost of emulation on top of plain message passing.
Figures are measurements of one run on one machine, never test assertions.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import os
import random
import socket
import statistics
import subprocess
import sys
import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgpack

from commserver.protocol.codec import pack
from commserver.protocol.framing import HEADER, encode_frame

CLK_TCK = os.sysconf("SC_CLK_TCK")
PAGE = os.sysconf("SC_PAGE_SIZE")
RANGE = 10.0
NEIGHBOURS = 10
WAIT_SECONDS = 60.0  # any single wait in a workload; a hang fails the run instead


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
    scale_messages: int = 3000  # broadcasts per swarm size, spread over its robots
    tick_positions: int = 10_000
    ticks: int = 10
    idle_robots: int = 1000
    repeats: int = 3  # throughput runs per target; the best is reported


QUICK = Sizes(
    p2p_messages=300,
    window=50,
    broadcasts=50,
    receivers=10,
    latency_seconds=0.3,
    rate=1000,
    scale=(10, 50),
    scale_messages=100,
    tick_positions=500,
    ticks=3,
    idle_robots=50,
    repeats=1,
)


# --- processes --------------------------------------------------------------------
def free_port() -> int:
    """A port nobody listens on right now."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port: int = sock.getsockname()[1]
        return port


@dataclass
class Target:
    """A server process under test: commserver or the relay."""

    name: str
    process: subprocess.Popen[bytes]
    robot_port: int
    environment_port: int | None = None
    control_port: int | None = None

    def cpu_seconds(self) -> float:
        """User + system CPU of the process so far (from /proc)."""
        fields = Path(f"/proc/{self.process.pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / CLK_TCK

    def rss_mb(self) -> float:
        """Resident memory of the process in MB."""
        pages = int(Path(f"/proc/{self.process.pid}/statm").read_text().split()[1])
        return pages * PAGE / 1e6

    def stop(self) -> None:
        """Terminate and reap."""
        self.process.terminate()
        try:
            self.process.wait(10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()


async def wait_listening(port: int, deadline: float = 20.0) -> None:
    """Until something accepts on the port (the child process has started)."""
    start = time.monotonic()
    while True:
        try:
            _reader, writer = await asyncio.open_connection("127.0.0.1", port)
            writer.close()
            return
        except OSError:
            if time.monotonic() - start > deadline:
                raise
            await asyncio.sleep(0.05)  # a child process start-up; nothing to await on


def launch_commserver(loop_kind: str) -> Target:
    """commserver in its own process with room for every workload."""
    ports = [free_port() for _ in range(3)]
    cmd = [
        sys.executable,
        "-m",
        "commserver",
        "serve",
        "--robot-port",
        str(ports[0]),
        "--environment-port",
        str(ports[1]),
        "--control-port",
        str(ports[2]),
        "--log-level",
        "warning",
        "--max-outbox-frames",
        "100000",
        "--max-frame-bytes",
        str(16 << 20),
    ]
    env = dict(os.environ, COMMSERVER_LOOP=loop_kind)
    return Target("commserver", subprocess.Popen(cmd, env=env), *ports)


def launch_relay(loop_kind: str) -> Target:
    """The bare relay in its own process, on the same kind of event loop."""
    port = free_port()
    process = subprocess.Popen(
        [sys.executable, "-m", "commserver.relay", str(port), loop_kind],
        stdout=subprocess.DEVNULL,
    )
    return Target("relay", process, port)


# --- lean clients -----------------------------------------------------------------
class Peer:
    """A robot connection that counts frames without decoding them (unless asked)."""

    def __init__(self, name: str, decode: bool = False) -> None:
        self.name = name
        self.decode = decode
        self.count = 0
        self.pongs = 0
        self.latencies: list[float] = []
        self.changed = asyncio.Event()
        self._buffer = bytearray()

    async def connect(self, port: int) -> Peer:
        """hello (both targets accept commserver's hello) and wait for welcome."""
        self.reader, self.writer = await asyncio.open_connection("127.0.0.1", port)
        self.writer.write(encode_frame(pack({"type": "hello", "name": self.name, "comm_type": 7})))
        await self.reader.read(65536)  # the welcome frame
        self.task = asyncio.create_task(self._read())
        return self

    async def _read(self) -> None:
        with_latency = self.decode
        while data := await self.reader.read(1 << 18):
            buf = self._buffer
            buf += data
            offset = 0
            while len(buf) - offset >= 4:
                (length,) = HEADER.unpack_from(buf, offset)
                if len(buf) - offset - 4 < length:
                    break
                if length == PONG_SIZE and buf[offset + 4 : offset + 4 + length] == PONG_PAYLOAD:
                    self.pongs += 1
                if with_latency:
                    frame = msgpack.unpackb(bytes(buf[offset + 4 : offset + 4 + length]))
                    if frame.get("type") in ("deliver", "send"):
                        self.latencies.append(time.perf_counter() - frame["content"][0])
                offset += 4 + length
                self.count += 1
            del buf[:offset]
            self.changed.set()

    async def wait_count(self, target: int) -> None:
        """Until this peer has received ``target`` frames."""
        async with asyncio.timeout(WAIT_SECONDS):
            while self.count < target:
                self.changed.clear()
                await self.changed.wait()

    def send(self, frames: bytes) -> None:
        """Queue raw frames."""
        self.writer.write(frames)

    async def close(self) -> None:
        """Close and stop reading."""
        self.writer.close()
        self.task.cancel()


async def peers(port: int, names: list[str], decode: bool = False) -> list[Peer]:
    """Connect many peers."""
    return [await Peer(n, decode).connect(port) for n in names]


async def control(target: Target, op: str, **args: Any) -> Any:
    """One control op on commserver."""
    return (await control_many(target, [(op, args)]))[0]


async def control_many(target: Target, requests: list[tuple[str, dict[str, Any]]]) -> list[Any]:
    """Several control ops on one connection; their results."""
    assert target.control_port is not None
    reader, writer = await asyncio.open_connection("127.0.0.1", target.control_port)
    writer.write(
        encode_frame(pack({"type": "hello"}))
        + b"".join(
            encode_frame(pack({"type": "request", "id": i, "op": op, "args": args}))
            for i, (op, args) in enumerate(requests)
        )
    )
    frames = await read_frames(reader, 1 + len(requests))
    writer.close()
    return [frame.get("result") for frame in frames[1:]]


async def read_frames(reader: asyncio.StreamReader, count: int) -> list[dict[str, Any]]:
    """Read exactly ``count`` frames."""
    out = []
    for _ in range(count):
        (length,) = HEADER.unpack(await reader.readexactly(4))
        out.append(msgpack.unpackb(await reader.readexactly(length)))
    return out


def send_frame(to: str, content: Any) -> bytes:
    return encode_frame(pack({"type": "send", "to": to, "content": content}))


PAYLOAD = b"x" * 64
PONG_PAYLOAD = pack({"type": "pong", "id": None})
PONG_SIZE = len(PONG_PAYLOAD)


# --- workloads --------------------------------------------------------------------
async def p2p_throughput(target: Target, sizes: Sizes) -> float:
    """10 sender->receiver pairs, 64-byte contents, windowed; deliveries per second."""
    pairs = [
        (
            await Peer(f"s{i}").connect(target.robot_port),
            await Peer(f"r{i}").connect(target.robot_port),
        )
        for i in range(10)
    ]
    start = time.perf_counter()
    await asyncio.gather(*(_windowed(s, r, sizes) for s, r in pairs))
    elapsed = time.perf_counter() - start
    for s, r in pairs:
        await s.close()
        await r.close()
    return 10 * sizes.p2p_messages / elapsed


async def _windowed(sender: Peer, receiver: Peer, sizes: Sizes) -> None:
    frame = send_frame(receiver.name, PAYLOAD)
    sent = 0
    while sent < sizes.p2p_messages:
        room = min(sizes.window - (sent - receiver.count), sizes.p2p_messages - sent)
        if room > 0:
            sender.send(frame * room)
            sent += room
            await sender.writer.drain()
        else:
            await receiver.wait_count(sent - sizes.window // 2)
    await receiver.wait_count(sizes.p2p_messages)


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
        per_robot = max(1, sizes.scale_messages // n)
        frame = send_frame("broadcast", PAYLOAD) * per_robot
        delivered = (await control(target, "stats"))["copies"]["delivered"]
        before = target.cpu_seconds()
        for robot in robots:
            robot.send(frame)
        for robot in robots:
            await robot.writer.drain()
        await barrier(robots)
        cpu = (target.cpu_seconds() - before) * 1000 / (n * per_robot)
        delivered = (await control(target, "stats"))["copies"]["delivered"] - delivered
        out[n] = (cpu, delivered / (n * per_robot))
        # Removing them (which also closes them) keeps them out of the next size's swarm.
        await control_many(target, [("remove_robot", {"name": name}) for name in names])
        for robot in robots:
            await robot.close()
    await control(target, "set_range", range=-1)
    return out


async def barrier(robots: list[Peer]) -> None:
    """Every robot's earlier frames were handled: ping each, wait for its pong."""
    targets = [r.pongs + 1 for r in robots]
    ping = encode_frame(pack({"type": "ping"}))
    for robot in robots:
        robot.send(ping)
    for robot, target in zip(robots, targets, strict=True):
        async with asyncio.timeout(WAIT_SECONDS):
            while robot.pongs < target:
                robot.changed.clear()
                await robot.changed.wait()


_tick = 0


async def push_tick(target: Target, positions: dict[str, list[float]]) -> float:
    """One tick frame with positions; seconds until its tick_ack."""
    global _tick
    _tick += 1
    assert target.environment_port is not None
    reader, writer = await asyncio.open_connection("127.0.0.1", target.environment_port)
    writer.write(encode_frame(pack({"type": "hello"})))
    await read_frames(reader, 1)
    frame = encode_frame(pack({"type": "tick", "tick": _tick, "positions": positions}))
    start = time.perf_counter()
    writer.write(frame)
    await read_frames(reader, 1)
    elapsed = time.perf_counter() - start
    writer.close()
    return elapsed


async def tick_cost(target: Target, sizes: Sizes) -> dict[str, float]:
    """Positions of many robots in one tick frame; ms until tick_ack (median, max)."""
    rng = random.Random(7)
    times = []
    for _ in range(sizes.ticks):
        positions = {
            f"t{i}": [rng.uniform(0, 1000), rng.uniform(0, 1000)]
            for i in range(sizes.tick_positions)
        }
        times.append(await push_tick(target, positions) * 1000)
    return {"median": statistics.median(times), "max": max(times)}


async def idle_memory(target: Target, sizes: Sizes) -> float:
    """RSS in MB with many idle connected robots."""
    robots = await peers(target.robot_port, [f"idle{i}" for i in range(sizes.idle_robots)])
    await barrier(robots[-1:])
    rss = target.rss_mb()
    for robot in robots:
        await robot.close()
    return rss


# --- the run ----------------------------------------------------------------------
@dataclass
class Row:
    workload: str
    figure: str
    commserver: float
    relay: float | None
    target: str = ""
    ratio: float | None = field(default=None)


async def run(sizes: Sizes, loop_kind: str) -> list[Row]:
    """Every workload on both targets; one row per figure."""
    server = launch_commserver(loop_kind)
    relay = launch_relay(loop_kind)
    try:
        assert server.control_port is not None
        await wait_listening(server.control_port)
        await wait_listening(relay.robot_port)
        return await _measure(server, relay, sizes)
    finally:
        server.stop()
        relay.stop()


async def _both(
    call: Callable[[Target, Sizes], Awaitable[Any]], server: Target, relay: Target, sizes: Sizes
) -> tuple[Any, Any]:
    return await call(server, sizes), await call(relay, sizes)


async def _best_of_both(
    call: Callable[[Target, Sizes], Awaitable[float]], server: Target, relay: Target, sizes: Sizes
) -> tuple[float, float]:
    # Throughput on a shared machine is noisy: alternate the targets and keep each
    # one's best run, so a neighbour's burst does not decide the ratio.
    best = [0.0, 0.0]
    for _ in range(sizes.repeats):
        for index, target in enumerate((server, relay)):
            best[index] = max(best[index], await call(target, sizes))
    return best[0], best[1]


async def _measure(server: Target, relay: Target, sizes: Sizes) -> list[Row]:
    rows = []
    p2p = await _best_of_both(p2p_throughput, server, relay, sizes)
    rows.append(Row("1 p2p throughput", "deliveries/s", *p2p, ">= 0.6 x relay"))
    fan = await _best_of_both(broadcast_fanout, server, relay, sizes)
    rows.append(Row(f"2 broadcast 1->{sizes.receivers}", "deliveries/s", *fan, ">= 0.8 x relay"))
    lat_server, lat_relay = await _both(latency, server, relay, sizes)
    for key in ("p50", "p99", "max"):
        target = "<= relay + 1 ms" if key == "p99" else ""
        rows.append(
            Row(f"3 latency @{sizes.rate}/s", f"{key} ms", lat_server[key], lat_relay[key], target)
        )
    scale = await range_broadcast(server, sizes)
    for n, (cpu, receivers) in scale.items():
        target = f"<= 3 x {sizes.scale[0]} robots" if n == sizes.scale[-1] else ""
        rows.append(Row("4 range broadcast", f"CPU ms/msg, {n} robots", cpu, None, target))
        rows.append(Row("4 range broadcast", f"receivers/msg, {n} robots", receivers, None))
    ticks = await tick_cost(server, sizes)
    rows.append(
        Row(
            f"5 tick, {sizes.tick_positions} positions",
            "ms to ack (median)",
            ticks["median"],
            None,
            "<= 50 ms",
        )
    )
    rows.append(
        Row(f"5 tick, {sizes.tick_positions} positions", "ms to ack (max)", ticks["max"], None)
    )
    mem = await _both(idle_memory, server, relay, sizes)
    rows.append(Row(f"6 {sizes.idle_robots} idle robots", "RSS MB", *mem, "<= 300 MB"))
    for row in rows:
        row.ratio = row.commserver / row.relay if row.relay else None
    return rows


def table(rows: list[Row]) -> str:
    """The rows as a fixed-width table."""
    lines = [
        f"{'workload':28s} {'figure':24s} {'commserver':>12s} {'relay':>12s} {'ratio':>7s}  target"
    ]
    for r in rows:
        relay = f"{r.relay:12.3f}" if r.relay is not None else f"{'-':>12s}"
        ratio = f"{r.ratio:7.2f}" if r.ratio is not None else f"{'-':>7s}"
        lines.append(
            f"{r.workload:28s} {r.figure:24s} {r.commserver:12.3f} {relay} {ratio}  {r.target}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the table (and write JSON with --json)."""
    parser = argparse.ArgumentParser(prog="commserver bench", description=__doc__)
    parser.add_argument("--quick", action="store_true", help="a tiny run in seconds")
    parser.add_argument("--json", type=Path, help="also write the rows as JSON here")
    parser.add_argument(
        "--loop", choices=["asyncio", "uvloop"], default="asyncio", help="the server's event loop"
    )
    args = parser.parse_args(argv)
    sizes = QUICK if args.quick else Sizes()
    start = time.perf_counter()
    rows = asyncio.run(run(sizes, args.loop))
    print(table(rows))
    print(
        f"\n(whole run {time.perf_counter() - start:.1f} s; python {sys.version.split()[0]}, "
        f"{os.cpu_count()} cores, server loop {args.loop})"
    )
    if args.json:
        args.json.write_text(json.dumps([r.__dict__ for r in rows], indent=2) + "\n")
    return 0
