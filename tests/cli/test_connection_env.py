"""Where the commands and clients connect: malformed variables are one line (issue 23
item 11), ``--world``/``COMMSERVER_WORLD`` (item 13), and one message for a wrong or
closed port from every client (item 15)."""

from __future__ import annotations

import asyncio
import os
import socket
import sys

import pytest

from commserver.client import ControlClient, EnvironmentClient, RobotClient, ServerReplyError
from commserver.client.base import BaseClient
from commserver.config import ConfigError, resolve, unknown_environment
from tests.server.harness import WAIT, Sim

PYTHON = [sys.executable, "-m", "commserver"]
RUN_WAIT = 60.0  # seconds for a cold interpreter to start and finish on a loaded machine


async def command(*args: str, **env: str) -> tuple[int, str, str]:
    """``commserver ARGS`` with ``env`` added to the environment."""
    process = await asyncio.create_subprocess_exec(
        *PYTHON,
        *args,
        env={**os.environ, **env},
        stdin=asyncio.subprocess.DEVNULL,
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.PIPE,
    )
    try:
        out, err = await asyncio.wait_for(process.communicate(), RUN_WAIT)
    finally:
        if process.returncode is None:
            process.kill()
            await process.wait()
    assert process.returncode is not None
    return process.returncode, out.decode(), err.decode()


def closed_port() -> int:
    with socket.socket() as sock:  # bound and closed again: nothing listens there now
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


# --- item 11 ---------------------------------------------------------------------------
@pytest.mark.parametrize("args", [["serve", "--help"], ["demo", "--help"], ["fleet", "--help"]])
async def test_a_malformed_port_variable_does_not_break_other_commands(args: list[str]) -> None:
    # COMMSERVER_CONTROL_PORT=70x2 was int()-ed while every command's parser was built.
    code, out, err = await command(*args, COMMSERVER_CONTROL_PORT="70x2")
    assert (code, "Traceback" in err) == (0, False)
    assert "usage: commserver" in out


@pytest.mark.parametrize(
    ("args", "said"),
    [
        (["ctl", "get_system"], "commserver ctl: COMMSERVER_CONTROL_PORT: expected a port"),
        (["watch", "--ticks", "1"], "commserver watch: COMMSERVER_CONTROL_PORT: expected a port"),
        (["serve"], "commserver: COMMSERVER_CONTROL_PORT: expected an integer, got '70x2'"),
    ],
)
async def test_a_malformed_port_variable_is_one_line_naming_it(args: list[str], said: str) -> None:
    code, _out, err = await command(*args, COMMSERVER_CONTROL_PORT="70x2")
    assert code == 2
    assert err.startswith(said)
    assert len(err.splitlines()) == 1


