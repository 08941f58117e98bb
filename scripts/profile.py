#!/usr/bin/env python3
"""Profiles behind the performance work (figures quoted in the issue notes).

scripts/profile.py p2p     cProfile of a server process under the p2p workload:
                           the top functions by own time
scripts/profile.py tick    a 10,000-position tick decoded and applied in-process,
                           CPU ms per tick (process time: on a loaded machine wall
                           time also counts the waits) with the default GC and with
                           the serve tuning
scripts/profile.py client  CPU per delivery of RobotClient's receive path (read loop,
                           decode, receive()) against the bench's lean peer's count
                           loop, in-process on the same bytes: no server, no socket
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
from typing import Any

from commserver.bench.targets import Target, launch_commserver, wait_listening
from commserver.bench.workloads import Sizes, p2p_throughput
from commserver.core import CommSystem
from commserver.protocol import environment
from commserver.protocol.codec import pack
from commserver.protocol.framing import HEADER, encode_frame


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


def decode_env(payload: bytes) -> Any:
    """An environment frame decoded as this build's server does (msgspec in one pass,
    or, with PYTHONPATH at a build before it, pydantic after the untyped unpack)."""
    frames: Any = environment.CLIENT_FRAMES
    if callable(frames):
        return frames(payload)
    from commserver.protocol.codec import decode

    return decode(frames, payload)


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
        start = time.process_time()
        frame = decode_env(payload)
        system.update_geometry((), frame.positions)
        times.append((time.process_time() - start) * 1000)
    del heap
    return times


def deliver_stream(count: int) -> bytes:
    """``count`` deliver frames, as a server writes them for workload 1."""
    frame = {"type": "deliver", "kind": "p2p", "from": "s0", "to": "r0", "content": b"x" * 64}
    return b"".join(
        encode_frame(pack({**frame, "sent_tick": 0, "received_tick": 0})) for _ in range(count)
    )


async def client_seconds(data: bytes, count: int) -> float:
    """RobotClient: its read loop fed ``data``, a consumer awaiting every delivery."""
    from commserver.client import RobotClient

    client = RobotClient("r0")
    reader = asyncio.StreamReader(limit=len(data) + 1)
    start = time.process_time()
    task = asyncio.create_task(client._read_loop(reader))
    for offset in range(0, len(data), 1 << 16):  # in reads the size the client asks for
        reader.feed_data(data[offset : offset + (1 << 16)])
    reader.feed_eof()
    for _ in range(count):
        await client.receive()
    elapsed = time.process_time() - start
    await task
    return elapsed


def lean_seconds(data: bytes, count: int) -> float:
    """The bench's lean peer: count frames by their length prefixes, decode nothing."""
    start, seen, buf = time.process_time(), 0, bytearray()
    for offset in range(0, len(data), 1 << 16):
        buf += data[offset : offset + (1 << 16)]
        at = 0
        while len(buf) - at >= 4:
            (length,) = HEADER.unpack_from(buf, at)
            if len(buf) - at - 4 < length:
                break
            at += 4 + length
            seen += 1
        del buf[:at]
    assert seen == count
    return time.process_time() - start


def client_figures(count: int = 100_000, runs: int = 7) -> None:
    data = deliver_stream(count)
    robot = min(asyncio.run(client_seconds(data, count)) for _ in range(runs))
    lean = min(lean_seconds(data, count) for _ in range(runs))
    print(
        f"RobotClient {robot * 1e6 / count:.2f} us/delivery ({count / robot:,.0f}/s), "
        f"lean peer {lean * 1e6 / count:.2f} us/delivery ({count / lean:,.0f}/s); "
        f"best of {runs} runs of {count:,}"
    )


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
                print(f"default GC: median {statistics.median(t):.1f} CPU ms, max {max(t):.1f}")
    elif mode == "client":
        client_figures()
    elif mode == "tick-tuned":
        t = tick_times(True)
        print(f"serve's GC tuning: median {statistics.median(t):.1f} CPU ms, max {max(t):.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
