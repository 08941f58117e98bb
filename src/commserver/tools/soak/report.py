"""A soak's samples and its summary: what a person reads to judge flat."""

from __future__ import annotations

import statistics
from collections import Counter
from dataclasses import dataclass, field
from typing import Any, Protocol


class _Process(Protocol):
    def alive(self) -> bool: ...


@dataclass
class Sample:
    """One interval's figures."""

    minute: float
    rss_mb: float
    fds: int
    tasks: int
    connections: int
    latency_ms: dict[str, float]
    identities: bool
    accepted: int
    delivered: int
    connects: int
    control_ops: int
    internal_errors: int
    tracebacks: int
    robots: int  # registered: a record (and its queue) stays while a robot is away
    pending: int  # copies queued, most for robots that are away (at most queue_limit each)


def percentiles(values: list[float]) -> dict[str, float]:
    """p50, p95, p99 and max of a window, in the same unit."""
    if len(values) < 2:
        return {}
    cuts = statistics.quantiles(values, n=100, method="inclusive")
    return {
        "p50": round(cuts[49], 2),
        "p95": round(cuts[94], 2),
        "p99": round(cuts[98], 2),
        "max": round(max(values), 2),
    }


class Run(Protocol):
    """What the summary reads from a soak (``load.Soak`` is one): its counts and its
    server process.  A protocol, so this module need not import the load."""

    @property
    def server(self) -> _Process: ...

    @property
    def tally(self) -> Tally: ...

    @property
    def probes_received(self) -> int: ...


def verdict(soak: Run, samples: list[Sample]) -> dict[str, Any]:
    """The summary and what was wrong (RSS and fds are reported; a person judges flat)."""
    problems = []
    if not all(s.identities for s in samples):
        problems.append("an accounting identity did not hold")
    if samples and samples[-1].internal_errors:
        problems.append("internal_error")
    if samples and samples[-1].tracebacks:
        problems.append("tracebacks in the server log")
    if not soak.server.alive():
        problems.append("the server process exited")
    return {
        "samples": len(samples),
        "rss_mb_first_last_max": _first_last_max([s.rss_mb for s in samples]),
        "fds_first_last_max": _first_last_max([float(s.fds) for s in samples]),
        "tasks_first_last_max": _first_last_max([float(s.tasks) for s in samples]),
        "latency_ms": percentiles(soak.tally.all_latencies),
        "probes_sent_received": [soak.tally.probes_sent, soak.probes_received],
        "connects": soak.tally.connects,
        "leaves": dict(soak.tally.leaves),
        "control": dict(soak.tally.control),
        "messages_accepted": samples[-1].accepted if samples else 0,
        "copies_delivered": samples[-1].delivered if samples else 0,
        "problems": problems,
    }


def _first_last_max(values: list[float]) -> list[float]:
    return [values[0], values[-1], max(values)] if values else []


@dataclass
class Tally:
    """What the load did (counted by the load itself)."""

    connects: int = 0
    leaves: Counter[str] = field(default_factory=Counter)
    control: Counter[str] = field(default_factory=Counter)
    probes_sent: int = 0
    latencies: list[float] = field(default_factory=list)
    all_latencies: list[float] = field(default_factory=list)
