"""The checks scripts/docker-test runs against the container, from the host as a user would.

    python scripts/docker_probe.py ports HOST ROBOT ENV CTL  each endpoint's handshake
    python scripts/docker_probe.py message HOST ROBOT ENV    robot-to-robot with ticks
    python scripts/docker_probe.py worlds HOST ROBOT ENV CTL N  worlds over control, on N workers
    python scripts/docker_probe.py http URL                  an HTTP answer to GET
    python scripts/docker_probe.py hold HOST ROBOT           a robot that waits for shutdown
    python scripts/docker_probe.py json-lines [N] < LOG      every line is a JSON log event
                                                             (N workers stopped, then the front)
    python3 - contents PIN... < docker_probe.py              (inside the image) what it holds

Tokens come from the COMMSERVER_{ROBOT,ENVIRONMENT,CONTROL}_TOKEN variables.  Each prints one
line saying what it saw and exits 1 on a failed check; ``contents`` uses the standard
library only, since it runs on the image's own Python.
"""

from __future__ import annotations

import asyncio
import contextlib
import io
import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

DEADLINE = 60.0  # seconds: generous, the machine is shared and the container just started


def fail(message: str) -> int:
    print(f"FAIL: {message}")
    return 1


async def ports(host: str, robot: int, environment: int, control: int) -> int:
    """Each endpoint completes a handshake before the deadline (the server is starting).

    A handshake, not a bare connect: Docker's port proxy accepts connections on the
    host side whether or not the server listens inside the container.
    """
    from commserver.client import ControlClient, EnvironmentClient, RobotClient
    from commserver.client.base import BaseClient
    from commserver.exceptions import ServerReplyError

    clients: list[Callable[[], BaseClient]] = [
        lambda: RobotClient("probe", host=host, port=robot, token=_token("robot")),
        lambda: EnvironmentClient(host, environment, token=_token("environment")),
        lambda: ControlClient(host, control, token=_token("control")),
    ]
    give_up = time.monotonic() + DEADLINE
    for make in clients:
        while True:
            client = make()
            try:
                await asyncio.wait_for(client.connect(), DEADLINE)
                break
            except (OSError, TimeoutError, ServerReplyError) as exc:
                refused = isinstance(exc, ServerReplyError) and exc.code != "connection_closed"
                if refused or time.monotonic() > give_up:
                    return fail(f"{type(client).__name__} on port {client.port}: {exc!r}")
                await asyncio.sleep(0.2)  # polling a server that is still starting
            finally:
                await client.close()
    print("ok: the robot, environment and control endpoints answer the handshake")
    return 0


def _token(endpoint: str) -> str | None:
    return os.environ.get(f"COMMSERVER_{endpoint.upper()}_TOKEN")


async def message(host: str, robot_port: int, env_port: int, world: str | None = None) -> int:
    """scout-1 sends to scout-2 in range; the environment ticks until it is delivered
    (all three in ``world``, or the default world)."""
    from commserver.client import EnvironmentClient, RobotClient
    from commserver.protocol.robot import Deliver

    robot_token, env_token = _token("robot"), _token("environment")
    positions = {"scout-1": [0.0, 0.0], "scout-2": [3.0, 4.0]}
    async with (
        RobotClient("scout-1", host=host, port=robot_port, token=robot_token, world=world) as one,
        RobotClient("scout-2", host=host, port=robot_port, token=robot_token, world=world) as two,
        EnvironmentClient(host, env_port, token=env_token, world=world) as env,
    ):
        await env.tick(1, positions=positions)
        await one.send("scout-2", {"hello": "from the host"})
        await one.ping()  # the server has taken the send
        for tick in range(2, 12):  # a delay of up to ten ticks still passes
            ack = await env.tick(tick)
            if ack.delivered:
                break
        got = await asyncio.wait_for(two.receive(), DEADLINE)
    if not isinstance(got, Deliver) or (got.from_, got.content) != (
        "scout-1",
        {"hello": "from the host"},
    ):
        return fail(f"scout-2 got {got!r}")
    print(f"ok: scout-1 -> scout-2 delivered at tick {got.received_tick}")
    return 0


async def worlds(host: str, robot: int, environment: int, control: int, workers: int) -> int:
    """Worlds made over control spread over the fleet's N workers (list_worlds says where
    each lives), and a hello naming one reaches it: a message is delivered there."""
    from commserver.client import ControlClient

    names = [f"probe-{i}" for i in range(1, workers + 1)]
    async with ControlClient(host, control, token=_token("control")) as panel:
        for seed, name in enumerate(names, 1):
            await panel.create_world(name, seed=seed)
        listed = {w["name"]: w.get("worker") for w in await panel.list_worlds()}
    if set(listed) != {"default", *names}:
        return fail(f"list_worlds shows {sorted(listed)}")
    expected = set(range(workers)) if workers > 1 else {None}  # one process: no workers
    if set(listed.values()) != expected:
        return fail(f"worlds on workers {listed}, expected each of {sorted(expected, key=str)}")
    far = names[0]  # default is on worker 0, so the first world made is on worker 1
    with contextlib.redirect_stdout(io.StringIO()) as said:
        if await message(host, robot, environment, world=far):
            return fail(f"in world {far}: {said.getvalue().strip()}")
    print(f"ok: {listed}; a message in {far} (worker {listed[far]}) delivered")
    return 0


