"""The fleet's channel and front: secrets off the command line, messages of any size, a
front that answers or times out, the event loop setting, and one connection limit."""

from __future__ import annotations

import asyncio
import json
import os
import sys
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

import aiohttp
import pytest

from commserver.client import ControlClient, RobotClient
from commserver.exceptions import CommServerError, ServerReplyError
from commserver.server import fleet_worker
from commserver.server.fleet import Fleet, WorkerHandle
from tests.flags import EPHEMERAL_NO_HTTP
from tests.server.harness import WAIT, make_config

START_WAIT = 100.0  # seconds: fresh interpreters importing the package on a loaded box
BIG_WAIT = 60.0  # seconds for an op moving hundreds of KB through two channels
SECRETS = ("c0ntrol-s3cret-token", "r0bot-s3cret-token", "env-s3cret-token")


@pytest.fixture
async def fleet() -> AsyncIterator[Fleet]:
    front = Fleet(make_config(), procs=2)
    await asyncio.wait_for(front.start(), START_WAIT)
    try:
        yield front
    finally:
        await asyncio.wait_for(front.close(), START_WAIT)


@pytest.mark.timeout(300)
async def test_no_token_is_on_a_worker_command_line_or_in_a_log_line() -> None:
    # issue 22 point 2: the settings went as JSON in each worker's argv, readable by any
    # local user in ps and /proc/PID/cmdline.
    control, robot, environment = SECRETS
    process = await asyncio.create_subprocess_exec(
        *(sys.executable, "-m", "commserver", "fleet", "--procs", "2", *EPHEMERAL_NO_HTTP),
        *("--control-token", control, "--robot-token", robot),
        *("--environment-token", environment, "--log-format", "json", "--log-level", "debug"),
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.PIPE,
    )
    assert process.stderr is not None
    lines: list[str] = []
    workers: list[int] = []
    ports: dict[str, int] = {}
    try:
        async with asyncio.timeout(START_WAIT):
            while "control" not in ports:
                line = (await process.stderr.readline()).decode()
                assert line, f"the fleet ended early: {lines}"
                lines.append(line)
                event = json.loads(line)
                if event["event"] == "worker_started":
                    workers.append(event["pid"])
                if event["event"] == "listening":
                    ports[event["endpoint"]] = event["port"]
        cmdlines = [await asyncio.to_thread(cmdline, pid) for pid in workers]
        # Work that logs: a panel with the token, a robot refused for a wrong one.
        async with ControlClient(port=ports["control"], token=control) as panel:
            await panel.create_world("elsewhere")
        with pytest.raises(ServerReplyError):
            await RobotClient("r", port=ports["robot"], token="wrong").connect()
    finally:
        process.terminate()
        out, err = await asyncio.wait_for(process.communicate(), START_WAIT)
    lines += err.decode().splitlines()
    assert len(workers) == 2
    assert all(b"fleet_worker" in c for c in cmdlines)
    for secret in SECRETS:
        assert not [c for c in cmdlines if secret.encode() in c], secret
        assert not [line for line in lines if secret in line], secret
        assert secret not in out.decode()


def cmdline(pid: int) -> bytes:
    """What ``ps`` shows any local user of a process."""
    return Path(f"/proc/{pid}/cmdline").read_bytes()


