#!/usr/bin/env python3
"""Client instructions per round trip, C++ beside Python (callgrind), load-independent.

Each client runs under ``valgrind --tool=callgrind`` twice against one live server, with
LOW and HIGH round trips of one workload (``ping``, ``echo``: see scripts/bench_cpp.py);
the difference of the two totals over the difference of the counts is the client's
instructions per round trip, start-up and imports cancelled out.  Only the client
process is counted, not the server.  Needs a Release build of clients/cpp
(``--build DIR``: its round_trip program) and valgrind.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
from pathlib import Path

from commserver.adapters.server import LocalServer

PYTHON_CLIENT = r"""
import asyncio, sys
from commserver.client import RobotClient

async def main(count, mode, prefix):
    async with RobotClient(prefix + "-a") as a, RobotClient(prefix + "-b") as b:
        for i in range(count):
            if mode == "ping":
                await a.ping()
            else:
                await a.send(b.name, i)
                got = await b.receive()
                await b.send(a.name, got.content)
                await a.receive()

asyncio.run(main(int(sys.argv[1]), sys.argv[2], sys.argv[3]))
"""


def instructions(command: list[str], env: dict[str, str]) -> int:
    """The instructions callgrind counted for one run of ``command``."""
    done = subprocess.run(
        ["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", *command],
        capture_output=True, text=True, env=env, timeout=3600, check=True,
    )  # fmt: skip
    found = re.search(r"Collected : (\d+)", done.stderr)
    assert found is not None, done.stderr[-2000:]
    return int(found[1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--build", type=Path, required=True, help="a clients/cpp build directory")
    parser.add_argument("--low", type=int, default=500)
    parser.add_argument("--high", type=int, default=2500)
    args = parser.parse_args()
    low, high = args.low, args.high
    with LocalServer() as server:
        env = {**os.environ, "COMMSERVER_ROBOT_PORT": str(server.ports["robot"])}
        for mode in ("ping", "echo"):
            program = str(args.build / "round_trip")
            cpp = [instructions([program, mode, str(n), f"ic{mode}{n}"], env) for n in (low, high)]
            # round_trip does a tenth more round trips to warm up
            per_cpp = (cpp[1] - cpp[0]) / ((high + high // 10) - (low + low // 10))
            script = [sys.executable, "-c", PYTHON_CLIENT]
            py = [instructions([*script, str(n), mode, f"ip{mode}{n}"], env) for n in (low, high)]
            per_py = (py[1] - py[0]) / (high - low)
            print(f"{mode}: client instructions per round trip: C++ {per_cpp:,.0f}, "
                  f"Python {per_py:,.0f} ({per_py / per_cpp:.1f}x)", flush=True)  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
