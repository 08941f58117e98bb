"""The processes under test: commserver and the bare relay, with their CPU and memory."""

from __future__ import annotations

import asyncio
import contextlib
import functools
import os
import random
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

CLK_TCK = os.sysconf("SC_CLK_TCK")
PAGE = os.sysconf("SC_PAGE_SIZE")
_live: set[subprocess.Popen[bytes]] = set()  # children started and not yet reaped


def spawn(cmd: list[str], **options: Any) -> subprocess.Popen[bytes]:
    """Start a child in its own process group, kept in a registry until it is reaped.

    Its own group: a Ctrl-C in the terminal reaches only the benchmark, which stops
    its children in order, and stopping a child stops what it started in turn (a
    fleet's workers; valgrind's guest is the child itself).  ``stop_all`` reaps
    whatever is left when the benchmark ends, however it ends.
    """
    process = subprocess.Popen(cmd, process_group=0, **options)
    _live.add(process)
    print(f"bench: started {Path(cmd[0]).name} (pid {process.pid})", file=sys.stderr, flush=True)
    return process


def reap(process: subprocess.Popen[bytes], timeout: float) -> None:
    """SIGTERM, ``timeout`` seconds for a clean exit, then SIGKILL; to the child's whole
    group if ``spawn`` started it (another script's own Popen gets the signals alone)."""
    _signal(process, signal.SIGTERM)
    try:
        process.wait(timeout)
    except subprocess.TimeoutExpired:
        _signal(process, signal.SIGKILL)
        process.wait()
    _signal(process, signal.SIGKILL)  # anything it started that outlived it
    _live.discard(process)


def stop_all(timeout: float = 5.0) -> None:
    """Reap every child still running (the benchmark was interrupted)."""
    for process in list(_live):
        reap(process, timeout)


def _signal(process: subprocess.Popen[bytes], signum: int) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        if process in _live:
            os.killpg(process.pid, signum)  # the group's id is the child's pid
        elif process.poll() is None:
            process.send_signal(signum)


_handed_out: set[int] = set()  # ports free_port already gave: never twice in one run


def free_port() -> int:
    """A port nobody holds right now, below the kernel's ephemeral range.

    Below it because a port from ``bind(0)`` lies inside that range, where any
    outgoing connection (the benchmark's own peers) may take it as its local port
    between this call and the server's bind, which then fails "address in use".
    """
    low = _ephemeral_low()
    for _ in range(1000):
        port = random.randrange(max(1024, low - 12000), low)
        if port not in _handed_out and _bindable(port):
            _handed_out.add(port)
            return port
    raise OSError(f"no free port found below {low}")


