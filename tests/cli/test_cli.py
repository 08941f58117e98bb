"""The commserver command as a subprocess: serve, ctl, demo, and a port in use."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass

import pytest

from commserver.ctl import parse_ctl_args
from commserver.render import render
from tests.flags import EPHEMERAL_PORTS

PYTHON = [sys.executable, "-m", "commserver"]
WAIT = 20


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


@dataclass
class Served:
    process: subprocess.Popen[str]
    ports: dict[str, int]
    lines: list[str]


@pytest.fixture
def served() -> Iterator[Served]:
    ports = {"robot": free_port(), "environment": free_port(), "control": free_port()}
    process = subprocess.Popen(
        [
            *PYTHON,
            "serve",
            "--robot-port",
            str(ports["robot"]),
            "--environment-port",
            str(ports["environment"]),
            "--control-port",
            str(ports["control"]),
            "--http-port",
            "",  # off here; tests/server/test_http.py and test_serve_prints_the_panel_url
            "--log-format",
            "json",
        ],
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "COMMSERVER_SEED": "9"},
    )
    assert process.stderr is not None
    lines: list[str] = []
    while sum('"listening"' in line for line in lines) < 3:  # the server says when it is up
        line = process.stderr.readline()
        assert line, "serve exited before listening"
        lines.append(line)
    yield Served(process, ports, lines)
    if process.poll() is None:
        process.kill()
    process.wait(WAIT)
    process.stderr.close()


def ctl(served: Served, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*PYTHON, "ctl", *args, "--port", str(served.ports["control"])],
        capture_output=True,
        text=True,
        timeout=WAIT,
        check=False,
    )


def test_serve_listens_on_the_given_ports(served: Served) -> None:
    listening = [json.loads(line) for line in served.lines if '"listening"' in line]
    assert {e["endpoint"]: e["port"] for e in listening} == served.ports


def test_serve_stops_cleanly_on_sigterm(served: Served) -> None:
    served.process.send_signal(signal.SIGTERM)
    assert served.process.wait(WAIT) == 0
    assert served.process.stderr is not None
    assert '"stopped"' in served.process.stderr.read()


def test_sigterm_tells_a_connected_robot_and_exits_0(served: Served) -> None:
    from commserver.protocol.codec import pack
    from commserver.protocol.framing import encode_frame

    with socket.create_connection(("127.0.0.1", served.ports["robot"]), timeout=WAIT) as robot:
        robot.sendall(encode_frame(pack({"type": "hello", "name": "r", "comm_type": 7})))
        assert b"welcome" in robot.recv(1000)
        served.process.send_signal(signal.SIGTERM)
        received = b""
        while chunk := robot.recv(1000):  # until the server closes the connection
            received += chunk
    assert (b"shutting_down" in received, served.process.wait(WAIT)) == (True, 0)


def test_ctl_set_then_get(served: Served) -> None:
    assert ctl(served, "set_delay", "delay=2").returncode == 0
    result = ctl(served, "get_system", "--json")
    assert (result.returncode, json.loads(result.stdout)["delay"]) == (0, 2)


def test_ctl_failing_op_exits_non_zero_with_the_code(served: Served) -> None:
    result = ctl(served, "set_delay", "delay=-3")
    assert (result.returncode, result.stderr.split(":")[0]) == (1, "error invalid_args")


def test_ctl_unknown_robot(served: Served) -> None:
    result = ctl(served, "get_robot", "name=ghost")
    assert (result.returncode, "unknown_robot" in result.stderr) == (1, True)


def test_port_in_use_exits_2_naming_the_port() -> None:
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        result = subprocess.run(
            [*PYTHON, "serve", "--robot-port", str(port)],
            capture_output=True,
            text=True,
            timeout=WAIT,
            check=False,
        )
    assert (result.returncode, f":{port}" in result.stderr, result.stderr.count("\n")) == (
        2,
        True,
        1,
    )


def test_port_in_use_is_one_json_line_with_json_logs() -> None:
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        result = subprocess.run(
            [*PYTHON, "serve", "--robot-port", str(port), "--log-format", "json"],
            capture_output=True,
            text=True,
            timeout=WAIT,
            check=False,
        )
    [line] = result.stderr.splitlines()
    event = json.loads(line)
    assert (result.returncode, event["event"], event["level"], event["endpoint"]) == (
        2,
        "cannot_listen",
        "error",
        "robot",
    )
    assert event["port"] == port


def test_demo_runs_to_completion_showing_deliveries_and_drops() -> None:
    result = subprocess.run(
        [*PYTHON, "demo"], capture_output=True, text=True, timeout=60, check=False
    )
    assert result.returncode == 0, result.stderr
    for seen in (
        " <- ",
        "robots at: alpha (0, 0)",
        "sends: alpha broadcast, p2p->bravo, multicast->scouts",
        "x out_of_range (the receiver is beyond the sender's range)",
        "x lost (lost to the delivery-probability draw)",
        "rejected at the sender",
        "resumes its record",
        "note: the pair alpha-charlie keeps its own probability 20",
        "final stats",
        "copies.pending       copies waiting",
        "scripts/serve",
    ):
        assert seen in result.stdout, seen


def test_ctl_values_parse_as_json_or_stay_strings() -> None:
    assert parse_ctl_args(["delay=2", "name=r1", "prob=null", "range=-1", "x=[1]"]) == {
        "delay": 2,
        "name": "r1",
        "prob": None,
        "range": -1,
        "x": [1],
    }


def test_ctl_rejects_a_word_without_equals() -> None:
    with pytest.raises(ValueError, match="key=value"):
        parse_ctl_args(["delay"])


def test_render_flattens_nested_maps() -> None:
    assert render({"copies": {"created": 3, "dropped": {"lost": 1}}, "tick": 2}) == (
        "copies.created       3\ncopies.dropped.lost  1\ntick                 2"
    )


def test_serve_prints_the_panel_url() -> None:
    process = subprocess.Popen(
        [
            *PYTHON,
            "serve",
            *EPHEMERAL_PORTS,
            "--http-port",
            "0",
            "--log-level",
            "warning",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert process.stdout is not None
        line = process.stdout.readline()  # printed once every endpoint listens
        url = line.removeprefix("commserver panel: ").strip()
        with urllib.request.urlopen(url, timeout=WAIT) as page:
            assert (line.startswith("commserver panel: http://127.0.0.1:"), page.status) == (
                True,
                200,
            )
    finally:
        process.send_signal(signal.SIGTERM)
        process.wait(WAIT)
        assert process.stdout is not None
        process.stdout.close()


def test_serve_with_json_logs_announces_the_panel_as_a_json_event() -> None:
    # The container's log (stderr) must stay one JSON event per line, the panel's URL
    # included, and nothing else is printed.
    process = subprocess.Popen(
        [*PYTHON, "serve", *EPHEMERAL_PORTS, "--http-port", "0", "--log-format", "json"],
        stderr=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert process.stderr is not None
        events: list[dict[str, str]] = []
        while not events or events[-1]["event"] != "panel":  # 4 "listening" lines first
            events.append(json.loads(process.stderr.readline()))
            assert len(events) <= 8, events
        assert events[-1]["url"].startswith("http://127.0.0.1:")
    finally:
        process.send_signal(signal.SIGTERM)
        out, _ = process.communicate(timeout=WAIT)
    assert out == ""
