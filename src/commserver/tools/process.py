"""A commserver process under test (fuzz and soak): on ephemeral ports, its log watched.

The log (JSON lines on stderr, to a file) gives the ports it listens on and is
scanned for tracebacks, which ``errors.internal_error`` does not count when asyncio
itself logs them (a failed ``data_received``).  /proc gives its RSS and open fds.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

ENDPOINTS = ("robot", "environment", "control")
TRACEBACK_MARKERS = ("Traceback (most recent call last)", "Fatal error")
START_TIMEOUT = 30.0  # seconds for a loaded machine to start the child


@dataclass
class LogWatch:
    """Reads a growing log file from where it left off and counts tracebacks."""

    path: Path
    offset: int = 0
    tracebacks: int = 0
    excerpts: list[str] = field(default_factory=list)

    def scan(self) -> int:
        """Tracebacks found since the last scan (their lines kept in ``excerpts``)."""
        with self.path.open("rb") as log:
            log.seek(self.offset)
            chunk = log.read()
        end = chunk.rfind(b"\n") + 1  # a half-written last line waits for the next scan
        self.offset += end
        found = 0
        for line in chunk[:end].decode(errors="replace").splitlines():
            if any(marker in line for marker in TRACEBACK_MARKERS):
                found += 1
                if len(self.excerpts) < 20:
                    self.excerpts.append(line[:2000])
        self.tracebacks += found
        return found


@dataclass
class ServerProcess:
    """A ``commserver serve`` child process and what it listens on."""

    process: subprocess.Popen[bytes]
    log: LogWatch
    ports: dict[str, int]
    trace_dir: Path | None = None  # where memtrace snapshots go (None: not traced)
    snapshots: int = 0

    @property
    def pid(self) -> int:
        return self.process.pid

    def rss_mb(self) -> float:
        """Resident memory in MB (from /proc)."""
        pages = int(Path(f"/proc/{self.pid}/statm").read_text().split()[1])
        return pages * os.sysconf("SC_PAGE_SIZE") / 1e6

    def fds(self) -> int:
        """Open file descriptors."""
        return len(os.listdir(f"/proc/{self.pid}/fd"))

    def snapshot(self, collect: bool = False, timeout: float = 120.0) -> Path:
        """A tracemalloc snapshot of a server started with ``trace_dir`` (its JSON's path);
        after a full ``gc.collect()`` in the server if ``collect``."""
        assert self.trace_dir is not None, "launch(..., trace_dir=DIR) first"
        path = self.trace_dir / f"snap-{self.snapshots}.json"
        self.snapshots += 1
        self.process.send_signal(signal.SIGUSR2 if collect else signal.SIGUSR1)
        deadline = time.monotonic() + timeout
        while not path.exists():  # the server pickles its heap: seconds on a loaded machine
            if time.monotonic() > deadline or not self.alive():
                raise RuntimeError(f"no snapshot {path} from the server")
            time.sleep(0.1)
        return path

    def alive(self) -> bool:
        return self.process.poll() is None

    def stop(self) -> int:
        """SIGTERM (an orderly shutdown), then the exit code."""
        self.process.terminate()
        try:
            return self.process.wait(30)
        except subprocess.TimeoutExpired:
            self.process.kill()
            return self.process.wait()


def stop_on_sigterm() -> None:
    """Let SIGTERM unwind like Ctrl-C, so the server child is stopped, not orphaned."""
    signal.signal(signal.SIGTERM, lambda _signum, _frame: sys.exit(143))


def launch(
    log_path: Path,
    extra: tuple[str, ...] = (),
    source: Path | None = None,
    trace_dir: Path | None = None,
    *,
    http: bool = True,
) -> ServerProcess:
    """Start ``commserver serve`` on ephemeral ports; return once all three listen.

    ``source``: another ``src`` directory to run (an older commit, to show that the
    fuzzer finds what it should).  ``trace_dir``: run it under tracemalloc, snapshots
    on demand there (``commserver.tools.memtrace``; ``ServerProcess.snapshot``).
    """
    cmd = [sys.executable, "-m", "commserver", "serve", "--log-format", "json"]
    cmd += [arg for endpoint in ENDPOINTS for arg in (f"--{endpoint}-port", "0")]
    # The HTTP face on an ephemeral port (its default, 7180, is fixed: a second server on
    # the machine would fail to start), with metrics on so /metrics renders; or off
    # (``http=False``).  An environment variable, not a flag, so a --server-source older
    # than the HTTP endpoint starts too.
    env = dict(os.environ, COMMSERVER_HTTP_PORT="0" if http else "")
    if http:
        env["COMMSERVER_METRICS_PORT"] = "0"
    required = (*ENDPOINTS, "http") if http else ENDPOINTS
    if source is not None:
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(source), env.get("PYTHONPATH")]))
    if trace_dir is not None:
        cmd[1:3] = ["-m", "commserver.tools.memtrace", str(trace_dir)]
        env["PYTHONTRACEMALLOC"] = "1"  # one frame per allocation: file:line sites
    log_file = log_path.open("wb")
    process = subprocess.Popen([*cmd, *extra], stderr=log_file, stdout=subprocess.DEVNULL, env=env)
    log_file.close()
    ports = _wait_for_ports(log_path, process, required)
    return ServerProcess(process, LogWatch(log_path), ports, trace_dir)


def _wait_for_ports(
    log_path: Path, process: subprocess.Popen[bytes], required: tuple[str, ...]
) -> dict[str, int]:
    deadline = time.monotonic() + START_TIMEOUT
    while time.monotonic() < deadline:
        ports = {}
        for line in log_path.read_text(errors="replace").splitlines():
            if '"listening"' in line:
                event = json.loads(line)
                ports[event["endpoint"]] = int(event["port"])
        if set(required) <= set(ports):
            return ports
        if process.poll() is not None:
            raise RuntimeError(f"the server exited with {process.returncode}: see {log_path}")
        time.sleep(0.05)  # a child process starting; there is nothing to wait on
    process.kill()
    raise RuntimeError(f"the server did not listen within {START_TIMEOUT} s: see {log_path}")
