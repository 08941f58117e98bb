"""Handshakes, resume, multicast, step markers and tick_ack ordering over TCP."""

from __future__ import annotations

import asyncio
import socket

import pytest

from commserver.client import EnvironmentClient, RobotClient
from commserver.exceptions import ServerReplyError
from commserver.protocol import robot as frames
from commserver.protocol.codec import pack
from commserver.protocol.framing import FrameDecoder, encode_frame
from commserver.server.robot import RobotSession
from tests.server.harness import WAIT, Sim, running, senders, until_marker


async def test_name_in_use_is_fatal(sim: Sim) -> None:
    await sim.robot("a")
    with pytest.raises(ServerReplyError) as info:
        await sim.robot("a")
    assert info.value.code == "name_in_use"


@pytest.mark.parametrize(
    ("name", "comm_type"), [("broadcast", 1), ("", 1), ("bad name", 1), ("x" * 65, 1), ("a", 8)]
)
async def test_bad_hello_is_fatal(sim: Sim, name: str, comm_type: int) -> None:
    with pytest.raises(ServerReplyError) as info:
        await sim.robot(name, comm_type)
    assert info.value.code == "bad_hello"


async def raw_exchange(port: int, data: bytes) -> list[bytes]:
    """Send raw bytes, read frames until the server closes."""
    reader, writer = await asyncio.open_connection("127.0.0.1", port)
    writer.write(data)
    await writer.drain()
    decoder = FrameDecoder()
    out: list[bytes] = []
    while chunk := await asyncio.wait_for(reader.read(65536), WAIT):
        decoder.receive_data(chunk)
        out += decoder.frames_received()
    writer.close()
    return out


async def test_first_frame_must_be_hello(sim: Sim) -> None:
    out = await raw_exchange(sim.server.ports["robot"], encode_frame(pack({"type": "bye"})))
    assert out == [
        encode_frame(
            pack(
                {
                    "type": "error",
                    "code": "hello_required",
                    "message": "the first frame must be hello",
                }
            )
        )[4:]
    ]


async def test_handshake_timeout_closes() -> None:
    async with running(handshake_timeout=0.2) as sim:
        out = await raw_exchange(sim.server.ports["control"], b"")
    assert b"handshake_timeout" in out[0]


async def test_second_environment_is_refused(sim: Sim) -> None:
    await sim.environment()
    with pytest.raises(ServerReplyError) as info:
        await sim.environment()
    assert info.value.code == "environment_busy"


async def test_tick_not_increasing_is_not_fatal_and_ignores_the_frame(sim: Sim) -> None:
    env = await sim.environment()
    await env.tick(3)
    with pytest.raises(ServerReplyError) as info:
        await env.tick(3, positions={"a": [1, 1]})
    assert (info.value.code, sim.server.core.geometry.position("a")) == (
        "tick_not_increasing",
        None,
    )
    assert (await env.tick(4)).tick == 4


async def test_environment_reconnect_continues_the_clock(sim: Sim) -> None:
    env = await sim.environment()
    await env.tick(7)
    await env.close()
    async with EnvironmentClient(port=sim.server.ports["environment"]) as again:
        assert (again.welcome.tick, (await again.tick(8)).tick) == (7, 8)


async def test_resume_gets_pending_copies(sim: Sim) -> None:
    a = await sim.robot("a")
    await sim.robot("b")
    await sim.disconnected("b")
    await a.send("b", "kept for you")
    await a.ping()
    async with RobotClient("b", port=sim.server.ports["robot"]) as again:
        event = await asyncio.wait_for(again.receive(), WAIT)
        assert (again.welcome.resumed, event.content) == (True, "kept for you")  # type: ignore[union-attr]


async def test_multicast_join_and_leave(sim: Sim) -> None:
    a = await sim.robot("a")
    b = await sim.robot("b")
    c = await sim.robot("c")
    await b.join("team")
    await c.join("team")
    await a.multicast("team", "one")
    first = await sim.step()
    await c.leave("team")
    await a.multicast("team", "two")
    second = await sim.step()
    assert [
        [(n, d.content, d.to, d.kind) for n, ds in got.items() for d in ds]
        for got in (first, second)
    ] == [
        [("b", "one", "team", "multicast"), ("c", "one", "team", "multicast")],
        [("b", "two", "team", "multicast")],
    ]


