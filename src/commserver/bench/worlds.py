"""``bench --worlds N --procs M``: many worlds, one process or a fleet.

Each world gets one p2p stream (a lean sender and receiver, windowed as workload 1).
Load comes from ``DRIVERS`` separate driver processes, so the one benchmark process is
not what limits the fleet.  Every configuration runs ``commserver fleet --procs M``
(M = 1 is one worker: the front only accepts), and the server's CPU is the front's plus
its workers' over the measured window.  Also: the RSS an idle world adds to a worker.
"""

from __future__ import annotations

import asyncio
import multiprocessing
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from multiprocessing.synchronize import Event
from pathlib import Path
from typing import Any

from commserver.bench.peers import PAYLOAD, Peer, control_many, send_frame
from commserver.bench.targets import CLK_TCK, PAGE, Target, free_port, wait_listening
from commserver.protocol.codec import pack
from commserver.protocol.framing import encode_frame

DRIVERS = 2  # load-generating processes (the machine has 2 cores)
WINDOW = 200  # copies in flight per stream


@dataclass
class WorldsResult:
    """One configuration's figures."""

    worlds: int
    procs: int
    deliveries_per_s: float
    cpu_us_per_delivery: float


def launch_fleet(procs: int) -> tuple[subprocess.Popen[bytes], dict[str, int]]:
    """``commserver fleet`` on free ports, quiet, no HTTP face (its 7180 is a fixed port).
    ``--procs 1`` is the single server itself: one process, no front."""
    ports = {e: free_port() for e in ("robot", "environment", "control")}
    cmd = [sys.executable, "-m", "commserver", "fleet", "--procs", str(procs)]
    for endpoint, port in ports.items():
        cmd += [f"--{endpoint}-port", str(port)]
    cmd += ["--http-port", "", "--log-level", "warning", "--max-outbox-frames", "100000"]
    return subprocess.Popen(cmd, cwd="/"), ports


def tree_cpu(pid: int) -> float:
    """CPU seconds of a process and its children (the front and its workers)."""
    total = 0.0
    for p in [pid, *children(pid)]:
        with _gone_ok():
            fields = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()
            total += (int(fields[11]) + int(fields[12])) / CLK_TCK
    return total


def children(pid: int) -> list[int]:
    """Direct children of ``pid``."""
    out: list[int] = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        out += [int(c) for c in (task / "children").read_text().split()]
    return out


class _gone_ok:
    def __enter__(self) -> None:
        return None

    def __exit__(self, *exc: object) -> bool:
        return isinstance(exc[1], FileNotFoundError | ProcessLookupError)


class WorldPeer(Peer):
    """A lean peer whose hello names its world."""

    def __init__(self, name: str, world: str) -> None:
        super().__init__(name)
        self.world = world

    async def connect(self, port: int) -> WorldPeer:
        """hello with ``world``, then wait for welcome."""
        self.reader, self.writer = await asyncio.open_connection("127.0.0.1", port)
        hello = {"type": "hello", "name": self.name, "comm_type": 7, "world": self.world}
        self.writer.write(encode_frame(pack(hello)))
        await self.reader.read(65536)  # the welcome frame
        self.task = asyncio.create_task(self._read())
        return self


