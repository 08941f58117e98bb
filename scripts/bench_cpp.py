#!/usr/bin/env python3
"""Round-trip time of the C++ client beside the Python client, same workload, one run.

Builds clients/cpp (Release) unless ``--build DIR`` holds a build, starts one
``commserver serve``, then alternates blocks: the C++ ``round_trip`` program, then the
Python RobotClient, each doing COUNT round trips of each workload:

- ``ping``: one robot's ping -> pong;
- ``echo``: robot A sends to B, B reads it and sends it back, A reads it (two messages
  through the server, delay 0).

Blocks alternate so both clients see the same machine load; each block reports its
median, and the table gives the median of the block medians with their range.  The
machine is shared: read the figures as medians over many round trips, not best cases.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from commserver.adapters.server import LocalServer
from commserver.client import RobotClient

ROOT = Path(__file__).resolve().parents[1]


def build(out: Path) -> Path:
    """clients/cpp built with -O2; the round_trip program's path."""
    flags = ["-DCMAKE_BUILD_TYPE=Release", "-DCOMMSERVER_BUILD_TESTS=OFF"]
    subprocess.run(["cmake", "-S", ROOT / "clients" / "cpp", "-B", out, *flags], check=True,
                   capture_output=True)  # fmt: skip
    subprocess.run(["cmake", "--build", out, "--target", "round_trip", "--parallel", "2"],
                   check=True, capture_output=True)  # fmt: skip
    return out / "round_trip"


def cpp_block(program: Path, mode: str, count: int, prefix: str, env: dict[str, str]) -> float:
    """The C++ program's median round trip in microseconds."""
    out = subprocess.run([program, mode, str(count), prefix], check=True, capture_output=True,
                         text=True, env=env).stdout.split()  # fmt: skip
    return float(out[out.index("median_us") + 1])


async def python_block(mode: str, count: int, prefix: str, port: int) -> float:
    """The Python client's median round trip in microseconds (the default asyncio loop)."""
    samples = []
    async with (
        RobotClient(f"{prefix}-a", port=port) as a,
        RobotClient(f"{prefix}-b", port=port) as b,
    ):
        for i in range(count + count // 10):  # the first tenth warms up
            start = time.perf_counter()
            if mode == "ping":
                await a.ping()
            else:
                await a.send(b.name, i)
                got = await b.receive()
                await b.send(a.name, got.content)  # type: ignore[union-attr]
                await a.receive()
            if i >= count // 10:
                samples.append((time.perf_counter() - start) * 1e6)
    return statistics.median(samples)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=2000, help="round trips per block")
    parser.add_argument("--blocks", type=int, default=5, help="alternating blocks per client")
    parser.add_argument("--build", type=Path, help="an existing clients/cpp build directory")
    args = parser.parse_args()
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        program = (args.build / "round_trip") if args.build else build(Path(tmp))
        with LocalServer() as server:
            env = {**os.environ, "COMMSERVER_ROBOT_PORT": str(server.ports["robot"])}
            rows = []
            for mode in ("ping", "echo"):
                cpp, python = [], []
                for block in range(args.blocks):
                    cpp.append(cpp_block(program, mode, args.count, f"c{mode}{block}", env))
                    python.append(asyncio.run(python_block(mode, args.count, f"p{mode}{block}",
                                                           server.ports["robot"])))  # fmt: skip
                rows.append((mode, cpp, python))
    print(f"load average before the run: {load:.2f}, after: {os.getloadavg()[0]:.2f}")
    print(f"{args.blocks} alternating blocks x {args.count} round trips per client and workload")
    print(f"{'workload':<8} {'C++ median us (range)':<26} {'Python median us (range)':<26} ratio")
    for mode, cpp, python in rows:
        c, p = statistics.median(cpp), statistics.median(python)
        print(f"{mode:<8} {c:>7.1f} ({min(cpp):.1f}-{max(cpp):.1f}){'':<8} "
              f"{p:>7.1f} ({min(python):.1f}-{max(python):.1f}){'':<8} {p / c:.2f}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
