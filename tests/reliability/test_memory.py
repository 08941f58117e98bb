"""A closed connection is freed when it closes, not left for the cyclic collector.

The server raises the collector's thresholds (cli._tune_gc: a full pass is rare), so
anything a closed connection leaves in a reference cycle stays until then: fuzzing
showed 3,548 closed connections' sessions, outboxes, streams, tasks and sockets
(11.6 MB of 44.5 MB traced) waiting after 60,000 inputs.  The cycle was session ->
outbox -> the session's bound ``on_space`` -> session.  Counted as objects, with the
collector off, so that only reference counting frees anything.
"""

from __future__ import annotations

import gc
import time
from collections.abc import Iterator

import pytest

from commserver.server.outbox import Outbox
from commserver.server.robot import RobotSession
from tests.reliability.live import ServerThread, request, robot

CYCLES = 50
CLOSE_WAIT = 30.0  # seconds for the server to finish closing them (a loaded machine)


@pytest.fixture
def collector_off() -> Iterator[None]:
    gc.collect()
    gc.disable()
    try:
        yield
    finally:
        gc.enable()


def alive(kind: type) -> int:
    return sum(isinstance(o, kind) for o in gc.get_objects())


def open_robot_connections(server: ServerThread) -> int:
    stats = request(server.port("control"), "stats")
    return int(stats["server"]["open_connections"].get("robot", 0))


def test_connect_and_close_cycles_leave_no_session_or_outbox(collector_off: None) -> None:
    with ServerThread() as server:
        for i in range(CYCLES):
            with robot(server.port("robot"), f"cycle{i}"):
                pass
        # Polling the server's own count and the objects: each close is async, and a
        # session's task may hold it a moment after the count has reached 0.
        deadline = time.monotonic() + CLOSE_WAIT
        while time.monotonic() < deadline and (
            open_robot_connections(server) or alive(RobotSession) or alive(Outbox)
        ):
            time.sleep(0.05)
        assert open_robot_connections(server) == 0
        assert (alive(RobotSession), alive(Outbox)) == (0, 0)


def test_removed_worlds_are_freed_by_reference_counting(collector_off: None) -> None:
    # Issue 23 item 25: memory after world create/remove cycles.  A removed world (its
    # core, event hub and a robot that joined and sent) must not wait for the cyclic
    # collector, which the server's gc tuning makes rare.  scripts/memchurn.py worlds
    # measured the same over 6,000 cycles: +2 B traced per cycle.
    from commserver.core import CommSystem
    from commserver.server.events import EventHub
    from commserver.server.worlds import World

    kinds = (World, CommSystem, EventHub)
    with ServerThread() as server:
        before = [alive(kind) for kind in kinds]
        for i in range(CYCLES):
            request(server.port("control"), "create_world", name=f"w{i}")
            with robot(server.port("robot"), "r", world=f"w{i}") as conn:
                conn.send({"type": "broadcast", "content": "hello"})
                conn.send({"type": "ping", "id": 1})
                conn.recv_type("pong")
            request(server.port("control"), "remove_world", name=f"w{i}")
        deadline = time.monotonic() + CLOSE_WAIT
        while time.monotonic() < deadline and open_robot_connections(server):
            time.sleep(0.05)
        assert [alive(kind) for kind in kinds] == before
