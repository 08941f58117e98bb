"""Drive the fuzzer: inputs to every endpoint in turn, health checks, findings, a report.

A *finding* is an input after which the server answered ``internal_error``, sent a
frame that is not a msgpack map, neither answered nor closed in time, or closed
without saying why; or a health check that failed (the pair not served, an identity
broken, a traceback in the log, the process gone).  Each is saved as the raw bytes
its connection sent, with a JSON note and the command that replays it.
"""

from __future__ import annotations

import json
import random
import statistics
import sys
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from commserver.protocol.framing import DEFAULT_MAX_FRAME_BYTES
from commserver.tools import memtrace
from commserver.tools.fuzz.generate import FuzzInput, Generator, Pools
from commserver.tools.fuzz.health import Check, Health
from commserver.tools.fuzz.http_fuzz import HttpGenerator, HttpSession
from commserver.tools.fuzz.wire import Answer, Conn, Session
from commserver.tools.process import ServerProcess

FLEET = 70  # names registered before fuzzing: above the grid index threshold (64)
MAX_SAVED = 200  # findings written to disk at most (all are counted)


@dataclass
class Endpoint:
    """One fuzzed endpoint: how inputs are made and sent."""

    name: str
    generator: Generator | HttpGenerator
    session: Session | HttpSession
    conn: Conn | None = None


def framed(name: str, rng: random.Random, pools: Pools, port: int, max_frame: int) -> Endpoint:
    """An endpoint speaking length-prefixed msgpack frames (the three TCP endpoints)."""
    return Endpoint(name, Generator(name, rng, pools, max_frame), Session(name, port))


def http(name: str, rng: random.Random, pools: Pools, port: int, _max_frame: int) -> Endpoint:
    """The HTTP endpoint: requests, raw bytes and WebSocket exchanges (http_fuzz.py)."""
    return Endpoint(name, HttpGenerator(name, rng, pools), HttpSession(name, port))


# The endpoints fuzzed, in turn: one row each, its name as the server logs it when
# listening, and a factory whose generator makes its inputs and whose session sends
# them (the HTTP session turns a 500 into a frame with code internal_error, so the
# same findings apply).  An endpoint the server does not listen on is skipped (an
# older --server-source without the HTTP face).
ENDPOINTS: dict[str, Callable[[str, random.Random, Pools, int, int], Endpoint]] = {
    "robot": framed,
    "environment": framed,
    "control": framed,
    "http": http,
}


def problems_of(fuzz_input: FuzzInput, answer: Answer) -> list[str]:
    """What was wrong with the server's answer to one input (empty: nothing)."""
    found = []
    for frame in answer.frames:
        error = frame.get("error") if frame.get("type") == "response" else frame
        if isinstance(error, dict) and error.get("code") == "internal_error":
            found.append("internal_error")
    if answer.undecodable:
        found.append("undecodable_server_frame")
    if answer.timed_out:
        found.append("no_answer")
    if answer.closed and fuzz_input.kind != "raw" and not _explained(fuzz_input, answer):
        found.append("silent_close")
    return found


def _explained(fuzz_input: FuzzInput, answer: Answer) -> bool:
    # A close is explained by a final error frame, or by the robot's own bye.
    if answer.frames and answer.frames[-1].get("type") == "error":
        return True
    return fuzz_input.label.startswith("bye") and "type" not in fuzz_input.label


