"""Closing a connection from the server's side (issue 18 finding 3, issue 9 item 2).

A kicked robot that is still sending raced its reader: asyncio logged ``feed_data
after feed_eof`` from ``data_received``, the ``removed`` frame was lost, and a
``pong`` could follow it.  After the fatal frame nothing else may be sent, the frame
must reach a peer that reads, and no traceback may appear.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import socket
from typing import Any

import msgpack
import pytest

from commserver.protocol.codec import pack
from commserver.protocol.framing import FrameDecoder, encode_frame
from commserver.server import CommServer
from tests.server.harness import WAIT, running

TRIES = 10  # the race showed in 8 of 10 tries before the fix
WINDOW = 64  # pings in flight at most: a steady stream, not megabytes for the close to drain


async def pinging_robot(port: int, name: str) -> tuple[asyncio.Task[None], list[dict[str, Any]]]:
    """A robot that streams pings and records every frame it reads; returns once the
    stream is going (2 * WINDOW answers read)."""
    reader, writer = await asyncio.open_connection("127.0.0.1", port)
    writer.write(encode_frame(pack({"type": "hello", "name": name, "comm_type": 7})))
    frames: list[dict[str, Any]] = []
    welcomed, answered, streaming = asyncio.Event(), asyncio.Event(), asyncio.Event()

    async def read() -> None:
        decoder = FrameDecoder(1 << 20)
        while data := await reader.read(65536):
            decoder.receive_data(data)
            for payload in decoder.frames_received():
                frames.append(msgpack.unpackb(payload))
                welcomed.set()
                answered.set()
                if len(frames) >= 2 * WINDOW:
                    streaming.set()

    async def ping() -> None:
        with contextlib.suppress(ConnectionError):
            for i in range(10**9):
                while i - len(frames) >= WINDOW:
                    answered.clear()
                    await answered.wait()
                writer.write(encode_frame(pack({"type": "ping", "id": i})))
                await writer.drain()

    async def run() -> None:
        reading = asyncio.create_task(read())
        await welcomed.wait()
        pinging = asyncio.create_task(ping())
        with contextlib.suppress(ConnectionError):
            await reading
        pinging.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await pinging
        writer.close()

    task = asyncio.create_task(run())
    async with asyncio.timeout(WAIT):
        await streaming.wait()
    return task, frames


def assert_last_is(frames: list[dict[str, Any]], code: str) -> None:
    assert frames, "nothing was received"
    assert frames[-1].get("type") == "error", frames[-3:]
    assert frames[-1]["code"] == code
    assert sum(f.get("type") == "error" for f in frames) == 1  # and nothing after it


async def kick_while_pinging(server: CommServer, name: str, kick: Any) -> list[dict[str, Any]]:
    task, frames = await pinging_robot(server.ports["robot"], name)
    await kick()
    async with asyncio.timeout(WAIT):
        await task
    return frames


async def test_removing_a_robot_that_is_sending(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.ERROR, logger="asyncio")
    async with running() as sim:
        panel = await sim.control()
        for i in range(TRIES):
            frames = await kick_while_pinging(
                sim.server, f"r{i}", lambda i=i: panel.request("remove_robot", name=f"r{i}")
            )
            assert_last_is(frames, "removed")
        assert sim.server.counters["errors.internal_error"] == 0
    assert [r.getMessage() for r in caplog.records if r.name == "asyncio"] == []


async def test_shutting_down_while_a_robot_is_sending(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.ERROR, logger="asyncio")
    for _ in range(3):
        async with running() as sim:
            frames = await kick_while_pinging(sim.server, "r", sim.server.close)
            assert_last_is(frames, "shutting_down")
    assert [r.getMessage() for r in caplog.records if r.name == "asyncio"] == []


# --- issue 9 item 2: a stale slow-consumer timer ---------------------------------
GRACE = 1.5  # seconds; the margins below are fractions of it, far above loop latency
CONTENT = "z" * 60_000  # the kernel's buffers (megabytes) fill in a few hundred sends


class ControlledReader:
    """A robot whose reading the test switches on and off (a small receive buffer)."""

    def __init__(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self.reader, self.writer = reader, writer
        self.decoder = FrameDecoder(1 << 20)
        self.delivered = 0

    async def read_deliveries(self, total: int) -> None:
        """Read until ``total`` deliveries in all have arrived."""
        while self.delivered < total:
            data = await self.reader.read(65536)
            assert data, "the server closed the connection"
            self.decoder.receive_data(data)
            for payload in self.decoder.frames_received():
                self.delivered += msgpack.unpackb(payload)["type"] == "deliver"


async def flood_until_episode(sim_server: CommServer, sender: Any, episode: int) -> int:
    """Send to 'slow' until its outbox refuses (episode ``episode`` starts); return sent."""
    counters, sent = sim_server.counters, 0
    async with asyncio.timeout(WAIT):
        while counters["connections.slow_consumer_episodes"] < episode:
            await sender.send("slow", CONTENT)
            sent += 1
    return sent


async def test_a_timer_from_an_earlier_episode_does_not_cut_a_fresh_grace() -> None:
    config: dict[str, Any] = {
        "slow_consumer": "disconnect",
        "slow_consumer_grace": GRACE,
        "max_outbox_frames": 4,
        "max_outbox_bytes": 8192,
    }
    async with running(**config) as sim:
        loop = asyncio.get_running_loop()
        sender = await sim.robot("sender", step_markers=False)
        sock = socket.socket()
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        sock.connect(("127.0.0.1", sim.server.ports["robot"]))
        reader, writer = await asyncio.open_connection(sock=sock)
        writer.write(encode_frame(pack({"type": "hello", "name": "slow", "comm_type": 7})))
        slow = ControlledReader(reader, writer)
        panel = await sim.control()
        async with asyncio.timeout(WAIT):
            while not await panel.is_robot_exist("slow"):
                pass  # acknowledged round trips until it is registered
        sent = await flood_until_episode(sim.server, sender, 1)
        await asyncio.sleep(GRACE * 0.3)  # the first episode lasts a while
        async with asyncio.timeout(WAIT):
            await slow.read_deliveries(sent)  # then the robot catches up: the episode ends
        sent += await flood_until_episode(sim.server, sender, 2)
        second = loop.time()  # within milliseconds after the second episode's arming
        async with asyncio.timeout(WAIT):
            while not sim.server.counters["connections.slow_consumer_closed"]:
                await sender.send("slow", CONTENT)  # copies keep waiting for it
                await asyncio.sleep(0.01)  # a paced sender, bounded by the timeout
        # A stale timer from the first episode fires at first + GRACE, which is
        # second + GRACE - (second - first): early by the 0.45 s or more the first
        # episode and the catching up took.  The second episode's own timer fires a
        # whole GRACE after it was armed (0.85: room for the loop's latency).
        assert loop.time() - second > GRACE * 0.85
        writer.close()
