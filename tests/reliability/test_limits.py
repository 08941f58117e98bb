"""Every configured limit gives the client a clear code and is counted in stats."""

from __future__ import annotations

import asyncio
import socket

import pytest

from commserver.client import RobotClient
from commserver.exceptions import ServerReplyError
from commserver.protocol.codec import pack
from commserver.protocol.framing import HEADER, encode_frame
from tests.server.harness import WAIT, running


async def test_frame_too_large_is_refused_and_counted() -> None:
    async with running(max_frame_bytes=1000) as sim:
        a = await sim.robot("a")
        await a.send("b", "x" * 2000)
        with pytest.raises(ServerReplyError) as info:
            await a.receive()
        assert (info.value.code, sim.server.counters["errors.frame_too_large"]) == (
            "frame_too_large",
            1,
        )


async def test_max_robots_gives_server_full() -> None:
    async with running(max_robots=2) as sim:
        await sim.robot("a")
        await sim.robot("b")
        with pytest.raises(ServerReplyError) as info:
            await sim.robot("c")
        assert (info.value.code, sim.server.counters["errors.server_full"]) == ("server_full", 1)


async def test_max_connections_per_endpoint_gives_server_full() -> None:
    async with running(max_connections=1) as sim:
        await sim.control()
        with pytest.raises(ServerReplyError) as info:
            await sim.control()
        assert (info.value.code, sim.server.counters["connections.refused_server_full"]) == (
            "server_full",
            1,
        )


async def test_rate_limit_refuses_and_counts() -> None:
    async with running(rate_limit=0.001, rate_burst=3) as sim:
        a = await sim.robot("a", step_markers=False)
        await sim.robot("b", step_markers=False)
        for i in range(5):
            await a.send("b", i)
        codes = []
        for _ in range(2):
            with pytest.raises(ServerReplyError) as info:
                await asyncio.wait_for(a.receive(), WAIT)
            codes.append(info.value.code)
        stats = await (await sim.control()).stats()
        assert (
            codes,
            stats["messages"]["accepted"],
            stats["server"]["counters"]["messages.rate_limited"],
        ) == (["rate_limited", "rate_limited"], 3, 2)


async def test_too_many_groups() -> None:
    async with running(max_groups_per_robot=1) as sim:
        a = await sim.robot("a")
        await a.join("g1")
        with pytest.raises(ServerReplyError) as info:
            await a.join("g2")
        assert info.value.code == "too_many_groups"


async def test_name_longer_than_the_limit_is_a_bad_hello() -> None:
    async with running(max_name_length=8) as sim:
        with pytest.raises(ServerReplyError) as info:
            await sim.robot("n" * 9)
        assert "1 to 8 characters" in info.value.server_message


async def test_queue_limit_is_counted_as_queue_full() -> None:
    async with running(queue_limit=3) as sim:
        a = await sim.robot("a")
        b = await sim.robot("b")
        panel = await sim.control()
        await panel.set_delay(5)
        for i in range(5):
            await a.send("b", i)
        await a.ping()
        stats = await panel.stats()
        assert (stats["copies"]["dropped"], b.name) == ({"queue_full": 2}, "b")


@pytest.mark.parametrize(
    "partial",
    [HEADER.pack(100) + b"half", HEADER.pack(100), b"\x00\x00"],
    ids=["part-of-body", "header-only", "part-of-header"],
)
async def test_half_sent_frame_times_out(partial: bytes) -> None:
    async with running(frame_timeout=0.3) as sim:
        reader, writer = await asyncio.open_connection("127.0.0.1", sim.server.ports["robot"])
        writer.write(encode_frame(pack({"type": "hello", "name": "h", "comm_type": 7})))
        writer.write(partial)
        data = await asyncio.wait_for(reader.read(), WAIT)  # until the server closes
        writer.close()
        assert b"frame_timeout" in data


async def test_vanishing_mid_frame_keeps_the_record_for_resume() -> None:
    async with running() as sim:
        raw = socket.create_connection(("127.0.0.1", sim.server.ports["robot"]))
        raw.sendall(encode_frame(pack({"type": "hello", "name": "v", "comm_type": 7})))
        await asyncio.wait_for(asyncio.to_thread(raw.recv, 1000), WAIT)
        raw.sendall(HEADER.pack(50) + b"par")
        raw.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, b"\x01\x00\x00\x00\x00\x00\x00\x00")
        raw.close()  # linger 0: a reset, mid-frame
        panel = await sim.control()
        while (await panel.get_robot("v"))["connected"]:
            pass  # acknowledged round trips until the server saw the reset
        async with RobotClient("v", port=sim.server.ports["robot"]) as again:
            assert again.welcome.resumed is True