def http(url: str) -> int:
    """Any HTTP answer to GET (an error status is still the HTTP server answering)."""
    import urllib.error
    import urllib.request

    try:
        with urllib.request.urlopen(url, timeout=DEADLINE) as response:
            status = response.status
    except urllib.error.HTTPError as exc:
        status = exc.code
    except OSError as exc:
        return fail(f"GET {url}: {exc}")
    print(f"ok: GET {url} answered {status}")
    return 0


async def hold(host: str, robot_port: int) -> int:
    """A connected robot; succeeds when the server says it is shutting down."""
    from commserver.client import RobotClient
    from commserver.exceptions import ServerReplyError

    async with RobotClient("holder", host=host, port=robot_port, token=_token("robot")) as robot:
        print("connected", flush=True)
        try:
            while True:
                await robot.receive()
        except ServerReplyError as exc:
            code = exc.code
    if code != "shutting_down":
        return fail(f"the connection ended with {code}, not shutting_down")
    print("ok: the robot was told shutting_down")
    return 0


def json_lines(text: str, workers: int = 1) -> int:
    """Every log line is a JSON object with an event; the three endpoints said listening;
    with N > 1 workers, each was started and stopped, and the front stopped last."""
    events: list[dict[str, object]] = []
    for number, line in enumerate(text.splitlines(), 1):
        try:
            event = json.loads(line)
        except json.JSONDecodeError:
            return fail(f"log line {number} is not JSON: {line[:200]!r}")
        if not isinstance(event, dict) or "event" not in event:
            return fail(f"log line {number} has no event: {line[:200]!r}")
        events.append(event)
    listening = {str(e.get("endpoint")) for e in events if e["event"] == "listening"}
    if not {"robot", "environment", "control"} <= listening:
        return fail(f"listening lines for {sorted(listening)}, expected the three endpoints")
    problem = _stop_order(events, workers)
    if problem:
        return fail(problem)
    print(f"ok: {len(events)} log lines, all JSON" + (f"; {_said(workers)}" if workers > 1 else ""))
    return 0


def _stop_order(events: list[dict[str, object]], workers: int) -> str | None:
    started = sorted(int(str(e["worker"])) for e in events if e["event"] == "worker_started")
    stopped = [e.get("worker") for e in events if e["event"] == "stopped"]
    if workers == 1:
        return None if (started, stopped) == ([], [None]) else f"one server: {started} {stopped}"
    if started != list(range(workers)):
        return f"workers started: {started}, expected {list(range(workers))}"
    if sorted(map(str, stopped[:-1])) != [str(i) for i in range(workers)] or stopped[-1:] != [None]:
        return f"stopped lines by worker {stopped}: expected each worker, then the front"
    return None


def _said(workers: int) -> str:
    return f"{workers} workers started and stopped, then the front"


def contents(pins: Sequence[str]) -> int:
    """Inside the image: no build leftovers, the license in the metadata, exactly the pins."""
    from importlib import metadata

    problems = [f"{p} exists" for p in ("/app", "/src", "/wheels", "/staging") if Path(p).exists()]
    problems += [f"{p} left over" for p in Path("/opt/venv").rglob("*.egg-info")]
    for tool in ("pip", "setuptools"):
        if any(d.metadata["Name"] == tool for d in metadata.distributions()):
            problems.append(f"{tool} is installed")
    license_files = [str(f) for f in metadata.files("commserver") or [] if "licenses/" in str(f)]
    if not license_files:
        problems.append("the commserver metadata has no license file")
    runtime = [pin.split("==") for pin in pins if not pin.startswith("setuptools==")]
    for name, version in runtime:
        installed = _version(metadata.version, name)
        if installed != version:
            problems.append(f"{name} is {installed}, constraints.txt pins {version}")
    if problems:
        return fail("; ".join(problems))
    print(f"ok: no leftovers, license {license_files[0]}, {len(runtime)} pins as installed")
    return 0


def _version(lookup: Callable[[str], str], name: str) -> str | None:
    try:
        return lookup(name)
    except Exception:  # PackageNotFoundError; kept broad so this runs on any Python
        return None


def main(argv: Sequence[str]) -> int:
    command, *args = argv
    if command == "ports":
        return asyncio.run(ports(args[0], *map(int, args[1:4])))
    if command == "message":
        return asyncio.run(message(args[0], int(args[1]), int(args[2])))
    if command == "http":
        return http(args[0])
    if command == "hold":
        return asyncio.run(hold(args[0], int(args[1])))
    if command == "worlds":
        return asyncio.run(worlds(args[0], *map(int, args[1:5])))
    if command == "json-lines":
        return json_lines(sys.stdin.read(), *map(int, args[:1]))
    if command == "contents":
        return contents(args)
    return fail(f"unknown check {command!r}")


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