async def test_sender_is_the_connection_not_a_from_key(sim: Sim) -> None:
    a = await sim.robot("a")
    await sim.robot("b")
    await a.send_frame({"type": "send", "to": "b", "content": 1, "from": "zz", "sender": "zz"})
    got = await sim.step()
    assert senders(got["b"]) == ["a"]


async def test_bad_request_is_not_fatal(sim: Sim) -> None:
    a = await sim.robot("a")
    await sim.robot("b")
    await a.send_frame({"type": "send", "content": 1})
    with pytest.raises(ServerReplyError) as info:
        await asyncio.wait_for(a.receive(), WAIT)
    await a.send("b", "still here")
    got = await sim.step()
    assert (info.value.code, [d.content for d in got["b"]]) == ("invalid_message", ["still here"])


async def test_step_marker_follows_the_ticks_deliveries(sim: Sim) -> None:
    a = await sim.robot("a")
    b = await sim.robot("b")
    panel = await sim.control()
    await panel.set_delay(1)
    await a.send("b", "late")
    await a.ping()
    env = await sim.environment()
    await env.tick(1)
    events = [await asyncio.wait_for(b.receive(), WAIT) for _ in range(2)]
    assert [type(e).__name__ for e in events] == ["Deliver", "Tick"]


async def test_tick_ack_comes_after_deliveries_reached_the_robot(sim: Sim) -> None:
    a = await sim.robot("a")
    panel = await sim.control()
    await panel.set_delay(1)
    raw = socket.create_connection(("127.0.0.1", sim.server.ports["robot"]))
    raw.sendall(encode_frame(pack({"type": "hello", "name": "raw", "comm_type": 7})))
    welcome = await asyncio.wait_for(asyncio.to_thread(raw.recv, 65536), WAIT)
    assert b"welcome" in welcome
    for i in range(50):
        await a.send("raw", i)
    await a.ping()
    env = await sim.environment()
    ack = await env.tick(1)
    raw.setblocking(False)
    decoder = FrameDecoder()
    while True:  # everything already sits in raw's socket: no waiting
        try:
            decoder.receive_data(raw.recv(1 << 20))
        except BlockingIOError:
            break
    delivered = [f for f in decoder.frames_received() if b"deliver" in f]
    raw.close()
    assert (ack.delivered, len(delivered)) == (50, 50)


async def test_a_robot_may_iterate_deliveries(sim: Sim) -> None:
    a = await sim.robot("a")
    b = await sim.robot("b", step_markers=False)
    for i in range(3):
        await a.send("b", i)
    got = []
    async for event in b:
        assert isinstance(event, frames.Deliver)
        got.append(event.content)
        if len(got) == 3:
            break
    assert got == [0, 1, 2]


async def test_until_marker_sees_an_empty_tick(sim: Sim) -> None:
    b = await sim.robot("b")
    env = await sim.environment()
    await env.tick(1)
    assert await until_marker(b, 1) == []


async def test_internal_clock_ticks_while_no_environment_is_connected() -> None:
    async with running(clock=0.01) as sim:
        robot = await sim.robot("r")
        first = await until_marker(robot, 1)  # the server's own tick 1 reached the robot
        env = await sim.environment()
        owned = env.welcome.tick  # from here on the environment owns time
        ack = await env.tick(owned + 1)
        assert (first, ack.tick, sim.server.core.tick) == ([], owned + 1, owned + 1)


async def test_accepted_connections_use_tcp_keepalive(sim: Sim) -> None:
    await sim.robot("k")
    (session,) = sim.server.robots.values()
    assert isinstance(session, RobotSession)
    sock = session.writer.get_extra_info("socket")
    assert sock.getsockopt(socket.SOL_SOCKET, socket.SO_KEEPALIVE) == 1


@pytest.mark.parametrize(
    ("geometry", "code"),
    [
        ({"distances": [["a", "b", -1]]}, "invalid_args"),
        ({"positions": {"bad name": [0, 0]}}, "invalid_args"),
        ({"positions": {"a": [0, float("nan")]}}, "invalid_message"),
    ],
)
async def test_bad_geometry_ignores_the_whole_tick(sim: Sim, geometry: dict, code: str) -> None:  # type: ignore[type-arg]
    env = await sim.environment()
    with pytest.raises(ServerReplyError) as info:
        await env.tick(1, **geometry)
    assert (info.value.code, sim.server.core.tick) == (code, 0)
