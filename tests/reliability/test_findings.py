"""The frames issue 18 reported, byte for byte, against a live server.

Finding 1: a sender at 1.8e308 with >= 64 robots registered and a range of 1 made a
broadcast an ``internal_error``; now the geometry is refused with ``invalid_args``.
Finding 2: a control argument 979 lists deep raised RecursionError while quoting it.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from tests.reliability.live import Conn, ServerThread, request, robot

ENVIRONMENT_UPDATE = bytes.fromhex(
    "0000002d82a474797065a6757064617465a9706f736974696f6e7381a17392cb7fefffffffffffffcb0000000000000000"
)
ROBOT_BROADCAST = bytes.fromhex("0000001882a474797065a473656e64a2746fa962726f616463617374")
DEEP_GET_ROBOT = (
    bytes.fromhex(
        "000003fe84a474797065a772657175657374a2696400a26f70a96765745f726f626f74a46172677381a46e616d65"
    )
    + b"\x91" * 979
    + b"\xc0"
)


@pytest.fixture(scope="module")
def live() -> Iterator[ServerThread]:
    with ServerThread() as server:
        for i in range(70):  # above the grid index threshold
            with robot(server.port("robot"), f"r{i}"):
                pass
        yield server


def hello(port: int) -> Conn:
    conn = Conn(port)
    conn.send({"type": "hello"})
    assert conn.recv()["type"] == "welcome"
    return conn


def test_a_position_at_the_float_limit_is_refused_and_the_sender_is_served(
    live: ServerThread,
) -> None:
    request(live.port("control"), "set_range", range=1)
    env = hello(live.port("environment"))
    try:
        with robot(live.port("robot"), "s") as s:
            env.sock.sendall(ENVIRONMENT_UPDATE)
            error = env.recv()
            assert (error["type"], error["code"]) == ("error", "invalid_args")
            assert "1e+12" in error["message"]
            s.sock.sendall(ROBOT_BROADCAST)
            s.send({"type": "ping", "id": 1})
            assert s.recv() == {"type": "pong", "id": 1}  # no error came first
    finally:
        env.close()
        request(live.port("control"), "set_range", range=None)
    assert live.server.counters["errors.internal_error"] == 0


@pytest.mark.parametrize("op", ["set_range", "set_robot_range"])
def test_a_range_whose_sum_would_overflow_is_refused(live: ServerThread, op: str) -> None:
    panel = hello(live.port("control"))
    try:
        args = {"range": 1e308} | ({"name": "r0"} if op == "set_robot_range" else {})
        panel.send({"type": "request", "id": 1, "op": op, "args": args})
        response = panel.recv()
        assert (response["ok"], response["error"]["code"]) == (False, "invalid_args")
    finally:
        panel.close()


def test_a_979_deep_argument_is_refused_in_a_short_message(live: ServerThread) -> None:
    panel = hello(live.port("control"))
    try:
        panel.sock.sendall(DEEP_GET_ROBOT)
        response = panel.recv()
    finally:
        panel.close()
    assert (response["type"], response["ok"], response["error"]["code"]) == (
        "response",
        False,
        "invalid_args",
    )
    assert response["error"]["message"] == "name: must be a string, not list [[[...]]]"
    assert live.server.counters["errors.internal_error"] == 0
