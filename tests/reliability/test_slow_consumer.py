"""A robot that stops reading must not make the server buffer without bound or delay
any other robot."""

from __future__ import annotations

import asyncio
import resource
import socket
import statistics
import time

from commserver.protocol import robot as frames
from commserver.protocol.codec import pack
from commserver.protocol.framing import encode_frame
from tests.server.harness import WAIT, Sim, running

MESSAGES = 10_000
WINDOW = 100
# 2 KB contents: 20 MB for the stalled robot, far beyond what the kernel's socket
# buffers absorb, so the server's own bound is what must hold.
CONTENT = "z" * 2048
# Stated bound: with a stalled robot on the server, the others' p99 send->deliver
# latency stays under 100 ms (measured here around 1-3 ms on a 2-core machine).
P99_BOUND_MS = 100.0
RSS_GROWTH_BOUND_MB = 100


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
        while not (await panel.is_robot_exist("stalled")):
            pass  # acknowledged round trips until it is registered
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
        while not (await panel.is_robot_exist("stalled")):
            pass
        for i in range(3000):
            await a.broadcast([i, CONTENT])
        await a.ping()
        while (await panel.get_robot("stalled"))["connected"]:
            pass  # acknowledged round trips until the grace ran out and it was closed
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
