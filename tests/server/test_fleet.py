"""commserver fleet: hand-over to the owning worker, the registry, a lost worker, shutdown."""

from __future__ import annotations

import asyncio
import dataclasses
import json
import os
import signal
import socket
import sys
from collections.abc import AsyncIterator
from pathlib import Path

import aiohttp
import pytest
from structlog.testing import capture_logs

from commserver.client import ControlClient, EnvironmentClient, RobotClient
from commserver.exceptions import ListenError, ServerReplyError
from commserver.protocol.codec import pack, unpack
from commserver.protocol.framing import FrameDecoder, encode_frame
from commserver.server import fleet as fleet_module
from commserver.server.fleet import Fleet
from tests.flags import EPHEMERAL_NO_HTTP
from tests.server.harness import WAIT, make_config

START_WAIT = 100.0  # seconds: fresh interpreters importing the package on a loaded box


@pytest.fixture
async def fleet() -> AsyncIterator[Fleet]:
    front = Fleet(make_config(), procs=2)
    await asyncio.wait_for(front.start(), START_WAIT)
    try:
        yield front
    finally:
        await front.close()


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


async def test_worlds_are_placed_and_connections_reach_their_worker(fleet: Fleet) -> None:
    ports = fleet.ports
    async with ControlClient(port=ports["control"]) as panel:
        made = [await panel.request("create_world", name=f"w{i}", seed=i) for i in range(3)]
        assert [m["worker"] for m in made] == [1, 0, 1]  # least loaded; default is on 0
        listed = {w["name"]: w["worker"] for w in (await panel.request("list_worlds"))["worlds"]}
        assert listed == {"default": 0, "w0": 1, "w1": 0, "w2": 1}
    async with (
        RobotClient("a", port=ports["robot"], world="w0", step_markers=True) as a,
        RobotClient("b", port=ports["robot"], world="w0", step_markers=True) as b,
        EnvironmentClient(port=ports["environment"], world="w0") as env,
        ControlClient(port=ports["control"], world="w0") as panel0,
    ):
        await a.send("b", b"hi")
        await asyncio.wait_for(a.ping(), WAIT)
        await asyncio.wait_for(env.tick(1), WAIT)
        got = await asyncio.wait_for(b.until_tick(1), WAIT)
        assert [(d.from_, d.content) for d in got] == [("a", b"hi")]
        assert await panel0.request("list_robots") == ["a", "b"]  # w0's worker answers
    with pytest.raises(ServerReplyError) as info:
        await RobotClient("a", port=ports["robot"], world="nowhere").connect()
    assert info.value.code == "unknown_world"


async def test_a_killed_worker_is_reported_and_its_worlds_marked_lost(fleet: Fleet) -> None:
    ports = fleet.ports
    async with ControlClient(port=ports["control"]) as panel:
        await panel.request("create_world", name="doomed")  # on worker 1
        victim = fleet.workers[1].process
        os.kill(victim.pid, signal.SIGKILL)
        await asyncio.wait_for(victim.wait(), WAIT)

        async def marked() -> bool:
            worlds = (await panel.request("list_worlds"))["worlds"]
            return {"name": "doomed", "worker": 1, "lost": True} in worlds

        async with asyncio.timeout(WAIT):
            while not await marked():
                pass  # each round trip is an acknowledged request, not a sleep
        with pytest.raises(ServerReplyError) as info:
            await RobotClient("a", port=ports["robot"], world="doomed").connect()
        assert info.value.code == "world_lost"
        # The other worker keeps serving its worlds.
        assert (await panel.request("create_world", name="fresh"))["worker"] == 0


async def test_clean_shutdown_leaves_no_process_behind() -> None:
    front = Fleet(dataclasses.replace(make_config(), shutdown_timeout=2.0), procs=2)
    await asyncio.wait_for(front.start(), START_WAIT)
    pids = [w.process.pid for w in front.workers]
    robot = RobotClient("a", port=front.ports["robot"])
    await robot.connect()
    assert all(alive(pid) for pid in pids)
    await asyncio.wait_for(front.close(), START_WAIT)
    assert [w.process.returncode for w in front.workers] == [0, 0]  # exited, not killed
    assert not any(alive(pid) for pid in pids)
    with pytest.raises(ServerReplyError) as info:
        await asyncio.wait_for(robot.until_tick(10**9), WAIT)
    assert info.value.code == "shutting_down"
    await robot.close()


async def test_the_front_consumes_only_the_hello(fleet: Fleet) -> None:
    # hello and a ping in one write: the front reads the hello's bytes exactly, so
    # the ping reaches the worker through the socket itself.
    reader, writer = await asyncio.open_connection("127.0.0.1", fleet.ports["robot"])
    hello = {"type": "hello", "name": "raw", "comm_type": 7}
    writer.write(encode_frame(pack(hello)) + encode_frame(pack({"type": "ping", "id": 5})))
    decoder = FrameDecoder()
    frames: list[dict[str, object]] = []
    async with asyncio.timeout(WAIT):
        while len(frames) < 2:
            decoder.receive_data(await reader.read(65536))
            frames += [unpack(f) for f in decoder.frames_received()]
    writer.close()
    assert [f["type"] for f in frames] == ["welcome", "pong"]
    assert frames[1]["id"] == 5


