"""The server's health while it is fuzzed or soaked: a robot pair, counters, identities.

A check puts the system parameters back to their defaults (fuzzed control frames
change them), has ``health-a`` send to ``health-b`` and times the delivery, reads
``stats`` (both accounting identities, the error counters), and the process's RSS,
fds and tracebacks.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field
from typing import Any

from commserver.tools.fuzz.generate import HEALTH_NAMES
from commserver.tools.fuzz.http_fuzz import http_health
from commserver.tools.fuzz.wire import ANSWER_TIMEOUT, Answer, Conn
from commserver.tools.process import ServerProcess

RESTORE: tuple[tuple[str, dict[str, Any]], ...] = (
    ("startup_all_links", {}),
    ("set_range", {"range": None}),
    ("set_delay", {"delay": 0}),
    ("set_delivery_prob", {"prob": None}),
)


@dataclass
class Check:
    """One health check's figures and what was wrong."""

    inputs: int
    latency_ms: float | None
    identities: bool | None  # None: the stats could not be read
    errors: dict[str, int]
    rss_mb: float
    fds: int
    tracebacks: int
    problems: list[str] = field(default_factory=list)
    robots: int = 0  # registered (records stay for a resume)
    pending: int = 0  # copies queued (bounded per robot by the queue limit)
    http_ms: float | None = None  # GET /api/system, when the HTTP face is on


def identities_hold(stats: dict[str, Any]) -> bool:
    """messages.accepted == fanned_out + rejected; copies.created == delivered + pending +
    dropped."""
    m, c = stats["messages"], stats["copies"]
    messages = m["accepted"] == m["fanned_out"] + sum(m["rejected"].values())
    copies = c["created"] == c["delivered"] + c["pending"] + sum(c["dropped"].values())
    return bool(messages and copies)


class Health:
    """Keeps the pair and a control connection open between checks."""

    def __init__(self, server: ServerProcess) -> None:
        self.server = server
        self._ids = itertools.count()
        self.pair: dict[str, Conn] = {}
        self.panel: Conn | None = None
        self.internal_errors = 0
        self.pair_removed = 0  # times a control op (reset) removed the pair: reconnected

    def check(self, inputs: int) -> Check:
        """Restore the parameters, exchange one message, read the stats and /proc."""
        problems: list[str] = []
        stats: dict[str, Any] = {}
        latency = None
        try:
            for op, args in RESTORE:
                self.request(op, args)
            latency = self.exchange()
            stats = self.request("stats", {})
        except HealthError as exc:
            problems.append(str(exc))
        http_ms = None
        if "http" in self.server.ports:
            try:
                http_ms = http_health(self.server.ports["http"])
            except RuntimeError as exc:
                problems.append(str(exc))
        errors = stats.get("server", {}).get("counters", {})
        errors = {k: v for k, v in errors.items() if k.startswith("errors.")}
        identities = identities_hold(stats) if stats else None
        if identities is False:
            problems.append("an accounting identity does not hold")
        internal = errors.get("errors.internal_error", 0)
        if internal > self.internal_errors:  # new ones only: each is reported once
            problems.append(f"errors.internal_error rose to {internal}")
            self.internal_errors = internal
        tracebacks = self.server.log.scan()
        if tracebacks:
            problems.append(f"{tracebacks} traceback(s) in the server log")
        if not self.server.alive():
            problems.append("the server process exited")
            return Check(inputs, latency, identities, errors, 0.0, 0, tracebacks, problems)
        rss, fds = self.server.rss_mb(), self.server.fds()
        check = Check(inputs, latency, identities, errors, rss, fds, tracebacks, problems)
        if stats:
            check.robots, check.pending = stats["robots"], stats["copies"]["pending"]
        check.http_ms = http_ms
        return check

    def request(self, op: str, args: dict[str, Any]) -> Any:
        """One control request on the kept connection; its result."""
        if self.panel is None or not self.panel.open:
            self.panel = self._connect("control", {"type": "hello"})
        rid = f"health-{next(self._ids)}"
        self.panel.send_frame({"type": "request", "id": rid, "op": op, "args": args})
        answer = Answer()
        self.panel.read_until(lambda f: f.get("id") == rid, answer, ANSWER_TIMEOUT)
        frame = answer.frames[-1] if answer.frames else {}
        if frame.get("id") != rid or not frame.get("ok"):
            raise HealthError(f"control {op} failed: {frame or 'no answer'}")
        return frame.get("result")

    def exchange(self) -> float:
        """health-a sends to health-b; milliseconds until b has it."""
        try:
            a, b = self._pair_ready()
        except PairRemoved:
            a, b = self._pair_ready()  # removed once by a control op: a second try
        return self._timed_send(a, b)

    def _pair_ready(self) -> tuple[Conn, Conn]:
        a, b = (self._robot(name) for name in HEALTH_NAMES)
        for conn in (a, b):  # read what fuzzed broadcasts left for them
            self._ping(conn)
        return a, b

    def _timed_send(self, a: Conn, b: Conn) -> float:
        marker = f"check-{next(self._ids)}"
        start = time.perf_counter()
        a.send_frame({"type": "send", "to": HEALTH_NAMES[1], "content": marker})
        answer = Answer()
        b.read_until(
            lambda f: f.get("type") == "deliver" and f.get("content") == marker,
            answer,
            ANSWER_TIMEOUT,
        )
        if not answer.frames or answer.frames[-1].get("content") != marker:
            raise HealthError("the healthy pair was not served")
        return (time.perf_counter() - start) * 1000

    def _ping(self, conn: Conn) -> None:
        pid = next(self._ids)
        answer = Answer()
        conn.send_frame({"type": "ping", "id": pid})
        conn.read_until(lambda f: f.get("type") == "pong" and f.get("id") == pid, answer, 10)
        if answer.closed and answer.frames and answer.frames[-1].get("code") == "removed":
            # A fuzzed control frame may remove every robot (reset): expected, rejoin.
            self.pair_removed += 1
            self.pair.clear()
            raise PairRemoved
        if answer.closed or answer.timed_out:
            raise HealthError("a robot of the healthy pair lost its connection")

    def _robot(self, name: str) -> Conn:
        conn = self.pair.get(name)
        if conn is None or not conn.open:
            hello = {"type": "hello", "name": name, "comm_type": 7}
            conn = self.pair[name] = self._connect("robot", hello)
        return conn

    def _connect(self, endpoint: str, hello: dict[str, Any]) -> Conn:
        conn = Conn(self.server.ports[endpoint])
        conn.send_frame(hello)
        answer = Answer()
        conn.read_until(lambda f: True, answer, ANSWER_TIMEOUT)
        if not answer.frames or answer.frames[0].get("type") != "welcome":
            raise HealthError(f"the {endpoint} endpoint refused the health check: {answer}")
        return conn

    def close(self) -> None:
        for conn in [*self.pair.values(), *([self.panel] if self.panel else [])]:
            conn.close()


class HealthError(Exception):
    """The health check could not do its part."""


class PairRemoved(HealthError):
    """A control op removed the health pair (not a finding: it is rejoined)."""