def test_a_client_names_a_malformed_variable(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("COMMSERVER_ROBOT_PORT", "70x2")
    with pytest.raises(ConfigError, match=r"COMMSERVER_ROBOT_PORT: expected a port number"):
        RobotClient("r")
    monkeypatch.setenv("COMMSERVER_ROBOT_PORT", "70000")
    with pytest.raises(ConfigError, match=r"0-65535, got '70000'"):
        RobotClient("r")


# --- item 13 ---------------------------------------------------------------------------
async def test_ctl_acts_on_the_world_of_its_flag_or_variable(sim: Sim) -> None:
    panel = await sim.control()
    await panel.create_world("alpha")
    port = str(sim.server.ports["control"])
    code, _out, err = await command(
        "ctl", "--port", port, "--world", "alpha", "set_delay", "delay=4"
    )
    assert (code, err) == (0, "")
    code, out, _err = await command(
        "ctl", "--json", "get_system", "--port", port, COMMSERVER_WORLD="alpha"
    )
    assert code == 0
    assert '"delay": 4' in out
    assert (await panel.get_system())["delay"] == 0  # default untouched
    code, _out, err = await command("ctl", "get_system", "--port", port, COMMSERVER_WORLD="nowhere")
    assert code == 1
    assert "unknown_world" in err


async def test_watch_takes_the_world_from_the_variable(sim: Sim) -> None:
    port = str(sim.server.ports["control"])
    code, _out, err = await command(
        "watch", "--ticks", "1", "--port", port, COMMSERVER_WORLD="nowhere"
    )
    assert code == 1
    assert "unknown_world" in err


def test_serve_does_not_call_the_world_variable_unknown() -> None:
    # COMMSERVER_WORLD is ctl's and watch's; serve warns of variables it does not know.
    assert unknown_environment({"COMMSERVER_WORLD": "alpha"}) == []


# --- item 15 ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("client", "endpoint"),
    [
        ("robot", "control"),
        ("robot", "environment"),
        ("environment", "robot"),
        ("environment", "control"),
        ("control", "robot"),
        ("control", "environment"),
    ],
)
async def test_every_client_names_the_endpoint_it_reached(
    sim: Sim, client: str, endpoint: str
) -> None:
    port = sim.server.ports[endpoint]
    made: BaseClient = (
        RobotClient("r", port=port)
        if client == "robot"
        else EnvironmentClient(port=port)
        if client == "environment"
        else ControlClient(port=port)
    )
    with pytest.raises(ServerReplyError) as info:
        await asyncio.wait_for(made.connect(), WAIT)
    assert info.value.code == "wrong_endpoint"
    said = f"127.0.0.1:{port} is commserver's {endpoint} endpoint, not its {client} endpoint"
    assert info.value.server_message == said


@pytest.mark.parametrize("client", [RobotClient, EnvironmentClient, ControlClient])
async def test_every_client_says_nothing_listens_on_a_closed_port(client: type) -> None:
    port = closed_port()
    made = client("r", port=port) if client is RobotClient else client(port=port)
    with pytest.raises(ConnectionRefusedError) as info:
        await made.connect()
    said = f"nothing listens on 127.0.0.1:{port}: is `commserver serve` running?"
    assert info.value.strerror == said


async def test_watch_on_the_robot_port_says_what_ctl_says(sim: Sim) -> None:
    port = str(sim.server.ports["robot"])
    code, _out, err = await command("watch", "--port", port)
    said = f"127.0.0.1:{port} is commserver's robot endpoint, not its control endpoint"
    assert (code, err) == (1, f"commserver watch: {said}\n")
    code, _out, err = await command("watch", "--port", str(closed_port()))
    assert code == 1
    assert "nothing listens on 127.0.0.1:" in err


async def test_the_robot_welcome_names_its_endpoint(sim: Sim) -> None:
    robot = await sim.robot("a")
    assert robot.welcome.endpoint == "robot"


@pytest.mark.parametrize(
    ("variable", "value", "said"),
    [
        (
            "COMMSERVER_LOOP",
            "bogus",
            "COMMSERVER_LOOP: must be one of asyncio, uvloop, not 'bogus'",
        ),
        ("COMMSERVER_ROBOT_PORT", "99999", "COMMSERVER_ROBOT_PORT: must be at most 65535"),
        ("COMMSERVER_TRACE_CONTENT", "maybe", "COMMSERVER_TRACE_CONTENT: expected true or false"),
        ("COMMSERVER_SEED", "1.5", "COMMSERVER_SEED: expected an integer, got '1.5'"),
    ],
)
def test_serve_names_the_variable_a_bad_value_came_from(
    variable: str, value: str, said: str
) -> None:
    with pytest.raises(ConfigError) as info:
        resolve({}, environ={variable: value})
    assert str(info.value).startswith(said)


def test_a_flag_overriding_a_bad_variable_is_named_as_the_setting() -> None:
    with pytest.raises(ConfigError, match=r"^robot_port: must be at most 65535"):
        resolve({"robot_port": "70000"}, environ={"COMMSERVER_ROBOT_PORT": "x"})