@pytest.mark.timeout(300)  # three interpreters start and stop; the suite ran at load 14
async def test_fleet_command_stops_every_worker_on_sigterm() -> None:
    process = await asyncio.create_subprocess_exec(
        sys.executable,
        "-m",
        "commserver",
        "fleet",
        "--procs",
        "2",
        *EPHEMERAL_NO_HTTP,
        "--log-format",
        "json",
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.PIPE,
    )
    assert process.stderr is not None  # structlog writes to stderr
    workers: list[int] = []
    async with asyncio.timeout(START_WAIT):
        while True:
            event = json.loads(await process.stderr.readline())
            if event["event"] == "worker_started":
                workers.append(event["pid"])
            if event["event"] == "listening" and event["endpoint"] == "control":
                break
    assert len(workers) == 2
    assert all(alive(pid) for pid in workers)
    process.send_signal(signal.SIGTERM)
    await asyncio.wait_for(process.communicate(), START_WAIT)
    assert process.returncode == 0
    assert not any(alive(pid) for pid in workers)


async def test_creating_a_world_logs_which_worker_owns_it(fleet: Fleet) -> None:
    async with ControlClient(port=fleet.ports["control"]) as panel:
        with capture_logs() as logs:
            await panel.request("create_world", name="w0")
            await panel.request("create_world", name="w1")
    placed = [(e["world"], e["worker"]) for e in logs if e["event"] == "world_placed"]
    assert placed == [("w0", 1), ("w1", 0)]  # default is on 0, so w0 goes to 1


async def test_worker_0_serves_the_http_face_for_the_fleet() -> None:
    # The front binds the HTTP port (so a port in use fails before any worker starts)
    # and worker 0 serves it; a world op there is answered across the fleet.
    front = Fleet(make_config(http_port=0), procs=2)
    await asyncio.wait_for(front.start(), START_WAIT)
    try:
        async with ControlClient(port=front.ports["control"]) as panel:
            await panel.request("create_world", name="far")  # on worker 1
        url = f"http://127.0.0.1:{front.ports['http']}"
        async with aiohttp.ClientSession(url) as session:
            async with session.post("/api/ops/list_worlds") as response:
                answer = await response.json()
            async with session.get("/api/system") as system:
                assert system.status == 200
    finally:
        await asyncio.wait_for(front.close(), START_WAIT)
    listed = {w["name"]: w["worker"] for w in answer["result"]["worlds"]}
    assert listed == {"default": 0, "far": 1}


async def test_the_fleets_http_face_is_bounded_as_serves_is() -> None:
    # Worker 0 serves HTTP on the socket the front bound: an idle connection must be
    # closed after the handshake timeout there too (a plain SockSite kept it an hour).
    front = Fleet(make_config(http_port=0, handshake_timeout=1.0), procs=2)
    await asyncio.wait_for(front.start(), START_WAIT)
    try:
        reader, writer = await asyncio.open_connection("127.0.0.1", front.ports["http"])
        try:
            assert await asyncio.wait_for(reader.read(), WAIT) == b""  # closed by the server
        finally:
            writer.close()
    finally:
        await asyncio.wait_for(front.close(), START_WAIT)


async def test_a_port_in_use_fails_before_any_worker_starts() -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        front = Fleet(make_config(control_port=taken.getsockname()[1]), procs=2)
        with pytest.raises(ListenError) as info:
            await front.start()
    assert (info.value.endpoint, front.workers) == ("control", [])


async def test_a_worker_that_cannot_start_fails_the_start_and_stops_the_rest(
    tmp_path: Path,
) -> None:
    # The front does not re-check its config; a radio profile gone missing makes every
    # worker exit at start.  start() must say so, not listen with no one behind it.
    front = Fleet(make_config(radio=str(tmp_path / "gone.toml")), procs=2)
    with pytest.raises(ChildProcessError, match=r"fleet worker \d exited with status 1"):
        await asyncio.wait_for(front.start(), START_WAIT)
    assert front.closed.is_set()
    assert all(w.process.returncode is not None for w in front.workers)


async def test_a_worker_that_never_gets_ready_fails_the_start(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # No worker can be ready within a microsecond (each is a new interpreter): the
    # start must fail saying so, and stop the workers it started.
    monkeypatch.setattr(fleet_module, "READY_WAIT", 1e-6)
    front = Fleet(make_config(), procs=2)
    with pytest.raises(ChildProcessError, match=r"fleet worker 0 was not ready after 1e-06 s"):
        await asyncio.wait_for(front.start(), START_WAIT)
    assert front.closed.is_set()
    assert all(w.process.returncode is not None for w in front.workers)
