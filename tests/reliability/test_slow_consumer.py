"""A robot that stops reading must not make the server buffer without bound or delay
any other robot."""

from __future__ import annotations

import asyncio
import resource
import socket
import statistics
import time

from commserver.client import ControlClient
from commserver.protocol import robot as frames
from commserver.protocol.codec import pack
from commserver.protocol.framing import encode_frame
from tests.server.harness import WAIT, Sim, running, until

MESSAGES = 10_000
WINDOW = 100
# 2 KB contents: 20 MB for the stalled robot, far beyond what the kernel's socket
# buffers absorb, so the server's own bound is what must hold.
CONTENT = "z" * 2048
# Generous bounds on purpose, not speed targets (those live in scripts/bench.py): the
# p99 send->deliver latency measures 1-3 ms on an idle 2-core machine, but the suite
# may share it with many others.  A stalled robot that blocked the others would hold
# them for whole seconds (its 20 MB never drain), so 1 s still tells the two apart.
P99_BOUND_MS = 1000.0
# Without the outbox bound the stalled robot's 20 MB would pile up per copy encoding;
# with it the growth is a few MB.  100 MB is far above noise and far below runaway.
RSS_GROWTH_BOUND_MB = 100


async def disconnected(panel: ControlClient, name: str) -> bool:
    return not (await panel.get_robot(name))["connected"]


def stalled_robot(port: int, name: str) -> socket.socket:
    """A robot that registers and then never reads (tiny receive buffer)."""
    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.connect(("127.0.0.1", port))
    sock.sendall(encode_frame(pack({"type": "hello", "name": name, "comm_type": 7})))
    return sock


async def exchange(sim: Sim) -> list[float]:
    """a and b broadcast in turn (so the stalled robot is a receiver of everything)."""
    a, b = sim.robots["a"], sim.robots["b"]
    latencies: list[float] = []
    for start in range(0, MESSAGES, WINDOW):
        sender, receiver = (a, b) if (start // WINDOW) % 2 == 0 else (b, a)
        sent_at = time.perf_counter()
        for i in range(WINDOW):
            await sender.broadcast([i, CONTENT])
        for _ in range(WINDOW):
            await asyncio.wait_for(receiver.receive(), WAIT)
            latencies.append((time.perf_counter() - sent_at) * 1000)
    return latencies


async def test_stalled_robot_neither_slows_others_nor_grows_memory() -> None:
    async with running(max_outbox_frames=200, max_outbox_bytes=64 * 1024) as sim:
        await sim.robot("a", step_markers=False)
        await sim.robot("b", step_markers=False)
        stalled = stalled_robot(sim.server.ports["robot"], "stalled")
        panel = await sim.control()
        await until(lambda: panel.is_robot_exist("stalled"))
        rss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        latencies = await exchange(sim)
        rss_growth = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024 - rss_before
        stats = await panel.stats()
        outbox = sim.server.robots["stalled"].outbox
        p99 = statistics.quantiles(latencies, n=100)[98]
        stalled.close()
    assert p99 < P99_BOUND_MS, f"p99 {p99:.1f} ms"
    assert rss_growth < RSS_GROWTH_BOUND_MB
    assert outbox.unsent() <= 200
    dropped = stats["copies"]["dropped"].get("slow_consumer", 0)
    assert dropped > MESSAGES // 2  # most copies for the stalled robot had to go
    assert stats["copies"]["created"] == (
        stats["copies"]["delivered"]
        + stats["copies"]["pending"]
        + sum(stats["copies"]["dropped"].values())
    )


async def test_disconnect_policy_closes_the_stalled_robot_after_the_grace() -> None:
    async with running(
        max_outbox_frames=20,
        max_outbox_bytes=4096,
        slow_consumer="disconnect",
        slow_consumer_grace=0.2,
    ) as sim:
        a = await sim.robot("a", step_markers=False)
        stalled = stalled_robot(sim.server.ports["robot"], "stalled")
        panel = await sim.control()
        await until(lambda: panel.is_robot_exist("stalled"))
        for i in range(3000):
            await a.broadcast([i, CONTENT])
        await a.ping()
        await until(lambda: disconnected(panel, "stalled"))  # the grace ran out
        stats = await panel.stats()
        stalled.close()
    assert stats["server"]["counters"]["connections.slow_consumer_closed"] == 1
    assert "slow_consumer" not in stats["copies"]["dropped"]  # kept for the resume
    assert stats["copies"]["pending"] > 0


async def test_a_reading_robot_gets_a_backlog_larger_than_its_outbox() -> None:
    async with running(max_outbox_frames=10) as sim:
        a = await sim.robot("a")
        b = await sim.robot("b")
        await sim.disconnected("b")
        for i in range(500):
            await a.send("b", i)
        await a.ping()
        async with sim.server_robot("b") as again:
            events = [await asyncio.wait_for(again.receive(), WAIT) for _ in range(500)]
            got = [e.content for e in events if isinstance(e, frames.Deliver)]
        stats = await (await sim.control()).stats()
    assert (got, stats["copies"]["dropped"], b.name) == (list(range(500)), {}, "b")


async def test_the_drop_policy_counts_slow_consumer_episodes_too() -> None:
    # Issue 23 item 24: 16,562 slow_consumer drops and the counter absent under drop.
    async with running(max_outbox_frames=20, max_outbox_bytes=4096) as sim:
        a = await sim.robot("a", step_markers=False)
        stalled = stalled_robot(sim.server.ports["robot"], "stalled")
        panel = await sim.control()
        await until(lambda: panel.is_robot_exist("stalled"))
        for i in range(3000):
            await a.broadcast([i, CONTENT])
        await a.ping()  # answered after every broadcast was handled
        stats = await panel.stats()
        stalled.close()
    assert stats["copies"]["dropped"]["slow_consumer"] > 0
    # One episode: the stalled robot never reads, so its outbox never drains.
    assert stats["server"]["counters"]["connections.slow_consumer_episodes"] == 1