@functools.cache  # the kernel's setting, read once per run
def _ephemeral_low() -> int:
    try:
        return int(Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return 32768  # Linux's default


def _bindable(port: int) -> bool:
    with socket.socket() as sock:
        try:
            sock.bind(("127.0.0.1", port))
        except OSError:
            return False
        return True


@dataclass
class Target:
    """A server process under test: commserver or the relay."""

    name: str
    process: subprocess.Popen[bytes]
    robot_port: int
    environment_port: int | None = None
    control_port: int | None = None
    notes: dict[str, float] = field(default_factory=dict)  # side figures of a workload

    def cpu_seconds(self) -> float:
        """User + system CPU of the process so far (from /proc)."""
        fields = Path(f"/proc/{self.process.pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / CLK_TCK

    def rss_mb(self) -> float:
        """Resident memory of the process in MB."""
        pages = int(Path(f"/proc/{self.process.pid}/statm").read_text().split()[1])
        return pages * PAGE / 1e6

    def stop(self, timeout: float = 10.0) -> None:
        """Terminate and reap (``timeout`` seconds for a clean exit, then kill)."""
        reap(self.process, timeout)


class ExitedBeforeListening(OSError):
    """The child exited before it listened: on a shared machine, most often because
    another program took one of its ports after ``free_port`` found it free."""


async def wait_listening(
    port: int, deadline: float = 20.0, process: subprocess.Popen[bytes] | None = None
) -> None:
    """Until something accepts on the port (the child process has started); with
    ``process``, ``ExitedBeforeListening`` at once if that child has exited."""
    start = time.monotonic()
    while True:
        try:
            _reader, writer = await asyncio.open_connection("127.0.0.1", port)
            writer.close()
            return
        except OSError:
            if process is not None and process.poll() is not None:
                raise ExitedBeforeListening(
                    f"the server exited (status {process.returncode}) before it listened"
                    f" on port {port}"
                ) from None
            if time.monotonic() - start > deadline:
                raise
            await asyncio.sleep(0.05)  # a child process start-up; nothing to await on


def serve_command(
    robot: int,
    environment: int,
    control: int,
    *flags: str,
    python: str = sys.executable,
    python_args: tuple[str, ...] = (),
) -> list[str]:
    """``python -m commserver serve`` on these ports with room for every workload (big
    outboxes and frames, warnings only), then ``flags``: the command line the benchmark,
    scripts/bench_panel.py and scripts/run_vs_server.py start their server with."""
    ports = ["--robot-port", str(robot), "--environment-port", str(environment)]
    ports += ["--control-port", str(control)]
    room = ["--log-level", "warning", "--max-outbox-frames", "100000"]
    room += ["--max-frame-bytes", str(16 << 20)]
    return [python, *python_args, "-m", "commserver", "serve", *ports, *room, *flags]


def launch_commserver(
    loop_kind: str,
    python_args: tuple[str, ...] = (),
    *,
    python: str = sys.executable,
    prefix: tuple[str, ...] = (),
    name: str = "commserver",
) -> Target:
    """commserver in its own process with room for every workload.

    ``python_args`` go to the interpreter first (``scripts/profile.py`` runs it under
    cProfile that way); ``python`` is another build's interpreter (``--against``);
    ``prefix`` runs the interpreter under a tool (``valgrind`` for ``--instructions``).
    """
    robot, environment, control = (free_port() for _ in range(3))
    cmd = [
        *prefix,
        *serve_command(robot, environment, control, python=python, python_args=python_args),
    ]
    # A fixed hash seed makes the instruction count of a run repeatable.  HTTP off: the
    # benchmark measures the robot path (scripts/bench_panel.py the panel); by variable,
    # not flag, since an --against build from before the HTTP face has no such flag.
    env = dict(os.environ, COMMSERVER_LOOP=loop_kind, PYTHONHASHSEED="0", COMMSERVER_HTTP_PORT="")
    # Run from / so another build's interpreter never imports this checkout's sources,
    # and without PYTHONPATH: with it set (a worktree's sources), the --against build's
    # interpreter imported those too, and "REV" measured this tree again.
    if python != sys.executable:
        env.pop("PYTHONPATH", None)
    process = spawn(cmd, env=env, cwd="/")
    return Target(name, process, robot, environment, control)


def launch_relay(loop_kind: str, prefix: tuple[str, ...] = ()) -> Target:
    """The bare relay in its own process, on the same kind of event loop."""
    port = free_port()
    process = spawn(
        [*prefix, sys.executable, "-m", "commserver.relay", str(port), loop_kind],
        stdout=subprocess.DEVNULL,
        env=dict(os.environ, PYTHONHASHSEED="0"),
    )
    return Target("relay", process, port)


@dataclass
class Row:
    """One figure of the table: every target, the ratios and the target it is held to.

    ``against`` is the other build's figure (``--against REV``); ``ratio`` is
    commserver / relay and ``vs_against`` commserver / the other build.
    """

    workload: str
    figure: str
    commserver: float
    relay: float | None
    target: str = ""
    ratio: float | None = field(default=None)
    against: float | None = None
    vs_against: float | None = None


@dataclass
class Targets:
    """This checkout's server, optionally another build's, and the relay."""

    server: Target
    relay: Target
    other: Target | None = None

    def servers(self) -> list[Target]:
        """The commserver processes (this build first)."""
        return [self.server] + ([self.other] if self.other else [])

    def all(self) -> list[Target]:
        """Every process, servers first, relay last."""
        return [*self.servers(), self.relay]
