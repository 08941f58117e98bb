"""Graceful shutdown under load, and accept errors when file descriptors run out."""

from __future__ import annotations

import asyncio
import socket
import subprocess
import sys
import time

import pytest

from commserver.client import ControlClient
from commserver.exceptions import ServerReplyError
from commserver.protocol.codec import pack
from commserver.protocol.framing import encode_frame
from tests.reliability.test_slow_consumer import CONTENT, stalled_robot
from tests.server.harness import WAIT, running, until

SHUTDOWN_TIMEOUT = 1.0
# close() may take the shutdown timeout plus one close-flush timeout (1 s) per
# connection, all in parallel: about 2 s.  The bound is generous on purpose (the
# machine running the suite may be loaded many times over): a server that waited for
# the stalled robots would never finish, so 10 s still tells the two apart.
SHUTDOWN_BOUND = 10.0


async def everyone_registered(panel: ControlClient) -> bool:
    return len(await panel.list_robots()) == 7


async def test_shutdown_under_load_is_bounded_and_says_shutting_down() -> None:
    async with running(shutdown_timeout=SHUTDOWN_TIMEOUT) as sim:
        stalled = [stalled_robot(sim.server.ports["robot"], f"s{i}") for i in range(5)]
        a = await sim.robot("a", step_markers=False)
        b = await sim.robot("b", step_markers=False)
        panel = await sim.control()
        await until(lambda: everyone_registered(panel))
        for i in range(2000):
            await a.broadcast([i, CONTENT])
        await a.ping()
        started = time.perf_counter()
        await sim.server.close()
        elapsed = time.perf_counter() - started
        received, code = 0, None
        try:
            while True:  # b reads everything it was sent, then the final error
                await asyncio.wait_for(b.receive(), WAIT)
                received += 1
        except ServerReplyError as exc:
            code = exc.code
        for sock in stalled:
            sock.close()
    assert elapsed < SHUTDOWN_BOUND, elapsed
    assert (sim.server.sessions, code, received) == (
        set(),
        "shutting_down",
        2000,
    )


async def test_shutdown_tells_a_reading_client_why() -> None:
    async with running() as sim:
        b = await sim.robot("b", step_markers=False)
        await sim.server.close()
        with pytest.raises(ServerReplyError) as info:
            await asyncio.wait_for(b.receive(), WAIT)
    assert info.value.code == "shutting_down"


SERVER_WITH_FEW_FDS = """
import asyncio, resource, sys
resource.setrlimit(resource.RLIMIT_NOFILE, (40, 40))
from commserver.server import CommServer
from commserver.config import ServerConfig
from commserver.logs import configure_logging
configure_logging("console", "warning")
async def main():
    server = CommServer(ServerConfig(robot_port=0, environment_port=0, control_port=0,
                                     http_port=None, log_level="warning"))
    await server.start()
    print(server.ports["robot"], flush=True)
    await server.serve_until_closed()
asyncio.run(main())
"""


def test_running_out_of_file_descriptors_is_survived() -> None:
    process = subprocess.Popen(
        [sys.executable, "-c", SERVER_WITH_FEW_FDS],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert process.stdout is not None
        port = int(process.stdout.readline())
        flood = []
        for _ in range(60):  # more connections than the server has descriptors
            flood.append(socket.create_connection(("127.0.0.1", port), timeout=WAIT))
        for sock in flood:
            sock.close()
        # Once descriptors are free again, a robot registers as usual.
        deadline = time.monotonic() + 15
        while True:
            sock = socket.create_connection(("127.0.0.1", port), timeout=WAIT)
            sock.sendall(encode_frame(pack({"type": "hello", "name": "after", "comm_type": 7})))
            try:
                reply = sock.recv(1000)
            except (ConnectionResetError, TimeoutError):
                reply = b""
            sock.close()
            if b"welcome" in reply or time.monotonic() > deadline:
                break
        assert b"welcome" in reply
        assert process.poll() is None  # still running
    finally:
        process.kill()
        _out, err = process.communicate(timeout=WAIT)
    assert "out of system resource" in err or "Too many open files" in err
