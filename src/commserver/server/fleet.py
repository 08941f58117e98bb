"""``commserver fleet``: M worker processes behind one front set of ports.

The front accepts each connection, reads exactly its first frame (the 4-byte header,
then that many bytes: never more, so nothing after the hello is consumed), finds the
world the hello names, and hands the socket and those bytes to the worker that owns
the world (over the channel of ``server/fleet_channel.py``).  From then on the worker
talks to the client directly: the front adds nothing per message.

A worker gets its settings as the channel's first message, never on its command line
(tokens there are readable by every local user).  ``max_connections`` is the fleet's
total per endpoint: the front counts each connection from its accept until its worker
says it ended, and refuses one over the limit with ``server_full`` as ``serve`` does.

Placement: ``default`` lives on worker 0; ``create_world`` puts a world on the worker
with the fewest worlds (ties: the lowest index).  The front's registry says where each
world lives (``list_worlds`` shows a ``worker`` per world).  A worker that dies is
logged as ``worker_lost`` and its worlds are marked ``lost``: list_worlds shows them so
and a hello naming one is refused with ``world_lost``.  A hello the front cannot read
goes to worker 0, which answers it exactly as a single server would.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import itertools
import socket
import sys
from collections import Counter
from typing import Any

import msgpack
import structlog

from commserver.config import ServerConfig
from commserver.exceptions import ListenError
from commserver.protocol.codec import pack
from commserver.protocol.common import error_frame
from commserver.protocol.framing import HEADER, encode_frame
from commserver.quoting import quote
from commserver.server.fleet_channel import ASK_WAIT as WORKER_ASK_WAIT
from commserver.server.fleet_channel import TIMEOUT_CODE, Channel
from commserver.server.trust import http_host
from commserver.server.worlds import DEFAULT_WORLD

log = structlog.get_logger("commserver")
STOP_WAIT = 10.0  # seconds a worker has to shut down in order before it is killed
READY_WAIT = 60.0  # seconds a worker has to start serving (an import on a loaded machine)
HTTP_FACES = ("http", "metrics")  # bound by the front, served by worker 0
# Seconds a worker has to answer the front: shorter than a worker's own wait for the
# front, so a panel hears which worker was stuck, not only that the front was slow.
ASK_WAIT = WORKER_ASK_WAIT * 0.8


class WorkerHandle:
    """The front's view of one worker process: its channel, pending ops, connections."""

    def __init__(self, index: int, process: asyncio.subprocess.Process, channel: Channel):
        self.index, self.process, self.channel = index, process, channel
        self.alive = True
        self.pending: dict[int, asyncio.Future[dict[str, Any]]] = {}
        self.open: Counter[str] = Counter()  # connections handed over and not yet ended
        # Set when the worker says it serves (its imports done, HTTP up on worker 0).
        self.ready: asyncio.Future[None] = asyncio.get_running_loop().create_future()

    def send(self, message: dict[str, Any], fd: int | None = None) -> None:
        """One message on the channel, with the socket to hand over if any."""
        self.channel.send(message, fd)


