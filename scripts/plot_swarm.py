#!/usr/bin/env python3
"""Draw the swarm's scaling curves from a real run: server CPU per copy against the
number of robots, and the tick's ack latency (p50, p99) against it, with the 100 ms
period that a tick must be acked within to keep real time.

Runs ``commserver bench --swarm`` (the sizes of ``--robots``, default 250, 500, 1000,
2000) and draws what it measured, or draws a run saved earlier with ``--from
swarm.json`` (``scripts/bench.py --swarm --json swarm.json``).  Writes
docs/swarm-scaling.png (``--out`` to change it); ``--quick`` runs the bench's quick
swarm (the test suite's mode).  Needs matplotlib: ``pip install 'commserver[plot]'``.

    python scripts/plot_swarm.py --from swarm.json
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import json
import os
from pathlib import Path
from typing import Any

import figures

from commserver.bench import swarm

OUT = Path(__file__).resolve().parent.parent / "docs" / "swarm-scaling.png"


def measure(quick: bool, robots: tuple[int, ...] | None) -> dict[str, Any]:
    """One swarm run, as ``bench --swarm --json`` saves it."""
    sizes = swarm.QUICK_SWARM if quick else swarm.SwarmSizes()
    if robots:
        sizes = dataclasses.replace(sizes, robots=robots)
    load = os.getloadavg()
    return {"load_before": load, "sizes": asyncio.run(swarm.run(sizes))}


def draw(document: dict[str, Any], out: Path) -> None:
    """Two panels from the run's sizes."""
    sizes = document["sizes"]
    n = [s["robots"] for s in sizes]
    plt = figures.pyplot()
    fig, (cpu, ack) = plt.subplots(1, 2, figsize=(10, 4))
    cpu.plot(n, [s["server_cpu_us_per_copy"] for s in sizes], "o-", label="per created copy")
    cpu.plot(
        n, [s["server_cpu_us_per_in_range_copy"] for s in sizes], "s-", label="per in-range copy"
    )
    cpu.set_xlabel("robots")
    cpu.set_ylabel("server CPU (µs)")
    cpu.set_title("server CPU per copy")
    cpu.legend()
    ack.plot(n, [s["tick_ack_ms_p50"] for s in sizes], "o-", label="p50")
    ack.plot(n, [s["tick_ack_ms_p99"] for s in sizes], "s-", label="p99")
    ack.axhline(100.0, color="grey", linestyle="--", label="period (100 ms)")
    for s in sizes:  # latency from sending a tick; whether it was sent on time is here
        held = f"held {s['ticks_held']}/{s['ticks']}" if "ticks" in s else "late"
        if s["real_time"] or "ticks" in s:
            ack.annotate(held, (s["robots"], s["tick_ack_ms_p99"]), textcoords="offset points",
                         xytext=(4, 4), fontsize=8)  # fmt: skip
    ack.set_yscale("log")
    ack.set_xlabel("robots")
    ack.set_ylabel("tick_ack latency (ms)")
    ack.set_title("tick ack latency, 10 Hz")
    ack.legend()
    load = document.get("load_before")
    if load:
        fig.suptitle(f"swarm at 10 Hz, ~20 neighbours each (load average {load[0]:.1f})")
    figures.save(fig, out)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the bench's quick swarm")
    parser.add_argument("--robots", help="comma-separated sizes (default 250,500,1000,2000)")
    parser.add_argument("--from", dest="source", type=Path, help="a saved --swarm --json run")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    if args.source:
        document = json.loads(args.source.read_text())
    else:
        robots = tuple(int(x) for x in args.robots.split(",")) if args.robots else None
        document = measure(args.quick, robots)
    draw(document, args.out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
