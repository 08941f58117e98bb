"""CommServer: the three listeners, the connection registry, delivery and shutdown.

The core is touched from the event loop only, so it needs no locks.  Shutdown runs in
order: stop accepting, hand out what is due, tell every client ``shutting_down``,
wait for the outboxes with a deadline, then cancel what is left.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import functools
import socket
import ssl
from collections import Counter
from collections.abc import Callable, Iterable
from typing import Any

import structlog

from commserver.config import ServerConfig
from commserver.core import CommSystem
from commserver.exceptions import CommServerError, ListenError
from commserver.server.admission import AcceptErrors, Admission
from commserver.server.connection import Session
from commserver.server.control import ControlSession
from commserver.server.environment import EnvironmentSession
from commserver.server.events import EventHub
from commserver.server.host import Described, Host
from commserver.server.ops import Dispatcher
from commserver.server.robot import RobotSession
from commserver.server.trace import TraceWriter
from commserver.server.tracing import Traces
from commserver.server.trust import http_host, is_loopback, server_context
from commserver.server.worlds import (
    LocalHost,
    Peer,
    RobotPeer,
    World,
    WorldHost,
    WorldRegistry,
)

log = structlog.get_logger("commserver")
SESSIONS: dict[str, type[Session]] = {
    "robot": RobotSession,
    "environment": EnvironmentSession,
    "control": ControlSession,
}
TOKENS: dict[str, Callable[[ServerConfig], str | None]] = {
    "robot": lambda config: config.robot_token,
    "environment": lambda config: config.environment_token,
    "control": lambda config: config.control_token,
    "http": lambda config: config.control_token,  # the HTTP API is a control face
}
ABORT_GRACE = 0.5  # seconds for aborted connections to finish before they are cancelled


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
        self.sessions: set[Session] = set()
        self.counters: Counter[str] = Counter()
        self.worlds = WorldRegistry(config, self.counters)
        # serve --trace: one decision trace per world (server/tracing.py); the default
        # world's writer is made here, the others' as they are created.
        self.traces = Traces(config, self.counters, self.effective_config, self.limits)
        self.traces.attach(self.worlds.default)
        self._started = False
        self._host: WorldHost | None = None  # a fleet worker puts its front's proxy here
        # The one op dispatcher of every face (server/ops.py); it counts them too.
        self.ops = Dispatcher(
            lambda: self.world_host, self.server_stats, self.effective_config, config.op_timeout
        )
        self.ports: dict[str, int] = {}
        self._listeners: dict[str, asyncio.Server] = {}
        self._runners: list[Any] = []  # aiohttp AppRunners of the HTTP and metrics ports
        # Each endpoint's connection limit and the fd reserve (server/admission.py).
        self.admission = Admission(config.max_connections, self.counters, self.ports)
        self._accept_errors = AcceptErrors(self.counters)
        self.tls: ssl.SSLContext | None = None  # every endpoint's, with tls_cert/tls_key
        self._tasks: set[asyncio.Task[Any]] = set()
        self._closed = asyncio.Event()
        self._close_task: asyncio.Future[None] | None = None
        # ``serve --scenario``'s timeline (a Described: the server does not import the
        # experiments package above it); it runs on its world's ``tick_hooks``.
        self.scenario: Described | None = None

    # --- the Host (server/host.py): what sessions and faces ask of the server --------
    def world(self, name: str | None = None) -> World:
        """The world named ``name`` (None: ``default``); UnknownWorldError if none."""
        return self.worlds.get(name)

    def token(self, endpoint: str) -> str | None:
        """The token ``endpoint`` expects; the HTTP API's is the control token."""
        return TOKENS[endpoint](self.config)

    def count(self, key: str, n: int = 1) -> None:
        """Add ``n`` to the server counter ``key``."""
        self.counters[key] += n

    def run_op(self, world: World, op: str, args: dict[str, Any], via: str) -> object:
        """One op through the dispatcher (server/ops.py), as every face runs it; the
        world's pending send round first, so no face's op sees a due copy not yet handed
        out (``World.deliver_soon``)."""
        world.settle()
        return self.ops.run(world, op, args, via)

    @property
    def op_counts(self) -> Counter[tuple[str, str]]:
        """Ops run by peers: (op, ``ok`` or the error code) -> how many."""
        return self.ops.counts

    # --- start and accept --------------------------------------------------------
    async def start(self, *, listen: bool = True) -> None:
        """Listen on the three endpoints (port 0 picks a free one; see ``ports``);
        a fleet worker does not listen: its front hands it connections (``adopt``)."""
        if not listen:
            self._start_clocks()
            return
        self.warn_if_open()
        self.tls = server_context(self.config)  # a bad certificate fails before listening
        for world in self.worlds:  # first: a path it cannot write fails before listening
            self.traces.start(world)
        self._accept_errors.watch()
        try:
            for endpoint, port in self.config.endpoint_ports().items():
                try:
                    listener = await asyncio.start_server(
                        functools.partial(self._accept, endpoint),
                        self.config.host,
                        port,
                        ssl=self.tls,
                        ssl_handshake_timeout=self.config.handshake_timeout if self.tls else None,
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
        self.admission.settle()
        self._start_clocks()

    def _start_clocks(self) -> None:
        self._started = True
        if self.config.clock:
            for world in self.worlds:
                world.start_clock(self.config.clock)

    def adopt(self, endpoint: str, sock: socket.socket, prefix: bytes) -> None:
        """Serve a connection another process accepted; ``prefix`` is what it already
        read (the hello frame), handed to the session before anything the socket says."""
        loop = asyncio.get_running_loop()
        reader = asyncio.StreamReader(loop=loop)
        reader.feed_data(prefix)
        protocol = asyncio.StreamReaderProtocol(
            reader, functools.partial(self._accept, endpoint), loop=loop
        )
        task = loop.create_task(loop.connect_accepted_socket(lambda: protocol, sock))
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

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
                bound = await self.serve_http(endpoint, make(self), host=host, port=port)
            except OSError as exc:
                raise ListenError(endpoint, host, port, exc) from exc
            log.info("listening", endpoint=endpoint, host=host, port=bound)
        if "http" in self.ports:
            log.info("panel", url=self.panel_url())

    async def serve_http(
        self, endpoint: str, app: Any, *, host: str | None = None, port: int = 0, sock: Any = None
    ) -> int:
        """Serve an aiohttp ``app`` as ``endpoint`` (on ``host:port`` or an inherited
        ``sock``), admitted as every endpoint is; ``close()`` cleans it up.  The port."""
        from commserver.server import http

        runner, bound, connections = await http.start_site(
            app,
            functools.partial(self.admit, endpoint),
            tls=self.tls,
            handshake_timeout=self.config.handshake_timeout,
            host=host,
            port=port,
            sock=sock,
        )
        self._runners.append(runner)
        self.admission.http_connections[endpoint] = connections
        self.ports[endpoint] = bound
        return bound

    def _http_host(self, endpoint: str) -> str:
        return http_host(self.config, endpoint)

    def panel_url(self) -> str:
        """Where the web panel is (the HTTP endpoint's ``/``)."""
        host = self._http_host("http") if "http" in self.ports else self.config.host
        shown = "127.0.0.1" if host in ("0.0.0.0", "::") else host
        shown = f"[{shown}]" if ":" in shown else shown
        scheme = "https" if self.config.tls_cert else "http"
        return f"{scheme}://{shown}:{self.ports.get('http')}/"

    def warn_if_open(self) -> None:
        """Warn for the robot and environment endpoints on a non-loopback address
        without a token; say that control serves loopback peers only without one."""
        if is_loopback(self.config.host):
            return
        tokens = {"robot": self.config.robot_token, "environment": self.config.environment_token}
        for endpoint, token in tokens.items():
            if token is None:
                log.warning("endpoint_open_without_token", endpoint=endpoint, host=self.config.host)
        if self.config.control_token is None:
            log.warning("control_loopback_only", host=self.config.host, reason="no control token")

    def admit(self, endpoint: str, open_now: int) -> str | None:
        """Why a new connection to ``endpoint`` is refused, or None: its connection
        limit (``max_connections``, per endpoint) and the fd reserve (server/admission.py)."""
        return self.admission.refusal(endpoint, open_now)

    async def _accept(
        self, endpoint: str, reader: asyncio.StreamReader, writer: asyncio.StreamWriter
    ) -> None:
        task = asyncio.current_task()
        assert task is not None
        session = SESSIONS[endpoint](self, reader, writer)
        if (why := self.admit(endpoint, self.admission.open[endpoint])) is not None:
            session.kick("server_full", why)
        self.sessions.add(session)
        self.admission.open[endpoint] += 1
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
            self.admission.open[endpoint] -= 1
            self._tasks.discard(task)

    # --- the default world (what the server was before it hosted many) ------------
    @property
    def events(self) -> EventHub:
        """The default world's live events (each world has its own: ``World.events``)."""
        return self.worlds.default.events

    @property
    def trace(self) -> TraceWriter | None:
        """The default world's trace writer, with ``serve --trace``."""
        return self.worlds.default.trace

    @property
    def tick_hooks(self) -> list[Callable[[int], object]]:
        """The default world's tick hooks (see ``World.tick_hooks``)."""
        return self.worlds.default.tick_hooks

    @property
    def core(self) -> CommSystem:
        """The default world's core."""
        return self.worlds.default.core

    @property
    def robots(self) -> dict[str, RobotPeer]:
        """The default world's robot sessions by name."""
        return self.worlds.default.robots

    @property
    def environment(self) -> Peer | None:
        """The default world's environment connection."""
        return self.worlds.default.environment

    def deliver(self, names: Iterable[str]) -> int:
        """Deliver in the default world (see ``World.deliver``)."""
        return self.worlds.default.deliver(names)

    async def run_tick(self, tick: int) -> int:
        """Advance the default world's clock (see ``World.run_tick``)."""
        return await self.worlds.default.run_tick(tick)

    def kick_robot(self, name: str, code: str, message: str) -> None:
        """Close a robot's connection in the default world."""
        self.worlds.default.kick_robot(name, code, message)

    # --- worlds ------------------------------------------------------------------
    def create_world(
        self, name: str, seed: int | None = None, radio: dict[str, Any] | None = None
    ) -> World:
        """A new world (create_world); its clock runs if the server has one."""
        world = self.worlds.create(name, seed, radio)
        path = self.traces.attach(world)
        if path is not None and self._started and self._listeners:  # a worker: no files
            try:
                self.traces.start(world, fresh=True)
            except OSError as exc:
                self.worlds.remove(name)
                reason = exc.strerror or str(exc)
                raise CommServerError(
                    f"cannot write the world's trace {path}: {reason}", code="trace_failed"
                ) from None
        if self.config.clock and self._started:
            world.start_clock(self.config.clock)
        log.info("world_created", world=name, seed=world.seed)
        return world

    def remove_world(self, name: str) -> World:
        """Forget a world (remove_world); its trace, if any, is finished in the background."""
        world = self.worlds.remove(name)
        self.traces.retire(world)
        return world

    @property
    def world_host(self) -> WorldHost:
        """What the world ops (create_world, list_worlds, remove_world) run on."""
        return self._host if self._host is not None else LocalHost(self)

    @world_host.setter
    def world_host(self, host: WorldHost) -> None:
        """Run the world ops elsewhere: a fleet worker on its front, a Ray world host on
        the Ray cluster's registry."""
        self._host = host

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
            "event_subscribers": sum(len(w.events.subscribers) for w in self.worlds),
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
        clocks = [w.clock_task for w in self.worlds if w.clock_task is not None]
        for clock in clocks:
            clock.cancel()
        # Awaited, not only cancelled: a tick in progress ends before the flush below.
        await asyncio.gather(*clocks, return_exceptions=True)
        await self._stop_listening()
        for world in self.worlds:
            world.deliver(list(world.robots))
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
        await self.traces.close(self.worlds)
        self._accept_errors.unwatch()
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


def _implements_host(server: CommServer) -> Host:
    return server  # mypy checks here that CommServer is a Host
