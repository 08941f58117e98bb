"""Lean clients: robots that count frames without decoding them, and control helpers."""

from __future__ import annotations

import asyncio
import itertools
import time
from typing import Any

import msgpack

from commserver.bench.targets import Target
from commserver.protocol.codec import pack
from commserver.protocol.framing import HEADER, encode_frame

WAIT_SECONDS = 60.0  # any single wait in a workload; a hang fails the run instead


class Counting:
    """A receiver that counts what arrived and lets a workload wait for a count."""

    def __init__(self) -> None:
        self.count = 0
        self.changed = asyncio.Event()

    async def wait_count(self, target: int) -> None:
        """Until ``target`` have been received."""
        async with asyncio.timeout(WAIT_SECONDS):
            while self.count < target:
                self.changed.clear()
                await self.changed.wait()


class Peer(Counting):
    """A robot connection that counts frames without decoding them (unless asked)."""

    def __init__(self, name: str, decode: bool = False) -> None:
        super().__init__()
        self.name = name
        self.decode = decode
        self.pongs = 0
        self.latencies: list[float] = []
        self._buffer = bytearray()

    async def connect(self, port: int) -> Peer:
        """hello (both targets accept commserver's hello) and wait for welcome."""
        self.reader, self.writer = await asyncio.open_connection("127.0.0.1", port)
        self.writer.write(encode_frame(pack({"type": "hello", "name": self.name, "comm_type": 7})))
        await self.reader.read(65536)  # the welcome frame
        self.task = asyncio.create_task(self._read())
        return self

    async def _read(self) -> None:
        with_latency = self.decode
        while data := await self.reader.read(1 << 18):
            buf = self._buffer
            buf += data
            offset = 0
            while len(buf) - offset >= 4:
                (length,) = HEADER.unpack_from(buf, offset)
                if len(buf) - offset - 4 < length:
                    break
                if length == PONG_SIZE and buf[offset + 4 : offset + 4 + length] == PONG_PAYLOAD:
                    self.pongs += 1
                if with_latency:
                    frame = msgpack.unpackb(bytes(buf[offset + 4 : offset + 4 + length]))
                    if frame.get("type") in ("deliver", "send"):
                        self.latencies.append(time.perf_counter() - frame["content"][0])
                offset += 4 + length
                self.count += 1
            del buf[:offset]
            self.changed.set()

    def send(self, frames: bytes) -> None:
        """Queue raw frames."""
        self.writer.write(frames)

    async def close(self) -> None:
        """Close and stop reading."""
        self.writer.close()
        self.task.cancel()


async def peers(port: int, names: list[str], decode: bool = False) -> list[Peer]:
    """Connect many peers."""
    return [await Peer(n, decode).connect(port) for n in names]


async def control(target: Target, op: str, **args: Any) -> Any:
    """One control op on commserver."""
    return (await control_many(target, [(op, args)]))[0]


async def control_many(target: Target, requests: list[tuple[str, dict[str, Any]]]) -> list[Any]:
    """Several control ops on one connection; their results."""
    assert target.control_port is not None
    reader, writer = await asyncio.open_connection("127.0.0.1", target.control_port)
    writer.write(
        encode_frame(pack({"type": "hello"}))
        + b"".join(
            encode_frame(pack({"type": "request", "id": i, "op": op, "args": args}))
            for i, (op, args) in enumerate(requests)
        )
    )
    frames = await read_frames(reader, 1 + len(requests))
    writer.close()
    return [frame.get("result") for frame in frames[1:]]


async def read_frames(reader: asyncio.StreamReader, count: int) -> list[dict[str, Any]]:
    """Read exactly ``count`` frames."""
    out = []
    for _ in range(count):
        (length,) = HEADER.unpack(await reader.readexactly(4))
        out.append(msgpack.unpackb(await reader.readexactly(length)))
    return out


def send_frame(to: str, content: Any) -> bytes:
    return encode_frame(pack({"type": "send", "to": to, "content": content}))


PAYLOAD = b"x" * 64
PONG_PAYLOAD = pack({"type": "pong", "id": None})
PONG_SIZE = len(PONG_PAYLOAD)


# --- workloads --------------------------------------------------------------------


async def barrier(robots: list[Peer]) -> None:
    """Every robot's earlier frames were handled: ping each, wait for its pong."""
    targets = [r.pongs + 1 for r in robots]
    ping = encode_frame(pack({"type": "ping"}))
    for robot in robots:
        robot.send(ping)
    for robot, target in zip(robots, targets, strict=True):
        async with asyncio.timeout(WAIT_SECONDS):
            while robot.pongs < target:
                robot.changed.clear()
                await robot.changed.wait()


_ticks = itertools.count(1)  # one environment clock across every workload of a run


_environments: dict[int, tuple[asyncio.StreamReader, asyncio.StreamWriter]] = {}


async def environment(target: Target) -> tuple[asyncio.StreamReader, asyncio.StreamWriter]:
    """The one environment connection of a target, opened once (the server takes one
    environment at a time; reconnecting per tick would race its disconnect)."""
    assert target.environment_port is not None
    if target.environment_port not in _environments:
        reader, writer = await asyncio.open_connection("127.0.0.1", target.environment_port)
        writer.write(encode_frame(pack({"type": "hello"})))
        await read_frames(reader, 1)
        _environments[target.environment_port] = (reader, writer)
    return _environments[target.environment_port]


def forget_environment(target: Target) -> None:
    """Close a stopped target's environment connection (a later server may get its port)."""
    held = _environments.pop(target.environment_port or -1, None)
    if held is not None:
        held[1].close()


async def push_tick(target: Target, positions: dict[str, list[float]]) -> float:
    """One tick frame with positions; seconds until its tick_ack."""
    reader, writer = await environment(target)
    frame = encode_frame(pack({"type": "tick", "tick": next(_ticks), "positions": positions}))
    start = time.perf_counter()
    writer.write(frame)
    await read_frames(reader, 1)
    return time.perf_counter() - start


async def windowed(sender: Peer, receiver: Counting, name: str, total: int, window: int) -> None:
    """Stream ``total`` p2p copies to ``name``, at most ``window`` in flight, until every
    one has arrived at ``receiver``."""
    frame = send_frame(name, PAYLOAD)
    sent = 0
    while sent < total:
        room = min(window - (sent - receiver.count), total - sent)
        if room > 0:
            sender.send(frame * room)
            sent += room
            await sender.writer.drain()
        else:
            await receiver.wait_count(sent - window // 2)
    await receiver.wait_count(total)
