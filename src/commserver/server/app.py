"""CommServer: the three listeners, the connection registry, delivery and shutdown.

The core is touched from the event loop only, so it needs no locks.  Shutdown runs in
order: stop accepting, hand out what is due, tell every client ``shutting_down``,
wait for the outboxes with a deadline, then cancel what is left.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import datetime
import functools
from collections import Counter
from collections.abc import Callable, Iterable
from typing import Any

import structlog

from commserver.config import ServerConfig, load_radio_profile
from commserver.core import CommSystem, Kind, Reason
from commserver.exceptions import ListenError
from commserver.protocol.codec import pack
from commserver.protocol.framing import encode_frame
from commserver.protocol.robot import encode_deliver
from commserver.server.connection import Session
from commserver.server.control import ControlSession
from commserver.server.environment import EnvironmentSession
from commserver.server.events import EventHub
from commserver.server.robot import RobotSession
from commserver.server.trace import TraceWriter
from commserver.trace.recorder import TracedCore, header

log = structlog.get_logger("commserver")
P2P = Kind.P2P  # a module constant: on Python 3.11 Kind.P2P costs ~100 ns per read
SESSIONS: dict[str, type[Session]] = {
    "robot": RobotSession,
    "environment": EnvironmentSession,
    "control": ControlSession,
}
ABORT_GRACE = 0.5  # seconds for aborted connections to finish before they are cancelled
TICK_ACK_WAIT = 1.0  # seconds tick_ack waits for robots' writes before going anyway


def _loopback(host: str) -> bool:
    return host in ("127.0.0.1", "localhost", "::1")


class CommServer:
    """The standalone communication model server (Chapter 11 §4.2)."""

    def __init__(self, config: ServerConfig | None = None) -> None:
        self.config = config = config or ServerConfig()
        self.limits = {
            "queue_limit": config.queue_limit,
            "max_robots": config.max_robots,
            "max_groups_per_robot": config.max_groups_per_robot,
            "max_name_length": config.max_name_length,
        }
        core_type = TracedCore if config.trace else CommSystem
        self.core: CommSystem = core_type(config.seed, **self.limits)
        if config.radio is not None:
            self.core.load_radio_profile(load_radio_profile(config.radio))
        self.trace: TraceWriter | None = None  # serve --trace: the decision trace's file
        if isinstance(self.core, TracedCore) and config.trace:
            self.trace = TraceWriter(self.core, config.trace, config.trace_content)
        self.robots: dict[str, RobotSession] = {}
        self.environment: EnvironmentSession | None = None
        self.sessions: set[Session] = set()
        self.counters: Counter[str] = Counter()
        self.events: EventHub = EventHub(
            self.core, config.seed
        )  # subscribe, /api/events, tick logs
        self.op_counts: Counter[tuple[str, str]] = Counter()  # (op, ok or error code)
        # Delivery latency in ticks -> copies, counted only while metrics are on.
        self.latency: Counter[int] | None = Counter() if config.metrics_port is not None else None
        self._open: Counter[str] = Counter()  # open connections per endpoint
        self.ports: dict[str, int] = {}
        self._listeners: dict[str, asyncio.Server] = {}
        self._runners: list[Any] = []  # aiohttp AppRunners of the HTTP and metrics ports
        self._tasks: set[asyncio.Task[Any]] = set()
        self._clock_task: asyncio.Task[None] | None = None
        self._closed = asyncio.Event()
        self._close_task: asyncio.Future[None] | None = None
        # Called with the new tick after the clock moved, before its deliveries
        # (``serve --scenario`` runs its timeline here); ``scenario`` is that timeline
        # (typed Any: the server does not import the experiments package above it).
        self.tick_hooks: list[Callable[[int], object]] = []
        self.scenario: Any = None

    # --- start and accept --------------------------------------------------------
    async def start(self) -> None:
        """Listen on the three endpoints (port 0 picks a free one; see ``ports``)."""
        self.warn_if_open()
        if self.trace is not None:  # first: a path it cannot write fails before listening
            assert isinstance(self.core, TracedCore)
            config = self.effective_config()
            created = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
            first = header(self.core, config, self.config.trace_content, self.limits, created)
            self.trace.start(first)
        try:
            for endpoint, port in self.config.endpoint_ports().items():
                try:
                    listener = await asyncio.start_server(
                        functools.partial(self._accept, endpoint), self.config.host, port
                    )
                except OSError as exc:
                    raise ListenError(endpoint, self.config.host, port, exc) from exc
                self._listeners[endpoint] = listener
                self.ports[endpoint] = listener.sockets[0].getsockname()[1]
                log.info(
                    "listening", endpoint=endpoint, host=self.config.host, port=self.ports[endpoint]
                )
        except OSError:
            await self._stop_listening()
            raise
        try:
            await self._start_http()
        except OSError:
            await self._stop_listening()
            raise
        if self.config.clock:
            self._clock_task = asyncio.create_task(self._run_clock(self.config.clock))

    async def _start_http(self) -> None:
        """The HTTP endpoint and the metrics port, when configured (server/http.py)."""
        from commserver.server import http

        sites = {"http": (self.config.http_port, http.make_app)}
        sites["metrics"] = (self.config.metrics_port, http.metrics_app)
        for endpoint, (port, make) in sites.items():
            if port is None:
                continue
            host = self._http_host(endpoint)
            try:
                runner, bound = await http.start_site(make(self), host, port)
            except OSError as exc:
                raise ListenError(endpoint, host, port, exc) from exc
            self._runners.append(runner)
            self.ports[endpoint] = bound
            log.info("listening", endpoint=endpoint, host=host, port=bound)
        if "http" in self.ports:
            log.info("panel", url=self.panel_url())

    def _http_host(self, endpoint: str) -> str:
        # The panel can cut every link: with no control token it stays on loopback.
        host = self.config.host
        if endpoint == "http" and self.config.control_token is None and not _loopback(host):
            log.warning("http_loopback_only", host=host, reason="no control token is set")
            return "127.0.0.1"
        return host

    def panel_url(self) -> str:
        """Where the web panel is (the HTTP endpoint's ``/``)."""
        host = self._http_host("http") if "http" in self.ports else self.config.host
        shown = "127.0.0.1" if host in ("0.0.0.0", "::") else host
        return f"http://{shown}:{self.ports.get('http')}/"

    def warn_if_open(self) -> None:
        """Warn for each endpoint on a non-loopback address without a token (the
        control panel can cut every link: say so when anyone may reach it)."""
        if _loopback(self.config.host):
            return
        tokens = {
            "robot": self.config.robot_token,
            "environment": self.config.environment_token,
            "control": self.config.control_token,
        }
        for endpoint, token in tokens.items():
            if token is None:
                log.warning("endpoint_open_without_token", endpoint=endpoint, host=self.config.host)

    async def _accept(
        self, endpoint: str, reader: asyncio.StreamReader, writer: asyncio.StreamWriter
    ) -> None:
        task = asyncio.current_task()
        assert task is not None
        session = SESSIONS[endpoint](self, reader, writer)
        if self._open[endpoint] >= self.config.max_connections:
            self.counters["connections.refused_server_full"] += 1
            session.kick("server_full", f"the {endpoint} endpoint is at its connection limit")
        self.sessions.add(session)
        self._open[endpoint] += 1
        self._tasks.add(task)
        self.counters[f"connections.{endpoint}"] += 1
        try:
            await session.run()
        except asyncio.CancelledError:
            # Only close() cancels a session, as its last resort; this is the task's
            # outermost frame, and asyncio's stream callback would log a traceback.
            log.warning("session_cancelled", conn_id=session.conn_id, endpoint=endpoint)
        finally:
            self.sessions.discard(session)
            self._open[endpoint] -= 1
            self._tasks.discard(task)

    # --- delivery ----------------------------------------------------------------
    def deliver(self, names: Iterable[str]) -> int:
        """Hand the due copies of these robots to their connections; return how many."""
        frames: dict[tuple[int, int], bytes] = {}  # one encoding per (message, received_tick)
        # The core says who is connected; a session whose robot it no longer holds (just
        # removed, its connection not yet closed) gets nothing.
        core, robots = self.core, self.robots
        return sum(
            self._deliver_one(robots[n], frames)
            for n in names
            if n in robots and core.is_robot_exist(n) and core.is_connected(n)
        )

    def _deliver_one(self, session: RobotSession, frames: dict[tuple[int, int], bytes]) -> int:
        assert session.name is not None
        name, outbox, total = session.name, session.outbox, 0
        if outbox.sealed:
            return 0  # closing: its copies stay queued for a resume (not a slow consumer)
        limit = outbox.max_frames
        while True:
            batch = self.core.peek_due(name, limit)
            handed = 0
            metadata = session.radio_metadata
            for copy in batch:
                if metadata:  # encoded per copy: the metadata is the receiver's own
                    frame = encode_deliver(copy, metadata=True)
                elif copy.message.kind is P2P:  # one copy per message: nothing to share
                    frame = encode_deliver(copy)
                else:
                    key = (id(copy.message), copy.received_tick)
                    frame = frames.get(key) or frames.setdefault(key, encode_deliver(copy))
                if not outbox.put(frame):
                    break
                handed += 1
            if handed:
                self.core.take_due(name, handed)
                if self.events.active:
                    self.events.delivered(batch[:handed])
                if self.latency is not None:
                    tick = self.core.tick
                    self.latency.update(tick - c.message.sent_tick for c in batch[:handed])
                total += handed
            if handed < len(batch):  # the outbox refused: this robot is not reading
                self._outbox_full(session)
                return total
            if len(batch) < limit:
                return total

    def _outbox_full(self, session: RobotSession) -> None:
        assert session.name is not None
        if self.config.slow_consumer == "drop":
            dropped = self.core.drop_due(session.name, Reason.SLOW_CONSUMER)
            log.debug("slow_consumer_drop", name=session.name, dropped=dropped)
            return
        if session.slow_timer is None:  # a new episode: its own grace, from now
            self.counters["connections.slow_consumer_episodes"] += 1
            session.slow_timer = asyncio.get_running_loop().call_later(
                self.config.slow_consumer_grace, self._check_slow, session
            )

    def _check_slow(self, session: RobotSession) -> None:
        # Runs only while the episode that armed it lasts: on_space and on_close cancel it.
        session.slow_timer = None
        if (
            session.name is not None
            and self.core.is_robot_exist(session.name)
            and self.core.has_due(session.name)
        ):
            self.counters["connections.slow_consumer_closed"] += 1
            session.kick("slow_consumer", "the robot did not read its deliveries in time")

    async def run_tick(self, tick: int) -> int:
        """Advance the clock and deliver what is due, then step markers; wait for writes."""
        due = self.core.advance(tick)
        if self.tick_hooks:
            for hook in self.tick_hooks:
                hook(tick)
            due = self.core.due_robots()  # a hook may have purged or unblocked copies
        delivered = self.deliver(due)
        if self.trace is not None:
            self.trace.flush()  # the tick's records, to the writer's thread
        marker = encode_frame(pack({"type": "tick", "tick": tick}))
        for session in self.robots.values():
            if session.step_markers and not session.outbox.put(marker):
                self.counters["markers.dropped"] += 1
        self.events.end_tick(tick)
        waits = [
            s.outbox.wait_written(s.outbox.enqueued)
            for s in self.robots.values()
            if s.outbox.written < s.outbox.enqueued
        ]
        if waits:
            try:
                async with asyncio.timeout(TICK_ACK_WAIT):
                    await asyncio.gather(*waits)
            except TimeoutError:
                self.counters["ticks.ack_wait_timeout"] += 1
        return delivered

    async def _run_clock(self, seconds: float) -> None:
        # The internal clock only runs while no environment owns time.
        while True:
            await asyncio.sleep(seconds)
            if self.environment is None:
                await self.run_tick(self.core.tick + 1)

    # --- control-panel helpers ---------------------------------------------------
    def kick_robot(self, name: str, code: str, message: str) -> None:
        """Close a robot's connection, if it has one; from now on it is no robot's
        session (``robots`` holds only the sessions of robots the core has connected)."""
        session = self.robots.pop(name, None)
        if session is None:
            return
        if self.core.is_robot_exist(name):
            self.core.disconnect(name)
        session.kick(code, message)

    def effective_config(self) -> dict[str, object]:
        """Every setting the server runs with (get_config); a token shows only whether
        it is set, never its value."""
        out: dict[str, object] = dataclasses.asdict(self.config)
        for name in out:
            if name.endswith("_token"):
                out[name] = "<set>" if out[name] is not None else None
        out["ports"] = dict(self.ports)
        # serve --scenario: how many of its entries ran, and the next pending one
        out["timeline"] = None if self.scenario is None else self.scenario.describe()
        return out

    def server_stats(self) -> dict[str, object]:
        """Counters of the server itself (errors, limits, connections)."""
        by_endpoint = Counter(s.endpoint for s in self.sessions)
        return {
            "open_connections": dict(sorted(by_endpoint.items())),
            "counters": dict(sorted(self.counters.items())),
            "event_subscribers": len(self.events.subscribers),
            "tasks": len(asyncio.all_tasks()),  # a leak shows here first (scripts/soak)
        }

    # --- shutdown ----------------------------------------------------------------
    async def close(self) -> None:
        """Stop accepting, flush what is due, say ``shutting_down``, wait, then cancel.

        Every caller (a signal handler, ``serve``, ``__aexit__``) waits for the one
        shutdown to finish; none cuts it short.
        """
        if self._close_task is None:
            self._close_task = asyncio.ensure_future(self._shut_down())
        await asyncio.shield(self._close_task)

    async def _shut_down(self) -> None:
        log.info("shutting_down", connections=len(self.sessions))
        if self._clock_task is not None:
            self._clock_task.cancel()
        await self._stop_listening()
        self.deliver(list(self.robots))
        for session in list(self.sessions):
            session.kick("shutting_down", "the server is shutting down")
        tasks = list(self._tasks)
        if tasks:
            _done, pending = await asyncio.wait(tasks, timeout=self.config.shutdown_timeout)
            if pending:  # clients that do not read: cut them, then cancel what is left
                for session in list(self.sessions):
                    session.writer.transport.abort()
                _done, pending = await asyncio.wait(pending, timeout=ABORT_GRACE)
            for task in pending:
                task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await asyncio.gather(*pending, return_exceptions=True)
        if self.trace is not None:
            await self.trace.close()
        log.info("stopped")
        self._closed.set()

    async def _stop_listening(self) -> None:
        for listener in self._listeners.values():
            listener.close()
        self._listeners.clear()
        runners, self._runners = self._runners, []
        for runner in runners:  # closes the WebSockets too (shutdown_timeout 1 s)
            await runner.cleanup()

    async def serve_until_closed(self) -> None:
        """Wait until a ``close()`` has finished."""
        await self._closed.wait()

    async def __aenter__(self) -> CommServer:
        await self.start()
        return self

    async def __aexit__(self, *exc_info: object) -> None:
        await self.close()