@dataclass
class Report:
    """What a run did and found."""

    inputs: Counter[str] = field(default_factory=Counter)
    kinds: Counter[str] = field(default_factory=Counter)
    findings: Counter[str] = field(default_factory=Counter)
    checks: list[Check] = field(default_factory=list)
    connections: int = 0
    seconds: float = 0.0
    saved: list[str] = field(default_factory=list)
    memory: dict[str, Any] = field(default_factory=dict)  # --tracemalloc's snapshots

    def summary(self) -> dict[str, Any]:
        """The figures a person reads (the README quotes these)."""
        latencies = [c.latency_ms for c in self.checks if c.latency_ms is not None]
        last = self.checks[-1] if self.checks else None
        return {
            "inputs": dict(self.inputs),
            "inputs_total": sum(self.inputs.values()),
            "kinds": dict(self.kinds),
            "connections": self.connections,
            "seconds": round(self.seconds, 1),
            "findings": dict(self.findings),
            "checks": len(self.checks),
            "checks_failed": sum(bool(c.problems) for c in self.checks),
            "identities_held": all(c.identities is not False for c in self.checks),
            "identities_unread": sum(c.identities is None for c in self.checks),
            "pair_latency_ms_max": round(max(latencies), 2) if latencies else None,
            "pair_latency_ms_median": round(statistics.median(latencies), 2) if latencies else None,
            "rss_mb_first_last_max": _first_last_max([c.rss_mb for c in self.checks]),
            "fds_first_last_max": _first_last_max([float(c.fds) for c in self.checks]),
            "tracebacks": sum(c.tracebacks for c in self.checks),
            # One row per tenth of the run: does memory follow what the model holds?
            "trend": [
                {"inputs": c.inputs, "rss_mb": round(c.rss_mb, 1), "fds": c.fds}
                | {"robots": c.robots, "pending_copies": c.pending}
                for c in self.checks[:: max(1, len(self.checks) // 10)]
            ],
            "error_counters": last.errors if last else {},
            "saved": self.saved[:10],
        } | ({"tracemalloc": self.memory} if self.memory else {})


def _first_last_max(values: list[float]) -> list[float]:
    return [round(values[0], 1), round(values[-1], 1), round(max(values), 1)] if values else []


class Fuzzer:
    """Inputs round-robin over the endpoints of one server, checked every ``check_every``."""

    def __init__(
        self,
        server: ServerProcess,
        out: Path,
        seed: int = 0,
        check_every: int = 1000,
        max_frame: int = DEFAULT_MAX_FRAME_BYTES,
        *,
        trace: bool = False,
        progress: bool = False,
    ) -> None:
        self.server = server
        self.out = out
        self.check_every = check_every
        self.report = Report()
        self.health = Health(server)
        self.recent: list[str] = []  # labels of the last inputs (suspects of a traceback)
        self.progress = progress
        self.trace = trace  # snapshots after the first check, at the end, and collected
        self.snapshots: list[Path] = []
        self.pools = pools = Pools()
        self.endpoints = [
            factory(name, random.Random(f"{seed}-{name}"), pools, server.ports[name], max_frame)
            for name, factory in ENDPOINTS.items()
            if name in server.ports
        ]

    def run(self, per_endpoint: int) -> Report:
        """``per_endpoint`` inputs to each endpoint; the report."""
        start = time.monotonic()
        self.register_fleet(Pools().names[:FLEET])
        self.checkpoint(0)
        for i in range(1, per_endpoint + 1):
            for endpoint in self.endpoints:
                self.step(endpoint, endpoint.generator.next())
            if i % self.check_every == 0 or i == per_endpoint:
                self.checkpoint(i * len(self.endpoints))
        if self.trace:
            self.snapshots += [self.server.snapshot(), self.server.snapshot(collect=True)]
            self.report.memory = memtrace.summary(self.snapshots)
        self.report.connections = sum(e.session.connections for e in self.endpoints)
        self.report.seconds = time.monotonic() - start
        self.health.close()
        for endpoint in self.endpoints:
            if endpoint.conn is not None:
                endpoint.conn.close()
        return self.report

    def register_fleet(self, names: list[str]) -> None:
        """Register (then leave) robots, so range-limited broadcasts use the grid index."""
        robot = next(e for e in self.endpoints if e.name == "robot")
        for name in names:
            conn = robot.session.open_conn()
            conn.send_frame({"type": "hello", "name": name, "comm_type": 7})
            conn.read_until(lambda f: True, Answer(), 10)
            conn.close()

    def step(self, endpoint: Endpoint, fuzz_input: FuzzInput) -> None:
        """Send one input and note what was wrong."""
        self.report.inputs[endpoint.name] += 1
        self.report.kinds[fuzz_input.kind] += 1
        self.recent = [*self.recent[-19:], f"{endpoint.name}: {fuzz_input.label}"]
        answer, conn = self.send(endpoint, fuzz_input)
        for problem in problems_of(fuzz_input, answer):
            self.found(problem, fuzz_input, answer, conn)

    def send(self, endpoint: Endpoint, fuzz_input: FuzzInput) -> tuple[Answer, Conn]:
        session = endpoint.session
        if fuzz_input.kind == "raw":
            return session.raw(fuzz_input.data)
        if fuzz_input.kind == "first":
            if endpoint.conn is not None:  # one environment at a time: make room
                endpoint.conn.close()
            endpoint.conn = session.open_conn()
        elif endpoint.conn is None or not endpoint.conn.open:
            endpoint.conn = self.reconnect(endpoint)
        conn = endpoint.conn
        answer = session.exchange(conn, fuzz_input.data)
        if answer.closed or answer.timed_out:
            conn.close()
            endpoint.conn = None
        return answer, conn

    def reconnect(self, endpoint: Endpoint) -> Conn:
        """The endpoint's session again (a robot under the next pool name that is free)."""
        rng = endpoint.generator.rng
        for _ in range(20):
            name = rng.choice(self.pools.names)
            conn = endpoint.session.connect(name)
            if conn is not None:
                self.pools.active = name
                return conn
        raise RuntimeError(f"the {endpoint.name} endpoint refused 20 valid hellos in a row")

    def checkpoint(self, inputs: int) -> None:
        check = self.health.check(inputs)
        if self.progress:  # one line per check as it happens: the RSS curve of a long run
            print(json.dumps(_progress(check)), file=sys.stderr, flush=True)
        if self.trace and inputs == self.check_every * len(self.endpoints):
            # Warmed up: the baseline, after a full collection so that only what is
            # held counts (the end is taken both ways: garbage waiting, and held).
            self.snapshots.append(self.server.snapshot(collect=True))
        self.report.checks.append(check)
        for problem in check.problems:
            self.found(f"health: {problem}", None, None, None)

    def found(
        self, problem: str, fuzz_input: FuzzInput | None, answer: Answer | None, conn: Conn | None
    ) -> None:
        """Count a finding; save it as raw bytes with a note and a replay command."""
        number = sum(self.report.findings.values())
        self.report.findings[problem] += 1
        if number >= MAX_SAVED:
            return
        self.out.mkdir(parents=True, exist_ok=True)
        stem = self.out / f"finding-{number:04d}"
        note: dict[str, Any] = {"problem": problem, "recent_inputs": self.recent}
        if fuzz_input is not None and conn is not None and answer is not None:
            stem.with_suffix(".bin").write_bytes(bytes(conn.sent))
            note |= {
                "endpoint": fuzz_input.endpoint,
                "kind": fuzz_input.kind,
                "label": fuzz_input.label,
                "input_hex": fuzz_input.data[:4096].hex(),
                "answer": {**asdict(answer), "frames": [_printable(f) for f in answer.frames]},
                "replay": f"scripts/fuzz --replay {stem.with_suffix('.bin')}",
            }
        else:
            note["server_log_excerpts"] = self.server.log.excerpts[-5:]
        stem.with_suffix(".json").write_text(json.dumps(note, indent=2, default=repr))
        self.report.saved.append(str(stem.with_suffix(".json")))


def _progress(check: Check) -> dict[str, Any]:
    return {
        "inputs": check.inputs,
        "rss_mb": round(check.rss_mb, 1),
        "fds": check.fds,
        "robots": check.robots,
        "pair_ms": None if check.latency_ms is None else round(check.latency_ms, 2),
        "http_ms": None if check.http_ms is None else round(check.http_ms, 2),
        "problems": check.problems,
    }


def _printable(frame: dict[Any, Any]) -> dict[str, Any]:
    return {str(k): repr(v)[:300] for k, v in frame.items()}
