"""``commserver bench`` / ``scripts/bench.py``: commserver against a bare relay.

Both run as separate processes on loopback; this process drives them with the same
lean clients, so the ratio is the cost of emulation on top of plain message passing.
Figures are measurements of one run on one machine, never test assertions.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import sys
import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from commserver.bench.targets import Target, launch_commserver, launch_relay, wait_listening
from commserver.bench.workloads import (
    QUICK,
    Sizes,
    broadcast_fanout,
    idle_memory,
    latency,
    p2p_throughput,
    radio_broadcast,
    range_broadcast,
    tick_cost,
)


@dataclass
class Row:
    """One figure of the table: both targets, their ratio and the target it is held to."""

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
    rows.append(
        Row(
            "1 p2p throughput",
            "CPU us/delivery",
            server.notes["p2p_cpu_us"],
            relay.notes["p2p_cpu_us"],
        )
    )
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
    radio = await radio_broadcast(server, sizes)
    name = f"7 radio, {sizes.radio_robots} robots"
    rows.append(Row(name, "CPU us/copy", radio["cpu_us_per_copy"], None))
    rows.append(Row(name, "delivered share", radio["delivered_share"], None))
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
