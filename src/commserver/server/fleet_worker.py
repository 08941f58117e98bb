"""One fleet worker: a CommServer that listens on nothing and serves what its front hands it.

The front (``server/fleet.py``) accepts each connection, reads its hello frame, and
passes the socket here with ``socket.send_fds`` over a Unix SOCK_SEQPACKET pair, with
the hello's bytes; this process then talks to the client directly.  The same channel
carries the world ops both ways: the front asks this worker to create, describe or
remove a world it owns, and a control panel connected here asks the front (which
places worlds and knows where each one lives) for create_world/list_worlds/remove_world.
"""

from __future__ import annotations

import asyncio
import itertools
import json
import os
import socket
import sys
from typing import Any

import msgpack
import structlog

from commserver.config import ServerConfig
from commserver.exceptions import CommServerError
from commserver.server.app import CommServer
from commserver.server.worlds import LocalHost

log = structlog.get_logger("commserver")
MAX_MESSAGE = 1 << 20  # bytes of one channel message (a list_worlds answer is the largest)


class Channel:
    """The worker's end of the front's socket pair: messages, each with at most one fd."""

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        sock.setblocking(False)
        self.closed = asyncio.Event()

    def send(self, message: dict[str, Any]) -> None:
        """One message (a SEQPACKET write is all or nothing; the pair is local)."""
        self.sock.setblocking(True)
        try:
            self.sock.sendmsg([msgpack.packb(message)])
        finally:
            self.sock.setblocking(False)

    def receive(self) -> tuple[dict[str, Any], socket.socket | None] | None:
        """The next message and its fd, or None at end of stream."""
        data, fds, _flags, _addr = socket.recv_fds(self.sock, MAX_MESSAGE, 1)
        if not data:
            return None
        sock = socket.socket(fileno=fds[0]) if fds else None
        return msgpack.unpackb(data), sock


class FrontHost:
    """The world ops of a fleet: asked of the front, answered when it replies."""

    def __init__(self, channel: Channel) -> None:
        self.channel = channel
        self._ids = itertools.count(1)
        self.pending: dict[int, asyncio.Future[Any]] = {}

    def _ask(self, op: str, **args: object) -> asyncio.Future[Any]:
        request_id = next(self._ids)
        future: asyncio.Future[Any] = asyncio.get_running_loop().create_future()
        self.pending[request_id] = future
        self.channel.send({"t": "ask", "id": request_id, "op": op, "args": args})
        return future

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


class Worker:
    """Serves what the channel brings until the front closes it; worker 0 also serves the
    HTTP and metrics sockets the front bound (``listening``: endpoint to socket)."""

    def __init__(
        self,
        config: ServerConfig,
        channel: Channel,
        listening: dict[str, socket.socket] | None = None,
    ) -> None:
        self.server = CommServer(config)
        self.channel = channel
        self.listening = listening or {}
        self.front = FrontHost(channel)
        self.server._host = self.front
        self.local = LocalHost(self.server)

    def on_readable(self) -> None:
        """Handle every message waiting on the channel."""
        while True:
            try:
                got = self.channel.receive()
            except BlockingIOError:
                return
            except OSError:
                got = None
            if got is None:
                self.channel.closed.set()
                return
            self.handle(*got)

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
        loop = asyncio.get_running_loop()
        await self.server.start(listen=False)
        await self._serve_http()
        loop.add_reader(self.channel.sock.fileno(), self.on_readable)
        self.channel.send({"t": "ready"})  # the front accepts once every worker said so
        await self.channel.closed.wait()
        loop.remove_reader(self.channel.sock.fileno())
        await self.server.close()

    async def _serve_http(self) -> None:
        """aiohttp on the inherited sockets; the server's close() cleans the runners up."""
        from aiohttp import web

        from commserver.server import http

        makers = {"http": http.make_app, "metrics": http.metrics_app}
        for endpoint, sock in self.listening.items():
            runner = web.AppRunner(
                makers[endpoint](self.server),
                access_log=None,
                handle_signals=False,
                shutdown_timeout=1.0,
            )
            await runner.setup()
            await web.SockSite(runner, sock).start()
            self.server._runners.append(runner)
            self.server.ports[endpoint] = sock.getsockname()[1]


def main(argv: list[str]) -> int:
    """``python -m commserver.server.fleet_worker CONFIG_JSON FD [INDEX LISTENING_JSON]``:
    LISTENING_JSON maps ``http``/``metrics`` to inherited listening sockets' fds."""
    import signal

    from commserver.logs import configure_logging

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the front, which stops us
    # SIGTERM too: systemd (KillMode=control-group) or a kill of the process group signals
    # every process, and a worker must not die under its front, which stops the workers
    # in order itself.  A front that dies closes the channel: the worker then stops.
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    config = ServerConfig(**json.loads(argv[0]))
    configure_logging(config.log_format, config.log_level)
    index, listening = (int(argv[2]), json.loads(argv[3])) if len(argv) > 3 else (0, {})
    structlog.contextvars.bind_contextvars(worker=index)  # each line says whose it is
    channel = Channel(socket.socket(fileno=int(argv[1])))
    sockets = {endpoint: socket.socket(fileno=fd) for endpoint, fd in listening.items()}
    asyncio.run(Worker(config, channel, sockets).serve())
    return 0


if __name__ == "__main__":
    code = main(sys.argv[1:])
    # Everything is closed and logged: skip the interpreter's teardown of its ~600
    # modules (a second or more on a loaded machine, the bulk of a fleet's stop time),
    # as multiprocessing's children do.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