class Fleet:
    """The front process: ports, the world registry, the workers."""

    def __init__(self, config: ServerConfig, procs: int) -> None:
        self.config, self.procs = config, procs
        self.workers: list[WorkerHandle] = []
        self.placement: dict[str, int] = {DEFAULT_WORLD: 0}  # world -> worker index
        self.lost: set[str] = set()
        self.ports: dict[str, int] = {}
        self._hosts: dict[str, str] = {}  # endpoint -> the address it is bound to
        self._listeners: list[socket.socket] = []
        self._tasks: set[asyncio.Task[Any]] = set()
        self._ids = itertools.count(1)
        self._routing: Counter[str] = Counter()  # accepted, hello not yet handed over
        self.refused_full: Counter[str] = Counter()  # refused at the fleet's limit
        self.closed = asyncio.Event()

    # --- start -------------------------------------------------------------------
    async def start(self) -> None:
        """Bind every port, spawn the workers, then accept on the three endpoints.

        Binding first: a port in use fails before any worker starts.  The HTTP and
        metrics sockets are bound here too and inherited by worker 0, which serves them
        (the panel, REST API, events and /metrics of the worlds it hosts, ``default``
        among them; list_worlds there answers for the whole fleet)."""
        listeners = self._bind_all()
        inherited = {e: s for e, s in listeners.items() if e in HTTP_FACES}
        try:
            for index in range(self.procs):
                self.workers.append(await self._spawn(index, inherited if index == 0 else {}))
            await self._all_ready()
        except BaseException:
            for sock in listeners.values():
                sock.close()
            await self.close()
            for worker in self.workers:  # a second worker's failure is the same story
                if worker.ready.done() and not worker.ready.cancelled():
                    worker.ready.exception()
            raise
        finally:
            for sock in inherited.values():
                sock.close()  # worker 0 holds its own copies
        for endpoint, listener in listeners.items():
            if endpoint not in inherited:
                self._listeners.append(listener)
                self._spawn_task(self._accept_loop(endpoint, listener))
        for endpoint, port in self.ports.items():
            log.info("listening", endpoint=endpoint, host=self._hosts[endpoint], port=port)
        if "http" in self.ports:
            shown = "127.0.0.1" if self._hosts["http"] in ("0.0.0.0", "::") else self._hosts["http"]
            log.info("panel", url=f"http://{shown}:{self.ports['http']}/")

    async def _all_ready(self) -> None:
        """Every worker serving: from then on "listening" means a hello is answered."""
        for worker in self.workers:
            try:
                await asyncio.wait_for(asyncio.shield(worker.ready), READY_WAIT)
            except TimeoutError:
                raise ChildProcessError(
                    f"fleet worker {worker.index} was not ready after {READY_WAIT:g} s"
                ) from None

    def _bind_all(self) -> dict[str, socket.socket]:
        """A listening socket per endpoint, or ListenError naming the first that fails."""
        wanted: dict[str, int | None] = {**self.config.endpoint_ports()}
        wanted.update(http=self.config.http_port, metrics=self.config.metrics_port)
        bound: dict[str, socket.socket] = {}
        try:
            for endpoint, port in wanted.items():
                if port is not None:
                    bound[endpoint] = self._bind(endpoint, port)
        except ListenError:
            for sock in bound.values():
                sock.close()
            raise
        return bound

    def _bind(self, endpoint: str, port: int) -> socket.socket:
        # The HTTP face follows serve's rule: loopback only without a control token.
        host = http_host(self.config, endpoint) if endpoint in HTTP_FACES else self.config.host
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        try:
            sock = socket.create_server((host, port), family=family, backlog=512)
        except OSError as exc:
            raise ListenError(endpoint, host, port, exc) from exc
        sock.setblocking(False)
        self._hosts[endpoint], self.ports[endpoint] = host, sock.getsockname()[1]
        return sock

    async def _spawn(self, index: int, inherited: dict[str, socket.socket]) -> WorkerHandle:
        front, back = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
        listening = {endpoint: sock.fileno() for endpoint, sock in inherited.items()}
        # Only the channel's fd and the index on the command line: the settings (tokens
        # among them) go as the channel's first message, readable by this worker alone.
        process = await asyncio.create_subprocess_exec(
            sys.executable,
            "-m",
            "commserver.server.fleet_worker",
            str(back.fileno()),
            str(index),
            pass_fds=(back.fileno(), *listening.values()),
        )
        back.close()
        worker: WorkerHandle
        channel = Channel(front, lambda message, _fd: self._on_message(worker, message))
        worker = WorkerHandle(index, process, channel)
        channel.send({"config": dataclasses.asdict(self.config), "listening": listening})
        channel.start()
        self._spawn_task(self._watch(worker))
        log.info("worker_started", worker=index, pid=process.pid)
        return worker

    def _spawn_task(self, coro: Any) -> None:
        task = asyncio.create_task(coro)
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    # --- accept and hand over ----------------------------------------------------
    async def _accept_loop(self, endpoint: str, listener: socket.socket) -> None:
        loop = asyncio.get_running_loop()
        while True:
            client, _addr = await loop.sock_accept(listener)
            self._spawn_task(self._route(endpoint, client))

    def _open(self, endpoint: str) -> int:
        """The fleet's open connections on an endpoint, those being routed included."""
        return self._routing[endpoint] + sum(w.open[endpoint] for w in self.workers if w.alive)

    async def _route(self, endpoint: str, client: socket.socket) -> None:
        """Count the connection against the fleet's limit, then hand it over."""
        full = self._open(endpoint) >= self.config.max_connections
        self._routing[endpoint] += 1
        try:
            await self._hand_over(endpoint, client, full)
        finally:
            self._routing[endpoint] -= 1

    async def _hand_over(self, endpoint: str, client: socket.socket, full: bool) -> None:
        """Read the first frame, then pass the socket to its world's worker."""
        try:
            async with asyncio.timeout(self.config.handshake_timeout):
                prefix, world = await self._read_hello(client)
        except TimeoutError:
            self._refuse(client, "handshake_timeout", "no hello within the handshake timeout")
            return
        except OSError:
            client.close()
            return
        if full:  # refused once its hello is read, so the error is not lost to a reset
            self.refused_full[endpoint] += 1
            self._refuse(
                client, "server_full", f"the {endpoint} endpoint is at its connection limit"
            )
            return
        if world in self.lost:
            self._refuse(client, "world_lost", f"the worker of world {quote(world)} died")
            return
        index = self.placement.get(world, 0)  # unknown: worker 0 says unknown_world
        worker = self.workers[index]
        if not worker.alive:
            self._refuse(client, "world_lost", f"the worker of world {quote(world)} died")
            return
        try:
            worker.send({"t": "conn", "endpoint": endpoint, "prefix": prefix}, client.fileno())
        except OSError:
            self._refuse(client, "world_lost", f"the worker of world {quote(world)} died")
            return
        worker.open[endpoint] += 1  # until the worker says it ended ("gone")
        client.close()  # the channel holds its own copy of the socket now

    async def _read_hello(self, client: socket.socket) -> tuple[bytes, str]:
        """The first frame's bytes exactly, and the world it names (or ``default``)."""
        header = await self._read_exactly(client, HEADER.size)
        (length,) = HEADER.unpack(header) if len(header) == HEADER.size else (0,)
        if not 0 < length <= self.config.max_frame_bytes:
            return header, DEFAULT_WORLD  # worker 0 refuses it exactly as `serve` would
        body = await self._read_exactly(client, length)
        try:
            hello = msgpack.unpackb(body)
        except (ValueError, msgpack.UnpackException):
            hello = None
        world = hello.get("world") if isinstance(hello, dict) else None
        return header + body, world if isinstance(world, str) else DEFAULT_WORLD

    @staticmethod
    async def _read_exactly(client: socket.socket, size: int) -> bytes:
        loop, data = asyncio.get_running_loop(), b""
        while len(data) < size:
            chunk = await loop.sock_recv(client, size - len(data))
            if not chunk:
                break
            data += chunk
        return data

    def _refuse(self, client: socket.socket, code: str, message: str) -> None:
        with contextlib.suppress(OSError):
            client.setblocking(True)
            client.settimeout(1.0)
            client.sendall(encode_frame(pack(error_frame(code, message))))
        client.close()

    # --- the channel: world ops asked by workers, answers to the front's ops ------
    def _on_message(self, worker: WorkerHandle, message: dict[str, Any]) -> None:
        kind = message["t"]
        if kind == "done":
            future = worker.pending.pop(message["id"], None)
            if future is not None and not future.done():
                future.set_result(message)
        elif kind == "gone":
            worker.open[message["endpoint"]] -= 1
        elif kind == "ready" and not worker.ready.done():
            worker.ready.set_result(None)
        elif kind == "ask":
            self._spawn_task(self._answer(worker, message))

    async def _answer(self, worker: WorkerHandle, ask: dict[str, Any]) -> None:
        reply = await self.world_op(ask["op"], ask["args"])
        reply = {"ok": False, **reply} if "code" in reply else {"ok": True, "result": reply}
        with contextlib.suppress(OSError):
            worker.send({"t": "answer", "id": ask["id"], **reply})

    async def world_op(self, op: str, args: dict[str, Any]) -> dict[str, Any]:
        """create_world, list_worlds or remove_world across the fleet."""
        if op == "list_worlds":
            worlds = await self._list()
            return worlds if isinstance(worlds, dict) else {"worlds": worlds}
        name = args["name"]
        if op == "create_world":
            if name in self.placement:
                return {"code": "world_exists", "message": f"a world named {quote(name)} exists"}
            index = self._least_loaded()
            done = await self._ask(index, "create_world", args)
            if done["ok"]:
                self.placement[name] = index
                done["result"]["worker"] = index
                log.info("world_placed", world=name, worker=index)  # where to look for it
        else:
            if name in self.lost:
                self.lost.discard(name)
                self.placement.pop(name, None)
                return {"removed": name, "connections_closed": 0, "lost": True}
            done = await self._ask(self.placement.get(name, 0), "remove_world", args)
            if done["ok"]:
                self.placement.pop(name, None)
        if not done["ok"]:
            return {"code": done["code"], "message": done["message"]}
        result: dict[str, Any] = done["result"]
        return result

    def _least_loaded(self) -> int:
        alive = [w.index for w in self.workers if w.alive]
        if not alive:
            return 0
        load = dict.fromkeys(alive, 0)
        for index in self.placement.values():
            if index in load:
                load[index] += 1
        return min(alive, key=lambda i: (load[i], i))

    async def _list(self) -> list[dict[str, Any]] | dict[str, Any]:
        """Every world, or the error of a live worker that did not answer (never a list
        that silently leaves that worker's worlds out)."""
        out: list[dict[str, Any]] = []
        for worker in self.workers:
            names = [
                n for n, i in self.placement.items() if i == worker.index and n not in self.lost
            ]
            if worker.alive and names:
                done = await self._ask(worker.index, "describe", {"names": names})
                if done["ok"]:
                    out += [{**world, "worker": worker.index} for world in done["result"]]
                elif done["code"] != "world_lost":  # a dead worker's worlds show as lost
                    return {"code": done["code"], "message": done["message"]}
        out += [{"name": n, "worker": self.placement[n], "lost": True} for n in sorted(self.lost)]
        return out

    async def _ask(self, index: int, op: str, args: dict[str, Any]) -> dict[str, Any]:
        worker = self.workers[index]
        if not worker.alive:
            return {"ok": False, "code": "world_lost", "message": f"worker {index} died"}
        request_id = next(self._ids)
        future: asyncio.Future[dict[str, Any]] = asyncio.get_running_loop().create_future()
        worker.pending[request_id] = future
        try:
            worker.send({"t": "op", "id": request_id, "op": op, "args": args})
            async with asyncio.timeout(ASK_WAIT):
                return await future
        except TimeoutError:
            message = f"fleet worker {index} did not answer {op} within {ASK_WAIT:g} s"
            return {"ok": False, "code": TIMEOUT_CODE, "message": message}
        except OSError:
            return {"ok": False, "code": "world_lost", "message": f"worker {index} died"}
        finally:
            worker.pending.pop(request_id, None)

    # --- failure and shutdown -----------------------------------------------------
    async def _watch(self, worker: WorkerHandle) -> None:
        code = await worker.process.wait()
        worker.alive = False
        if not worker.ready.done() and self._closing:
            worker.ready.cancel()
        elif not worker.ready.done():
            message = f"fleet worker {worker.index} exited with status {code} before it was ready"
            worker.ready.set_exception(ChildProcessError(message))
        if self.closed.is_set() or self._closing:
            return
        lost = sorted(n for n, i in self.placement.items() if i == worker.index)
        self.lost.update(lost)
        log.error("worker_lost", worker=worker.index, returncode=code, worlds=lost)
        for future in worker.pending.values():
            if not future.done():
                future.set_result({"ok": False, "code": "world_lost", "message": "worker died"})

    _closing = False

    async def close(self) -> None:
        """Stop accepting, let every worker shut down in order, kill any that hang."""
        self._closing = True
        for listener in self._listeners:
            listener.close()
        for task in list(self._tasks):
            task.cancel()
        for worker in self.workers:
            await worker.channel.close()  # the worker sees the end and shuts down
        # One deadline for all: they shut down side by side, so a pod's grace period
        # need only outlast STOP_WAIT, not STOP_WAIT per worker.
        waits = [asyncio.ensure_future(w.process.wait()) for w in self.workers]
        if waits:
            await asyncio.wait(waits, timeout=STOP_WAIT)
        for worker in self.workers:
            if worker.process.returncode is None:
                worker.process.kill()
                await worker.process.wait()
        log.info("stopped")
        self.closed.set()
