"""``Host``: what a connection, a face or the scenario runner may ask of the server.

Sessions (robot, environment, control), the HTTP API and its WebSocket, the metrics
collector and ``serve --scenario`` are given a ``Host``, never the ``CommServer``
itself: they read the settings, look a world up, count, and run ops through the one
dispatcher (``server/ops.py``), and nothing else.  ``CommServer`` (``server/app.py``)
implements it; only the entry points that start a server import ``server.app``, so the
modules of ``server/`` import each other without a cycle (tests/test_architecture.py).

Who uses what:

- ``config``: the settings and limits every session reads (frame and outbox bounds,
  timeouts, rate limits, name lengths).
- ``token(endpoint)``: the token a face expects (``trust.token_refusal`` is the one
  check of all of them).
- ``world(name)``: the world a hello, a ``?world=`` or a scenario names.
- ``worlds``, ``counters``, ``op_counts``, ``sessions``: read by the metrics collector.
- ``count(key)``: the server's own counters (errors, drops, limits).
- ``run_op(world, op, args, via)``: one op, as every face runs it.
- ``create_world`` and ``scenario``: ``serve --scenario`` makes its world and says
  where its timeline stands (``get_config``'s ``timeline``).
"""

from __future__ import annotations

from collections.abc import Collection, Iterable, Mapping
from typing import TYPE_CHECKING, Any, Protocol

if TYPE_CHECKING:
    from commserver.config import ServerConfig
    from commserver.server.worlds import Peer, World

# The faces an op arrives by (``run_op``'s ``via``): the two a peer uses are counted and
# published as control events; the scenario's timeline is the server's own doing.
VIA_CONTROL = "control"
VIA_HTTP = "http"
VIA_SCENARIO = "scenario"


class Described(Protocol):
    """Something that says where it stands (a live scenario's timeline)."""

    def describe(self) -> dict[str, Any]:
        """A JSON-able view of its state."""
        ...


class Host(Protocol):
    """The server as its connections and faces see it (see the module docstring)."""

    scenario: Described | None  # ``serve --scenario``'s timeline, once it is attached

    @property
    def config(self) -> ServerConfig:
        """The settings the server runs with (frozen)."""
        ...

    @property
    def worlds(self) -> Iterable[World]:
        """Every hosted world, ``default`` first."""
        ...

    @property
    def counters(self) -> Mapping[str, int]:
        """The server's own counters (``count``), read-only."""
        ...

    @property
    def op_counts(self) -> Mapping[tuple[str, str], int]:
        """Ops run by peers: (op, ``ok`` or the error code) -> how many."""
        ...

    @property
    def sessions(self) -> Collection[Peer]:
        """Every open TCP connection."""
        ...

    def world(self, name: str | None = None) -> World:
        """The world named ``name`` (None: ``default``); raises ``UnknownWorldError``
        (or ``WorldLostError``) when it is not hosted."""
        ...

    def create_world(self, name: str) -> World:
        """A new world with the server's seed (``create_world``'s errors)."""
        ...

    def token(self, endpoint: str) -> str | None:
        """The token ``endpoint`` expects (``http``: the control token), or None."""
        ...

    def count(self, key: str, n: int = 1) -> None:
        """Add ``n`` to the server's counter ``key`` (``errors.CODE``, ...)."""
        ...

    def run_op(self, world: World, op: str, args: dict[str, Any], via: str) -> object:
        """Run ``op`` on ``world`` as the face ``via`` asks (``VIA_*``): its result,
        or an awaitable of it (a fleet's world ops ask another process), which is
        bounded by the op timeout.  Raises the ``CommServerError`` refusing it."""
        ...
