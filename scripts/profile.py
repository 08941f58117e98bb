#!/usr/bin/env python3
"""Profiles behind the performance work (figures quoted in the issue notes).

scripts/profile.py p2p     cProfile of a server process under the p2p workload:
                           the top functions by own time
scripts/profile.py tick    a 10,000-position tick decoded and applied in-process,
                           ms per tick with the default GC and with the serve tuning
"""

from __future__ import annotations

import asyncio
import gc
import pstats
import random
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from commserver.bench.targets import Target, launch_commserver, wait_listening
from commserver.bench.workloads import Sizes, p2p_throughput
from commserver.core import CommSystem
from commserver.protocol import environment
from commserver.protocol.codec import decode, pack


def launch_profiled(out: Path) -> Target:
    return launch_commserver("asyncio", ("-m", "cProfile", "-o", str(out)))


async def profile_p2p(out: Path) -> float:
    target = launch_profiled(out)
    assert target.control_port is not None
    await wait_listening(target.control_port)
    rate = await p2p_throughput(target, Sizes())
    target.process.send_signal(signal.SIGTERM)
    target.process.wait()
    return rate


def tick_times(tuned: bool, ticks: int = 10, robots: int = 10_000) -> list[float]:
    if tuned:
        gc.freeze()
        gc.set_threshold(100_000, 50, 100)
    rng = random.Random(1)
    system = CommSystem()
    heap = [{"a": [i]} for i in range(300_000)]  # a live heap, as in a busy server
    times = []
    for tick in range(1, ticks + 1):
        positions = {f"t{i}": [rng.uniform(0, 1000), rng.uniform(0, 1000)] for i in range(robots)}
        payload = pack({"type": "tick", "tick": tick, "positions": positions})
        start = time.perf_counter()
        frame = decode(environment.CLIENT_FRAMES, payload)
        system.update_geometry((), frame.positions)  # type: ignore[union-attr]
        times.append((time.perf_counter() - start) * 1000)
    del heap
    return times


def main() -> int:
    mode = sys.argv[1] if len(sys.argv) > 1 else "tick"
    if mode == "p2p":
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "server.prof"
            rate = asyncio.run(profile_p2p(out))
            print(f"p2p under cProfile: {rate:.0f} deliveries/s")
            pstats.Stats(str(out)).sort_stats("tottime").print_stats(15)
    elif mode == "tick":
        for tuned in (False, True):
            if tuned:
                # in a fresh process, so the first run's heap does not count here
                subprocess.run([sys.executable, __file__, "tick-tuned"], check=True)
            else:
                t = tick_times(False)
                print(f"default GC: median {statistics.median(t):.1f} ms, max {max(t):.1f} ms")
    elif mode == "tick-tuned":
        t = tick_times(True)
        print(f"serve's GC tuning: median {statistics.median(t):.1f} ms, max {max(t):.1f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
