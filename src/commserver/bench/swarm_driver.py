"""One driver process of the swarm workload: many lean robots on one event loop.

``python -P .../bench/swarm_driver.py PORT FIRST COUNT`` connects robots
``swarm<FIRST>`` .. ``swarm<FIRST+COUNT-1>``, says ``{"ready": ...}`` on stdout and then
obeys one command per stdin line, answering each with one JSON line:

- ``go T0 TICKS PERIOD``: every robot broadcasts one 64-byte content at ``T0 + k *
  PERIOD`` (``time.monotonic``, one clock for every process on Linux) for k < TICKS,
  then pings each robot and waits for every pong (its frames were all handled);
  answers ``{"sent": n, "late_ms": worst lateness of a round}``.
- ``count``: ``{"received": deliveries so far}``.
- ``quit``: closes every robot and exits.

The robots count frames without decoding them (the length prefix is enough), so a
driver costs little per delivery and the server is what is measured.
"""

from __future__ import annotations

import asyncio
import functools
import json
import sys
import time
from collections.abc import Mapping

from commserver.protocol.codec import pack
from commserver.protocol.framing import HEADER, encode_frame

PAYLOAD = b"x" * 64
BROADCAST = encode_frame(pack({"type": "send", "to": "broadcast", "content": PAYLOAD}))
PING = encode_frame(pack({"type": "ping"}))
PONG = pack({"type": "pong", "id": None})
WAIT_SECONDS = 120.0  # any single wait; a hang ends the driver with an error instead


class Robot(asyncio.Protocol):
    """A robot connection counting frames: deliveries, and pongs apart."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.frames = 0
        self.pongs = 0
        self.welcomed = asyncio.get_running_loop().create_future()
        self.changed = asyncio.Event()
        self.buffer = bytearray()
        self.transport: asyncio.Transport | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        assert isinstance(transport, asyncio.Transport)
        self.transport = transport
        transport.write(encode_frame(pack({"type": "hello", "name": self.name, "comm_type": 7})))

    def data_received(self, data: bytes) -> None:
        buf = self.buffer
        buf += data
        offset, end = 0, len(buf)
        while end - offset >= 4:
            (length,) = HEADER.unpack_from(buf, offset)
            if end - offset - 4 < length:
                break
            if length == len(PONG) and buf[offset + 4 : offset + 4 + length] == PONG:
                self.pongs += 1
            else:
                self.frames += 1
            offset += 4 + length
        del buf[:offset]
        if not self.welcomed.done() and self.frames:
            self.frames -= 1  # the welcome
            self.welcomed.set_result(None)
        self.changed.set()

    def connection_lost(self, exc: Exception | None) -> None:
        if not self.welcomed.done():
            self.welcomed.set_exception(ConnectionError(f"{self.name}: closed before welcome"))
        self.changed.set()

    async def wait_pongs(self, target: int) -> None:
        """Until ``target`` pongs have arrived."""
        while self.pongs < target:
            self.changed.clear()
            await self.changed.wait()


async def rounds(robots: list[Robot], t0: float, ticks: int, period: float) -> dict[str, float]:
    """The broadcasts on schedule, then a barrier; what was sent and how late."""
    late = 0.0
    for k in range(ticks):
        delay = t0 + k * period - time.monotonic()
        if delay > 0:
            await asyncio.sleep(delay)  # the schedule: a round is due at this time
        late = max(late, -delay)
        for robot in robots:
            assert robot.transport is not None
            robot.transport.write(BROADCAST)
    targets = [robot.pongs + 1 for robot in robots]
    for robot in robots:
        assert robot.transport is not None
        robot.transport.write(PING)
    async with asyncio.timeout(WAIT_SECONDS):
        for robot, target in zip(robots, targets, strict=True):
            await robot.wait_pongs(target)
    return {"sent": ticks * len(robots), "late_ms": late * 1000}


async def drive(port: int, first: int, count: int) -> None:
    """Connect, then obey stdin until ``quit``."""
    loop = asyncio.get_running_loop()
    robots = []
    for index in range(first, first + count):
        factory = functools.partial(Robot, f"swarm{index}")
        _, robot = await loop.create_connection(factory, "127.0.0.1", port)
        robots.append(robot)
    async with asyncio.timeout(WAIT_SECONDS):
        await asyncio.gather(*(robot.welcomed for robot in robots))
    reader = asyncio.StreamReader()
    await loop.connect_read_pipe(lambda: asyncio.StreamReaderProtocol(reader), sys.stdin)
    say({"ready": count})
    while line := (await reader.readline()).decode().split():
        if line[0] == "go":
            say(await rounds(robots, float(line[1]), int(line[2]), float(line[3])))
        elif line[0] == "count":
            say({"received": sum(robot.frames for robot in robots)})
        elif line[0] == "quit":
            break
        else:
            say({"error": f"unknown command {line[0]!r}"})
    for robot in robots:
        if robot.transport is not None:
            robot.transport.close()


def say(answer: Mapping[str, object]) -> None:
    """One JSON line on stdout."""
    sys.stdout.write(json.dumps(answer) + "\n")
    sys.stdout.flush()


if __name__ == "__main__":
    asyncio.run(drive(int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])))
