"""``commserver ctl`` as a user meets it: where it connects, what it prints, how it fails."""

from __future__ import annotations

import asyncio
import os
import socket
import sys

import pytest

from commserver.ctl import completions
from tests.server.harness import Sim

PYTHON = [sys.executable, "-m", "commserver", "ctl"]
WAIT = 60.0  # seconds for the interpreter to start and finish on a loaded machine


async def ctl(*args: str, port: int | None = None, stdin: str = "") -> tuple[int, str, str]:
    """Run ``commserver ctl`` with COMMSERVER_CONTROL_PORT set (as serve reads it)."""
    env = {**os.environ, **({"COMMSERVER_CONTROL_PORT": str(port)} if port else {})}
    process = await asyncio.create_subprocess_exec(
        *PYTHON,
        *args,
        env=env,
        stdin=asyncio.subprocess.PIPE,
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.PIPE,
    )
    out, err = await asyncio.wait_for(process.communicate(stdin.encode()), WAIT)
    assert process.returncode is not None
    return process.returncode, out.decode(), err.decode()


async def test_ctl_reads_the_port_from_the_environment_and_prints_json(sim: Sim) -> None:
    await sim.robot("r1")
    code, out, _err = await ctl("is_robot_exist", "name=r1", port=sim.server.ports["control"])
    assert (code, out) == (0, "true\n")  # JSON, not Python's True


def closed_port() -> int:
    with socket.socket() as sock:  # bound and closed again: nothing listens there now
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


async def test_a_refused_connection_asks_whether_serve_is_running() -> None:
    port = closed_port()
    code, _out, err = await ctl("get_system", "--port", str(port))
    assert code == 1
    assert (
        err
        == f"commserver ctl: nothing listens on 127.0.0.1:{port}: is `commserver serve` running?\n"
    )


@pytest.mark.parametrize("endpoint", ["robot", "environment"])
async def test_the_wrong_endpoint_is_named(sim: Sim, endpoint: str) -> None:
    port = sim.server.ports[endpoint]
    code, _out, err = await ctl("get_system", "--port", str(port))
    assert code == 1
    assert f"is commserver's {endpoint} endpoint, not its control endpoint" in err


@pytest.mark.parametrize(
    ("args", "hint"),
    [
        (["set_dealy", "delay=1"], "(did you mean 'set_delay'?)"),
        (["set_delay", "dealy=1"], "(did you mean 'delay'?)"),
    ],
)
async def test_a_misspelt_op_or_argument_gets_a_suggestion(
    sim: Sim, args: list[str], hint: str
) -> None:
    code, _out, err = await ctl(*args, port=sim.server.ports["control"])
    assert code == 1
    assert hint in err


async def test_with_no_op_ctl_reads_ops_line_by_line_over_one_connection(sim: Sim) -> None:
    lines = "set_delay delay=3\nset_dealy delay=1\nget_system\nquit\nget_system\n"
    code, out, _err = await ctl(port=sim.server.ports["control"], stdin=lines)
    assert code == 0
    assert "delay          3" in out
    assert "did you mean 'set_delay'?" in out
    assert out.count("link_enabled") == 2  # set_delay's answer and get_system's; none after quit
    assert sim.server.counters["connections.control"] == 1


def test_the_shell_completes_op_names_then_their_arguments() -> None:
    assert completions("set_de", "set_de") == ["set_delay", "set_delivery_prob"]
    assert completions("", "set_robot_delay robot1=a ") == ["robot2=", "delay="]
    assert completions("ro", "set_robot_delay ro") == ["robot1=", "robot2="]
    assert completions("x", "teleport x") == []


async def test_ctl_help_shows_the_defaults_it_will_use() -> None:
    code, out, _err = await ctl("--help", port=7999)  # COMMSERVER_CONTROL_PORT=7999
    assert code == 0
    assert "(default 7999; env COMMSERVER_CONTROL_PORT)" in out
    assert "env COMMSERVER_CONTROL_HOST" in out
