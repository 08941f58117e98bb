"""Fixtures for the bridge examples: a server on an internal clock, IP mode's
namespaces, the UDP bridge; each removed by its finaliser, even when a test fails."""

from __future__ import annotations

import json
import os
import secrets
import shutil
import subprocess
import sys
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from commserver.tools.process import ServerProcess, launch

CLOCK = "0.01"  # seconds per tick: 10 ms
SUBNET = "10.213.7.0/24"  # private, and checked against the host's interfaces by net up
START_TIMEOUT = 30.0


def netns_unavailable() -> str | None:
    """Why IP mode cannot run here, or None."""
    if os.geteuid() != 0:
        return "IP mode needs root (network namespaces, TUN devices)"
    if not os.path.exists("/dev/net/tun"):
        return "no /dev/net/tun"
    if shutil.which("ip") is None:
        return "no 'ip' command (Debian: iproute2)"
    probe = f"csprobe-{secrets.token_hex(3)}"
    made = subprocess.run(["ip", "netns", "add", probe], capture_output=True, check=False)
    if made.returncode != 0:
        return f"cannot create a network namespace: {made.stderr.decode().strip()}"
    subprocess.run(["ip", "netns", "delete", probe], check=False)
    return None


def commserver(*args: str) -> list[str]:
    return [sys.executable, "-m", "commserver", *args]


def read_line(
    process: subprocess.Popen[str],
    marker: str,
    timeout: float = START_TIMEOUT,
    log: Path | None = None,
) -> str:
    """The first stdout line of ``process`` containing ``marker`` (fails if it exits
    first, or after ``timeout`` seconds: a timer kills it, which ends the read)."""
    assert process.stdout is not None
    watchdog = threading.Timer(timeout, process.kill)
    watchdog.start()
    try:
        while line := process.stdout.readline():
            if marker in line:
                return line
    finally:
        watchdog.cancel()
    stop(process)
    said = log.read_text() if log is not None else ""
    raise AssertionError(f"no {marker!r} line from {process.args!r}: exit {process.poll()}: {said}")


def stop(process: subprocess.Popen[str]) -> None:
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(15)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
    if process.stdout is not None:
        process.stdout.close()


@pytest.fixture
def server(tmp_path: Path, request: pytest.FixtureRequest) -> Iterator[ServerProcess]:
    """``commserver serve --clock 0.01`` on ephemeral ports, no HTTP (more flags by
    indirect parametrization)."""
    extra: tuple[str, ...] = getattr(request, "param", ())
    process = launch(tmp_path / "server.log", ("--clock", CLOCK, *extra), http=False)
    try:
        yield process
    finally:
        process.stop()


@dataclass
class Net:
    """A running ``net up``: its prefix and run dir, for ``net exec``."""

    prefix: str
    run_dir: Path
    addresses: dict[str, str]
    process: subprocess.Popen[str]

    def finish(self) -> str:
        """Stop ``net up``; its last line (each robot's counts)."""
        self.process.terminate()
        assert self.process.stdout is not None
        lines = self.process.stdout.read().splitlines()
        self.process.wait(30)
        return lines[-1] if lines else ""

    def exec(self, robot: str, *cmd: str) -> list[str]:
        return commserver("net", "exec", "--prefix", self.prefix, robot, "--", *cmd)

    def run(self, robot: str, *cmd: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            self.exec(robot, *cmd), capture_output=True, text=True, timeout=timeout, check=False
        )


def net_down(prefix: str, run_dir: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        commserver("net", "down", "--prefix", prefix, "--run-dir", str(run_dir)),
        capture_output=True,
        text=True,
        check=False,
    )


@pytest.fixture
def net(server: ServerProcess, tmp_path: Path) -> Iterator[Net]:
    """``net up`` for robots r1 and r2; ``net down`` afterwards, whatever happened."""
    if reason := netns_unavailable():
        pytest.skip(reason)
    prefix, run_dir = f"t{secrets.token_hex(2)}-", tmp_path / "run"
    log = (tmp_path / "net-up.log").open("w")
    up = subprocess.Popen(
        commserver(
            "net", "up", "--robots", "r1,r2", "--subnet", SUBNET, "--port",
            str(server.ports["robot"]), "--prefix", prefix, "--run-dir", str(run_dir),
        ),
        stdout=subprocess.PIPE,
        stderr=log,
        text=True,
    )  # fmt: skip
    log.close()
    try:
        line = read_line(up, "ready:", log=tmp_path / "net-up.log")
        pairs = line.split("ready:")[1].split(" mtu")[0].split(",")
        addresses = dict(pair.strip().split("=") for pair in pairs)
        yield Net(prefix, run_dir, addresses, up)
    finally:
        stop(up)
        down = net_down(prefix, run_dir)
        assert down.returncode == 0, down.stderr
        left = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True, check=False)
        assert prefix not in left.stdout, left.stdout


@pytest.fixture
def udp_bridge(
    server: ServerProcess, tmp_path: Path
) -> Iterator[Callable[[str], dict[str, dict[str, int]]]]:
    """Start ``commserver bridge udp`` on a config's text; its ports (robot -> to -> port)."""
    started: list[subprocess.Popen[str]] = []

    def start(config: str) -> dict[str, dict[str, int]]:
        path, log = tmp_path / "bridge.toml", tmp_path / "bridge.log"
        path.write_text(config)
        with log.open("w") as err:
            process = subprocess.Popen(
                commserver("bridge", "udp", str(path), "--port", str(server.ports["robot"])),
                stdout=subprocess.PIPE,
                stderr=err,
                text=True,
            )
        started.append(process)
        line = read_line(process, "ready:", log=log)
        ports: dict[str, dict[str, int]] = json.loads(line.split("ready:", 1)[1])
        return ports

    try:
        yield start
    finally:
        for process in started:
            stop(process)