async def _stream(sender: Peer, receiver: Peer, stop_at: float) -> int:
    frame = send_frame(receiver.name, PAYLOAD)
    sent = 0
    while time.perf_counter() < stop_at:
        room = WINDOW - (sent - receiver.count)
        if room > 0:
            sender.send(frame * room)
            sent += room
            await sender.writer.drain()
        else:
            await receiver.wait_count(sent - WINDOW // 2)
    await receiver.wait_count(sent)  # the window drains: every copy counted arrived
    return receiver.count


async def _drive(port: int, worlds: list[str], ready: Any, go: Event, seconds: float) -> int:
    pairs = [
        (await WorldPeer("s", w).connect(port), await WorldPeer("r", w).connect(port))
        for w in worlds
    ]
    ready.put(len(pairs))
    await asyncio.get_running_loop().run_in_executor(None, go.wait)
    stop_at = time.perf_counter() + seconds
    counts = await asyncio.gather(*(_stream(s, r, stop_at) for s, r in pairs))
    for s, r in pairs:
        await s.close()
        await r.close()
    return sum(counts)


def driver(port: int, worlds: list[str], ready: Any, go: Event, seconds: float, out: Any) -> None:
    """One load-generating process: its worlds' streams for ``seconds``."""
    out.put(asyncio.run(_drive(port, worlds, ready, go, seconds)))


async def measure(worlds: int, procs: int, seconds: float) -> WorldsResult:
    """Aggregate deliveries/s and server CPU per delivery of one configuration."""
    process, ports = launch_fleet(procs)
    try:
        await wait_listening(ports["control"], deadline=60.0)
        target = Target("fleet", process, ports["robot"], control_port=ports["control"])
        names = ["default"] + [f"w{i}" for i in range(1, worlds)]
        await control_many(target, [("create_world", {"name": n}) for n in names[1:]])
        ctx = multiprocessing.get_context("spawn")
        ready, out, go = ctx.Queue(), ctx.Queue(), ctx.Event()
        shares = [names[i::DRIVERS] for i in range(DRIVERS) if names[i::DRIVERS]]
        drivers = [
            ctx.Process(target=driver, args=(ports["robot"], s, ready, go, seconds, out))
            for s in shares
        ]
        for d in drivers:
            d.start()
        for _ in drivers:
            await asyncio.to_thread(ready.get, True, 120.0)
        cpu, start = tree_cpu(process.pid), time.perf_counter()
        go.set()
        delivered = sum([await asyncio.to_thread(out.get, True, 120.0) for _ in drivers])
        elapsed, cpu = time.perf_counter() - start, tree_cpu(process.pid) - cpu
        for d in drivers:
            d.join()
        return WorldsResult(worlds, procs, delivered / elapsed, cpu * 1e6 / max(delivered, 1))
    finally:
        Target("fleet", process, 0).stop()


async def idle_world_mb(count: int) -> float:
    """RSS a server gains per idle world (``count`` worlds created, none used)."""
    process, ports = launch_fleet(1)
    try:
        await wait_listening(ports["control"], deadline=60.0)
        target = Target("fleet", process, ports["robot"], control_port=ports["control"])
        await control_many(target, [("list_worlds", {})])
        worker = (children(process.pid) or [process.pid])[0]  # --procs 1: no workers
        before = _rss(worker)
        await control_many(target, [("create_world", {"name": f"i{i}"}) for i in range(count)])
        return (_rss(worker) - before) / count
    finally:
        Target("fleet", process, 0).stop()


def _rss(pid: int) -> float:
    pages = int(Path(f"/proc/{pid}/statm").read_text().split()[1])
    return pages * PAGE / 1e6


def report(worlds: int, procs: int, quick: bool) -> str:
    """The three configurations side by side, and the idle-world memory."""
    seconds = 0.5 if quick else 4.0
    configs = [(1, 1), (worlds, 1), (worlds, procs)]
    results = [asyncio.run(measure(w, p, seconds)) for w, p in configs]
    base, many, fleet = results
    mb = asyncio.run(idle_world_mb(50 if quick else 1000))
    lines = [f"{'worlds':>6s} {'procs':>5s} {'deliveries/s':>13s} {'server CPU us/delivery':>23s}"]
    lines += [
        f"{r.worlds:6d} {r.procs:5d} {r.deliveries_per_s:13.0f} {r.cpu_us_per_delivery:23.2f}"
        for r in results
    ]
    lines += [
        "",
        f"CPU/delivery, {worlds} worlds vs 1: "
        f"{many.cpu_us_per_delivery / base.cpu_us_per_delivery:.2f} (target <= 1.10)",
        f"aggregate, {procs} procs vs 1: {fleet.deliveries_per_s / many.deliveries_per_s:.2f}"
        " (target >= 1.6)",
        f"idle world: {mb:.4f} MB RSS each (target <= 0.1 MB)",
        f"({DRIVERS} driver processes, {seconds} s per configuration, {os.cpu_count()} cores;"
        " a shared machine's figures are noisy)",
    ]
    return "\n".join(lines)
