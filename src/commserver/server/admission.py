"""Who gets a connection: each endpoint's connection limit and the fd reserve, and a
rate-limited log of the accept() calls that fail (EMFILE) meanwhile.

A connection is not taken while it would leave another endpoint fewer fds than its
floor (``FD_FLOOR`` connections) or the process fewer than ``FD_SPARE`` spare, both
scaled down under an fd limit too low to hold them (docs/reliability.md).
"""

from __future__ import annotations

import asyncio
import os
import resource
from collections import Counter
from collections.abc import Callable, Mapping
from typing import Any

import structlog

log = structlog.get_logger("commserver")
FD_FLOOR = 32  # connections each endpoint keeps for itself: no other may take their fds
FD_SPARE = 32  # fds kept for files, traces, a fleet's channels: never given to a peer
ACCEPT_LOG_EVERY = 10.0  # seconds between two log lines of failing accept() calls


def _fd_limit() -> int | None:
    soft, _hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    return None if soft == resource.RLIM_INFINITY else int(soft)


def _fds_open() -> int:
    try:
        return len(os.listdir("/proc/self/fd"))
    except OSError:  # no /proc: a guess at the listeners, logs and the loop's own
        return 16


class Admission:
    """The connection limit and the fd reserve of a server's endpoints (``ports``:
    those listening); ``open`` counts its TCP connections, ``http_connections`` the
    open-connection counts of its aiohttp sites."""

    def __init__(
        self, max_connections: int, counters: Counter[str], ports: Mapping[str, int]
    ) -> None:
        self.max_connections, self.counters, self.ports = max_connections, counters, ports
        self.open: Counter[str] = Counter()  # open TCP connections per endpoint
        self.http_connections: dict[str, Callable[[], int]] = {}
        self._fd_limit = _fd_limit()
        self._fd_baseline = 0  # fds open before the first connection (``settle``)

    def settle(self) -> None:
        """Note the fds the server holds itself, once it listens."""
        self._fd_baseline = _fds_open() - sum(self.open.values())

    def refusal(self, endpoint: str, open_now: int) -> str | None:
        """Why a new connection to ``endpoint`` is refused, or None (``open_now``: its
        open connections, with those the caller has not registered yet)."""
        if open_now >= self.max_connections:
            self.counters["connections.refused_server_full"] += 1
            return f"the {endpoint} endpoint is at its connection limit"
        if self._fd_limit is None:
            return None
        opened = dict(self.open) | {e: count() for e, count in self.http_connections.items()}
        opened[endpoint] = open_now
        # Under a low fd limit the reserve shrinks with what there is (a quarter kept
        # spare, half of the rest shared out as floors), so every endpoint still takes
        # connections: fixed floors of 32 would refuse every peer below ~130 fds.
        room = max(0, self._fd_limit - self._fd_baseline)
        spare = min(FD_SPARE, room // 4)
        floor = min(FD_FLOOR, self.max_connections, (room - spare) // (2 * max(1, len(self.ports))))
        reserve = sum(max(0, floor - opened.get(e, 0)) for e in self.ports if e != endpoint)
        if self._fd_baseline + sum(opened.values()) + 1 + reserve + spare > self._fd_limit:
            self.counters["connections.refused_fd_reserve"] += 1
            return "the server keeps its last file descriptors for its other endpoints"
        return None


class AcceptErrors:
    """A rate limit on asyncio's log of failing accept() calls: one line per
    ``ACCEPT_LOG_EVERY`` seconds with a count, not a traceback per retry."""

    def __init__(self, counters: Counter[str]) -> None:
        self.counters = counters
        self._failures = 0  # failing accept() calls not yet logged
        self._logged: float | None = None  # loop time of the last such log line
        self._previous: Any = None  # the loop's exception handler before ours
        self._watching = False

    def watch(self) -> None:
        """Put ours in as the running loop's exception handler."""
        loop = asyncio.get_running_loop()
        self._previous = loop.get_exception_handler()
        loop.set_exception_handler(self._on_loop_error)
        self._watching = True

    def unwatch(self) -> None:
        """Give the loop its handler back."""
        if self._watching:
            asyncio.get_running_loop().set_exception_handler(self._previous)
            self._watching = False

    def _on_loop_error(self, loop: asyncio.AbstractEventLoop, context: dict[str, Any]) -> None:
        if not str(context.get("message", "")).startswith("socket.accept()"):
            if self._previous is not None:
                self._previous(loop, context)
            else:
                loop.default_exception_handler(context)
            return
        self.counters["errors.accept_failed"] += 1
        self._failures += 1
        now = loop.time()
        if self._logged is None or now - self._logged >= ACCEPT_LOG_EVERY:
            error = context.get("exception")
            log.error("accept_failed", error=str(error), failures=self._failures)
            self._failures, self._logged = 0, now
