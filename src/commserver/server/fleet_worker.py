"""One fleet worker: a CommServer that listens on nothing and serves what its front hands it.

The front (``server/fleet.py``) accepts each connection, reads its hello frame, and
passes the socket here over a Unix stream pair (``server/fleet_channel.py``), with the
hello's bytes; this process then talks to the client directly.  The same channel
carries the world ops both ways: the front asks this worker to create, describe or
remove a world it owns, and a control panel connected here asks the front (which
places worlds and knows where each one lives) for create_world/list_worlds/remove_world.

The channel's first message is this worker's settings: they never appear on its
command line, where any local user could read the tokens (``ps``, /proc/PID/cmdline).
"""

from __future__ import annotations

import asyncio
import itertools
import os
import socket
import sys
from typing import Any

import structlog

from commserver.config import ServerConfig
from commserver.exceptions import CommServerError
from commserver.server.app import CommServer
from commserver.server.fleet_channel import ASK_WAIT, TIMEOUT_CODE, Channel, read_first
from commserver.server.worlds import LocalHost

log = structlog.get_logger("commserver")


class FrontHost:
    """The world ops of a fleet: asked of the front, answered when it replies."""

    def __init__(self, channel: Channel) -> None:
        self.channel = channel
        self._ids = itertools.count(1)
        self.pending: dict[int, asyncio.Future[Any]] = {}

    async def _ask(self, op: str, **args: object) -> Any:
        """The front's answer, or a non-fatal ``fleet_timeout`` after ASK_WAIT seconds:
        a panel's request is answered either way, never left hanging."""
        request_id = next(self._ids)
        future: asyncio.Future[Any] = asyncio.get_running_loop().create_future()
        self.pending[request_id] = future
        try:
            self.channel.send({"t": "ask", "id": request_id, "op": op, "args": args})
            async with asyncio.timeout(ASK_WAIT):
                return await future
        except TimeoutError:
            message = f"the fleet's front did not answer {op} within {ASK_WAIT:g} s"
            raise CommServerError(message, code=TIMEOUT_CODE) from None
        except OSError:
            raise CommServerError("the fleet's front is gone", code="shutting_down") from None
        finally:
            self.pending.pop(request_id, None)

    def create_world(self, name: str, seed: object, radio: object) -> object:
        """create_world, placed by the front."""
        return self._ask("create_world", name=name, seed=seed, radio=radio)

    def list_worlds(self) -> object:
        """list_worlds across the fleet."""
        return self._ask("list_worlds")

    def remove_world(self, name: str) -> object:
        """remove_world on the worker that owns it."""
        return self._ask("remove_world", name=name)

    def answered(self, message: dict[str, Any]) -> None:
        """The front's answer to an ask."""
        future = self.pending.pop(message["id"], None)
        if future is None or future.done():
            return
        if message["ok"]:
            future.set_result(message["result"])
        else:
            future.set_exception(CommServerError(message["message"], code=message["code"]))


class WorkerServer(CommServer):
    """A CommServer that tells its front when a connection it was handed ends: the
    front holds the fleet's count of open connections (``max_connections`` is the
    fleet's total per endpoint)."""

    on_closed: Any = None  # endpoint -> None, set by the Worker

    async def _accept(
        self, endpoint: str, reader: asyncio.StreamReader, writer: asyncio.StreamWriter
    ) -> None:
        try:
            await super()._accept(endpoint, reader, writer)
        finally:
            if self.on_closed is not None:
                self.on_closed(endpoint)


class Worker:
    """Serves what the channel brings until the front closes it; worker 0 also serves the
    HTTP and metrics sockets the front bound (``listening``: endpoint to socket)."""

    def __init__(
        self,
        config: ServerConfig,
        sock: socket.socket,
        listening: dict[str, socket.socket] | None = None,
    ) -> None:
        self.server = WorkerServer(config)
        self.channel = Channel(sock, self.handle)
        self.server.on_closed = self._closed
        self.listening = listening or {}
        self.front = FrontHost(self.channel)
        self.server.world_host = self.front
        self.local = LocalHost(self.server)

    def _closed(self, endpoint: str) -> None:
        if not self.channel.closed.is_set():
            self.channel.send({"t": "gone", "endpoint": endpoint})

    def handle(self, message: dict[str, Any], sock: socket.socket | None) -> None:
        """A connection to serve, a world op from the front, or the answer to an ask."""
        kind = message["t"]
        if kind == "conn" and sock is not None:
            self.server.adopt(message["endpoint"], sock, message["prefix"])
        elif kind == "answer":
            self.front.answered(message)
        elif kind == "op":
            self.channel.send({"t": "done", "id": message["id"], **self.run(message)})

    def run(self, message: dict[str, Any]) -> dict[str, Any]:
        """A world op on this worker's own registry."""
        args = message["args"]
        try:
            if message["op"] == "create_world":
                result: object = self.local.create_world(args["name"], args["seed"], args["radio"])
            elif message["op"] == "remove_world":
                result = self.local.remove_world(args["name"])
            else:  # describe
                result = [self.server.worlds.get(n).describe() for n in args["names"]]
        except CommServerError as exc:
            return {"ok": False, "code": exc.code, "message": exc.message}
        return {"ok": True, "result": result}

    async def serve(self) -> None:
        """Run until the front closes the channel, then shut down in order."""
        await self.server.start(listen=False)
        await self._serve_http()
        self.channel.start()
        self.channel.send({"t": "ready"})  # the front accepts once every worker said so
        await self.channel.closed.wait()
        await self.server.close()
        await self.channel.close()

    async def _serve_http(self) -> None:
        """aiohttp on the inherited sockets, bounded as ``serve``'s are (header and idle
        timeouts, the connection limit, the fd reserve); the server's close() cleans the
        runners up."""
        from commserver.server import http

        makers = {"http": http.make_app, "metrics": http.metrics_app}
        for endpoint, sock in self.listening.items():
            await self.server.serve_http(endpoint, makers[endpoint](self.server), sock=sock)


def main(argv: list[str]) -> int:
    """``python -m commserver.server.fleet_worker FD INDEX``: the channel's first message
    holds the settings (``config``) and the inherited listening sockets' fds by endpoint
    (``listening``: ``http``/``metrics``, worker 0 only)."""
    import signal

    from commserver.logs import configure_logging
    from commserver.server.runner import event_loop_runner

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the front, which stops us
    # SIGTERM too: systemd (KillMode=control-group) or a kill of the process group signals
    # every process, and a worker must not die under its front, which stops the workers
    # in order itself.  A front that dies closes the channel: the worker then stops.
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    sock = socket.socket(fileno=int(argv[0]))
    index = int(argv[1])
    first = read_first(sock)
    config = ServerConfig(**first["config"])
    configure_logging(config.log_format, config.log_level)
    structlog.contextvars.bind_contextvars(worker=index)  # each line says whose it is
    sockets = {endpoint: socket.socket(fileno=fd) for endpoint, fd in first["listening"].items()}
    event_loop_runner(config.loop)(Worker(config, sock, sockets).serve())
    return 0


if __name__ == "__main__":
    code = main(sys.argv[1:])
    # Everything is closed and logged: skip the interpreter's teardown of its ~600
    # modules (a second or more on a loaded machine, the bulk of a fleet's stop time),
    # as multiprocessing's children do.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