def big_radio(size: int) -> dict[str, object]:
    """A legal [radio] table of about ``size`` bytes: per-robot bandwidth entries."""
    entry = 60  # bytes one entry takes, about
    robots = [
        {"name": f"robot-{i:07d}", "bandwidth": {"tx_bits_per_tick": 80 + i}}
        for i in range(size // entry)
    ]
    return {"robot": robots}


@pytest.mark.timeout(300)
async def test_a_large_create_world_and_list_worlds_are_answered(fleet: Fleet) -> None:
    # issue 23 item 7: a ~300 KB radio table failed with EMSGSIZE on the SOCK_SEQPACKET
    # channel (the connection dropped, no answer); a 240 KB list_worlds was never answered.
    radio = big_radio(300_000)
    async with ControlClient(port=fleet.ports["control"]) as panel:
        made = await asyncio.wait_for(panel.create_world("big", radio=radio), BIG_WAIT)
        assert made["worker"] == 1
        async with (
            RobotClient("robot-0000042", port=fleet.ports["robot"], world="big"),
            ControlClient(port=fleet.ports["control"], world="big") as there,
        ):
            entry = await there.get_radio("bandwidth", name="robot-0000042")
        assert entry["tx_bits_per_tick"] == 122
        long = "n" * 60
        for i in range(40):
            await panel.create_world(f"{long}{i:04d}")
        listed = await asyncio.wait_for(panel.list_worlds(), BIG_WAIT)
        assert len(listed) == 42
        assert await panel.get_system()  # the connection still answers


async def test_a_list_worlds_answer_larger_than_a_datagram_is_delivered() -> None:
    # 1,900 worlds with 64-character names: a 240 KB answer, one message on each channel.
    front = Fleet(make_config(max_worlds=2000), procs=2)
    await asyncio.wait_for(front.start(), START_WAIT)
    try:
        async with ControlClient(port=front.ports["control"]) as panel:
            names = [f"{'w' * 60}{i:04d}" for i in range(1900)]
            await asyncio.gather(*(panel.create_world(n) for n in names))
            listed = await asyncio.wait_for(panel.list_worlds(), BIG_WAIT)
            assert len(json.dumps(listed)) > 240_000
            assert {w["name"] for w in listed} == {"default", *names}
            assert await panel.get_system()
    finally:
        await asyncio.wait_for(front.close(), START_WAIT)


class Silent:
    """A channel whose other end never answers."""

    def __init__(self) -> None:
        self.sent: list[dict[str, object]] = []

    def send(self, message: dict[str, object], fd: int | None = None) -> None:
        self.sent.append(message)


async def test_a_world_op_the_front_never_answers_times_out_with_an_error(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # issue 23 item 7: a request to the front must time out with an error, never hang.
    monkeypatch.setattr(fleet_worker, "ASK_WAIT", 0.05)
    host = fleet_worker.FrontHost(Silent())  # type: ignore[arg-type]
    with pytest.raises(CommServerError) as info:
        await asyncio.wait_for(host.list_worlds(), WAIT)  # type: ignore[arg-type]
    assert info.value.code == "fleet_timeout"
    assert "did not answer list_worlds within 0.05 s" in info.value.message
    assert host.pending == {}


async def test_the_front_times_out_a_worker_that_never_answers(
    fleet: Fleet, monkeypatch: pytest.MonkeyPatch
) -> None:
    from commserver.server import fleet as fleet_module

    monkeypatch.setattr(fleet_module, "ASK_WAIT", 0.05)
    monkeypatch.setattr(fleet.workers[1], "channel", Silent())  # undone before the close
    fleet.placement["stuck"] = 1
    answer = await asyncio.wait_for(fleet.world_op("remove_world", {"name": "stuck"}), WAIT)
    assert answer["code"] == "fleet_timeout"
    assert "fleet worker 1 did not answer remove_world" in answer["message"]
    # list_worlds says so too, rather than a list without worker 1's worlds.
    listed = await asyncio.wait_for(fleet.world_op("list_worlds", {}), WAIT)
    assert listed["code"] == "fleet_timeout"
    assert "fleet worker 1 did not answer describe" in listed["message"]


async def test_fleet_honours_the_loop_setting_as_serve_does(tmp_path: Path) -> None:
    # issue 23 item 9: without uvloop, `serve --loop uvloop` exits 2 with a clear line;
    # `fleet` started on asyncio instead.  A uvloop that cannot be imported is put first
    # on the path, so the test sees the refusal whether or not the extra is installed.
    (tmp_path / "uvloop.py").write_text('raise ImportError("no uvloop in this test")\n')
    path = os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")])
    for variable in ({}, {"COMMSERVER_LOOP": "uvloop"}):
        flags = [] if variable else ["--loop", "uvloop"]
        process = await asyncio.create_subprocess_exec(
            *(sys.executable, "-m", "commserver", "fleet", "--procs", "2", *EPHEMERAL_NO_HTTP),
            *flags,
            env={**os.environ, **variable, "PYTHONPATH": path},
            stdout=asyncio.subprocess.PIPE,
            stderr=asyncio.subprocess.PIPE,
        )
        try:
            _out, err = await asyncio.wait_for(process.communicate(), START_WAIT)
        finally:
            if process.returncode is None:
                process.kill()
                await process.wait()
        assert process.returncode == 2
        assert "--loop uvloop needs the 'fast' extra" in err.decode()
        assert "worker_started" not in err.decode()


async def test_max_connections_is_the_fleets_total_per_endpoint(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # issue 23 item 9: the limit was per worker (two workers: twice the documented total)
    # and the front enforced none.
    front = Fleet(make_config(max_connections=3), procs=2)
    await asyncio.wait_for(front.start(), START_WAIT)
    try:
        async with ControlClient(port=front.ports["control"]) as panel:
            await panel.create_world("one")  # on worker 1: robots land on both workers
        port = front.ports["robot"]
        robots = [
            RobotClient("a", port=port),
            RobotClient("b", port=port, world="one"),
            RobotClient("c", port=port, world="one"),
        ]
        for robot in robots:
            await asyncio.wait_for(robot.connect(), WAIT)
        with pytest.raises(ServerReplyError) as info:
            await asyncio.wait_for(RobotClient("d", port=port).connect(), WAIT)
        assert info.value.code == "server_full"
        assert front.refused_full["robot"] == 1
        gone, heard = asyncio.Event(), front._on_message

        def spy(worker: WorkerHandle, message: dict[str, Any]) -> None:
            heard(worker, message)
            if message["t"] == "gone":
                gone.set()

        monkeypatch.setattr(front, "_on_message", spy)
        await robots[1].close()  # a place frees once its worker says the connection ended
        await asyncio.wait_for(gone.wait(), WAIT)
        robots.append(await asyncio.wait_for(RobotClient("e", port=port).connect(), WAIT))
        for robot in robots:
            await robot.close()
    finally:
        await asyncio.wait_for(front.close(), START_WAIT)


@pytest.mark.timeout(300)
async def test_a_world_op_whose_answer_never_comes_is_answered_with_op_timeout(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # issue 24 point 4: a result that never completes must not wedge its caller.  The
    # front takes each ask and never answers; the worker's dispatcher answers the panel
    # and the API with op_timeout after op_timeout seconds, far below the fleet's 30 s.
    front = Fleet(make_config(http_port=0, op_timeout=0.5), procs=2)
    await asyncio.wait_for(front.start(), START_WAIT)
    never = asyncio.Event()

    async def silent(worker: WorkerHandle, ask: dict[str, Any]) -> None:
        await never.wait()

    monkeypatch.setattr(front, "_answer", silent)
    try:
        async with ControlClient(port=front.ports["control"]) as panel:
            with pytest.raises(ServerReplyError) as info:
                await asyncio.wait_for(panel.list_worlds(), WAIT)
            assert info.value.code == "op_timeout"
            assert info.value.server_message == "list_worlds was not answered within 0.5 s"
            assert await panel.get_system()  # the connection still answers
        url = f"http://127.0.0.1:{front.ports['http']}"
        async with aiohttp.ClientSession(url) as session:
            async with asyncio.timeout(WAIT):
                response = await session.post("/api/ops/create_world", json={"name": "w"})
                body = await response.json()
        assert response.status == 504
        assert body["error"]["code"] == "op_timeout"
    finally:
        await asyncio.wait_for(front.close(), START_WAIT)
