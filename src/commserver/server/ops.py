"""The one op dispatcher: every op a face runs (control TCP, HTTP, ``serve --scenario``).

``Dispatcher.run`` checks and runs one op of ``protocol/ops.py`` on a world, adds what
the server knows to ``stats`` and ``get_config``, kicks the robots an op removed
(``remove_robot``, ``reset``), counts it by op and outcome and publishes it as a control
event.  Each face's policy is a row of ``FACES``: the peers' faces are counted and
published, the scenario's timeline runs on the model only (as ``commserver run`` does)
and kicks with its own message.

A world op on a fleet worker returns an awaitable (its front answers it).  The
dispatcher bounds it with ``op_timeout``: a result that never comes is answered with
the non-fatal ``op_timeout``, so no face waits on it for ever.
"""

from __future__ import annotations

import asyncio
import inspect
from collections import Counter
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import structlog

from commserver.exceptions import CommServerError
from commserver.protocol.ops import OPS, run_op
from commserver.server.host import VIA_CONTROL, VIA_HTTP, VIA_SCENARIO

if TYPE_CHECKING:
    from commserver.server.worlds import World, WorldHost

log = structlog.get_logger("commserver")
STREAM_OPS = ("subscribe", "unsubscribe")  # ops of a control connection, not of the model
TIMEOUT_CODE = "op_timeout"  # non-fatal: an op's awaited answer did not come in time


@dataclass(frozen=True, slots=True)
class Face:
    """How one face runs ops."""

    counted: bool  # counted in ``op_counts`` and published as a control event
    server: bool  # the server's ops too (worlds, stream ops refused), stats/config added
    removed: str  # the kick message of a robot remove_robot removed
    reset: str  # the kick message of a robot reset removed


_PANEL = Face(
    counted=True,
    server=True,
    removed="the control panel removed this robot",
    reset="the control panel reset the server",
)
FACES = {
    VIA_CONTROL: _PANEL,
    VIA_HTTP: _PANEL,
    VIA_SCENARIO: Face(
        counted=False,
        server=False,
        removed="the scenario removed this robot",
        reset="the scenario removed this robot",
    ),
}


class Dispatcher:
    """Runs ops for a server; ``counts`` is (op, ``ok`` or error code) -> how many."""

    def __init__(
        self,
        world_host: Callable[[], WorldHost],
        server_stats: Callable[[], dict[str, object]],
        effective_config: Callable[[], dict[str, object]],
        timeout: float,
    ) -> None:
        self.world_host = world_host
        self.server_stats = server_stats
        self.effective_config = effective_config
        self.timeout = timeout
        self.counts: Counter[tuple[str, str]] = Counter()

    def run(self, world: World, op: str, args: dict[str, Any], via: str) -> object:
        """One op on ``world`` as the face ``via`` runs it: its result, or an awaitable
        of it bounded by the op timeout; raises the CommServerError refusing it."""
        face = FACES[via]
        label = op if op in OPS else "unknown"  # a bounded label set for the metrics
        try:
            result = self._run(face, world, op, args)
        except CommServerError as exc:
            self._count(face, label, exc.code)
            raise
        if inspect.isawaitable(result):
            return self._later(face, label, op, result)
        self._kick_removed(face, world, op, args, result)
        self._done(face, world, label, op, args, via)
        return result

    def _count(self, face: Face, label: str, outcome: str) -> None:
        if face.counted:
            self.counts[(label, outcome)] += 1

    async def _later(self, face: Face, label: str, op: str, pending: Awaitable[object]) -> object:
        """An awaited result (a fleet's world ops), counted when it comes, or
        ``op_timeout`` after ``timeout`` seconds."""
        try:
            async with asyncio.timeout(self.timeout):
                result = await pending
        except TimeoutError:
            self._count(face, label, TIMEOUT_CODE)
            message = f"{op} was not answered within {self.timeout:g} s"
            raise CommServerError(message, code=TIMEOUT_CODE) from None
        except CommServerError as exc:
            self._count(face, label, exc.code)
            raise
        self._count(face, label, "ok")
        return result

    def _done(
        self, face: Face, world: World, label: str, op: str, args: dict[str, Any], via: str
    ) -> None:
        if not face.counted:
            return
        self.counts[(label, "ok")] += 1
        if not OPS[op].read_only:
            log.info("control_op", op=op, args=args, via=via, world=world.name)
            world.events.control(op, args, via)

    def _run(self, face: Face, world: World, op: str, args: dict[str, Any]) -> object:
        if not face.server:  # the model only, as ``commserver run`` runs a scenario's ops
            return run_op(world.core, op, args)
        if op in STREAM_OPS:
            raise CommServerError(f"{op} is a stream op of the control endpoint", code="stream_op")
        spec = OPS.get(op)
        if spec is not None and spec.server:  # the worlds themselves: create, list, remove
            return run_op(self.world_host(), op, args)
        result = run_op(world.core, op, args)
        if op == "stats":
            assert isinstance(result, dict)
            result["server"] = self.server_stats()
            result["world"] = world.name
            result["trace_state"] = _trace_state(world)
        elif op == "get_config":
            assert isinstance(result, dict)
            result.update(self.effective_config())
            result.update(world=world.name, seed=world.seed)  # this world's own
            result["trace_state"] = _trace_state(world)
        return result

    @staticmethod
    def _kick_removed(
        face: Face, world: World, op: str, args: dict[str, Any], result: object
    ) -> None:
        """Close the connections of the robots the op removed (the model forgot them)."""
        if op == "remove_robot":
            world.kick_robot(args["name"], "removed", face.removed)
        elif op == "reset" and isinstance(result, dict):
            for name in result.get("removed", ()):
                world.kick_robot(name, "removed", face.reset)


def _trace_state(world: World) -> dict[str, object] | None:
    """The world's trace (serve --trace), or None when it is not traced here."""
    trace = world.trace
    return trace.state() if trace is not None and trace.started else None
