"""Issue 23 item 23: the HTTP endpoint bounded like the TCP endpoints, on a real server.

Before the fix an HTTP connection could trickle its headers forever (aiohttp's
keep-alive timer was an hour), ``--max-connections`` did not count HTTP at all, and
with a low fd limit idle HTTP connections took every fd: a robot's hello then got no
welcome, and asyncio logged a traceback per failed accept().
"""

from __future__ import annotations

import asyncio
import select
import socket
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from structlog.testing import capture_logs

from commserver.client import RobotClient
from commserver.server import CommServer
from tests.server.harness import make_config
from tests.server.trust_harness import IO_TIMEOUT, parse_reply, request, served

CLOSE_WAIT = 15.0  # seconds for the server to close a connection its timeout ended


def closed_within(sock: socket.socket, seconds: float, trickle: bytes = b"") -> float | None:
    """Seconds until the server closed ``sock`` (sending ``trickle`` a byte at a time
    while waiting for that close), or None when it stayed open."""
    start = time.monotonic()
    rest = list(trickle)
    while time.monotonic() - start < seconds:
        readable, _, _ = select.select([sock], [], [], 0.25)  # wait on the close, not a sleep
        if readable:
            try:
                data = sock.recv(65536)
            except ConnectionResetError:
                return time.monotonic() - start
            if not data:
                return time.monotonic() - start
        elif rest:
            try:
                sock.send(bytes([rest.pop(0)]))
            except (BrokenPipeError, ConnectionResetError):
                return time.monotonic() - start
    return None


@pytest.fixture(scope="module")
def quick(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, int]]:
    tmp = tmp_path_factory.mktemp("quick")
    args = ("--handshake-timeout", "1", "--frame-timeout", "1", "--max-connections", "5")
    with served(tmp, *args) as server:
        yield server.ports


def test_headers_trickled_a_byte_at_a_time_are_cut_off(quick: dict[str, int]) -> None:
    with socket.create_connection(("127.0.0.1", quick["http"])) as sock:
        slowloris = b"GET /api/system HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Pad: " + b"a" * 200
        took = closed_within(sock, CLOSE_WAIT, slowloris)
    assert took is not None
    assert took < CLOSE_WAIT


def test_an_idle_connection_is_closed(quick: dict[str, int]) -> None:
    with socket.create_connection(("127.0.0.1", quick["http"])) as sock:
        assert closed_within(sock, CLOSE_WAIT) is not None


def test_a_body_trickled_past_the_frame_timeout_is_408(quick: dict[str, int]) -> None:
    head = (
        "POST /api/ops/set_delay HTTP/1.1\r\nHost: 127.0.0.1\r\n"
        "Content-Type: application/json\r\nContent-Length: 100\r\n\r\n{"
    )
    with socket.create_connection(("127.0.0.1", quick["http"]), timeout=IO_TIMEOUT) as sock:
        sock.sendall(head.encode())
        data = b""
        while b"\r\n\r\n" not in data or not data.rstrip().endswith(b"}"):
            chunk = sock.recv(65536)
            if not chunk:
                break
            data += chunk
    reply = parse_reply(data)
    assert (reply.status, reply.code) == (408, "frame_timeout")


def test_max_connections_bounds_http_too(quick: dict[str, int]) -> None:
    port = quick["http"]
    idle = [socket.create_connection(("127.0.0.1", port)) for _ in range(5)]
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=IO_TIMEOUT) as extra:
            data = b""
            while chunk := extra.recv(65536):
                data += chunk
        reply = parse_reply(data)
        assert (reply.status, reply.code) == (503, "server_full")
    finally:
        for sock in idle:
            sock.close()
    deadline = time.monotonic() + CLOSE_WAIT  # the five go; the server sees it at once
    while (status := request(port, "GET", "/api/ops").status) == 503:
        assert time.monotonic() < deadline
    assert status == 200


def test_idle_http_connections_cannot_take_the_robots_fds(tmp_path: Path) -> None:
    nofile = 400
    args = ("--handshake-timeout", "120")  # the idle ones stay: only the fds bound them
    with served(tmp_path, *args, nofile=nofile) as server:
        port = server.ports["http"]
        sockets, refused = [], 0
        try:
            for _ in range(nofile + 50):
                sock = socket.create_connection(("127.0.0.1", port))
                sockets.append(sock)
            for sock in sockets[-50:]:  # past any budget of 400 fds: refused, not queued
                sock.settimeout(IO_TIMEOUT)
                refused += sock.recv(65536).startswith(b"HTTP/1.1 503 ")
            welcome = asyncio.run(robot_welcome(server.ports["robot"]))
        finally:
            for sock in sockets:
                sock.close()
        log = server.log.read_text(errors="replace")
    assert refused == 50  # the reserve refused them, before the kernel could not
    assert welcome == "welcome"
    assert "Traceback" not in log
    assert len(log) < 200_000  # one line per refusal at most, no traceback storm


async def robot_welcome(port: int) -> str:
    async with asyncio.timeout(IO_TIMEOUT):
        async with RobotClient("late", port=port) as robot:
            return "welcome" if robot.welcome is not None else "none"


# --- the log of failing accept() calls, in process -------------------------------------
async def test_failing_accepts_are_logged_once_per_interval_with_a_count() -> None:
    server = CommServer(make_config())
    await server.start()
    loop = asyncio.get_running_loop()
    try:
        with capture_logs() as logs:
            for _ in range(1000):
                loop.call_exception_handler(
                    {
                        "message": "socket.accept() out of system resource",
                        "exception": OSError(24, "Too many open files"),
                    }
                )
        lines = [e for e in logs if e["event"] == "accept_failed"]
        assert len(lines) == 1
        assert server.counters["errors.accept_failed"] == 1000
    finally:
        await server.close()
    assert loop.get_exception_handler() is None  # the loop's own handler is back


async def test_clock_tasks_are_awaited_not_only_cancelled_at_shutdown() -> None:
    # A clock cancelled mid-tick may need a few loop turns to unwind (a tick waiting on
    # its robots' outboxes): close() must not return, nor flush, before it has.
    server = CommServer(make_config(clock=3600.0))
    await server.start()
    world = server.worlds.default
    assert world.clock_task is not None
    world.clock_task.cancel()
    started = asyncio.Event()

    async def slow_tick() -> None:
        try:
            started.set()
            await asyncio.Event().wait()
        finally:
            for _ in range(10):  # the unwinding of a tick in progress
                await asyncio.sleep(0)

    world.clock_task = asyncio.create_task(slow_tick())
    await started.wait()
    clock = world.clock_task
    await server.close()
    assert clock.done()
