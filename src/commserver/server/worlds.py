"""Many isolated worlds in one server: each its own core, clock and sessions.

A world is what one server was before: a ``CommSystem`` (robots, parameters, radio
profile, seed, queues, counters), the robot sessions by name and the one environment
connection.  Sessions look their world up once, at ``hello``; nothing a world does reads
or changes another, so a world's deliveries depend on its own seed and frames only (the
thesis's reproducibility rule, per world).
"""

from __future__ import annotations

import asyncio
from collections import Counter
from collections.abc import Awaitable, Callable, Iterable, Iterator
from typing import TYPE_CHECKING, Any, Protocol

import structlog

from commserver.config import ServerConfig, load_radio_profile
from commserver.core import CommSystem, Reason
from commserver.core.validate import check_name, check_seed
from commserver.exceptions import (  # the world errors are re-exported from here
    InvalidArgumentError,
    TooManyWorldsError,
    UnknownWorldError,
    WorldExistsError,
    WorldLostError,
    WorldRemovedError,
)
from commserver.protocol.codec import pack
from commserver.protocol.framing import encode_frame
from commserver.protocol.robot import SharedFrames, encode_deliver, encode_delivers
from commserver.quoting import quote
from commserver.server.events import EventHub
from commserver.trace.recorder import TracedCore

if TYPE_CHECKING:
    from commserver.server.outbox import Outbox
    from commserver.server.trace import TraceWriter

log = structlog.get_logger("commserver")
DEFAULT_WORLD = "default"
TICK_ACK_WAIT = 1.0  # seconds tick_ack waits for robots' writes before going anyway
__all__ = [
    "DEFAULT_WORLD",
    "LocalHost",
    "TooManyWorldsError",
    "UnknownWorldError",
    "World",
    "WorldExistsError",
    "WorldHost",
    "WorldLostError",
    "WorldRegistry",
    "WorldRemovedError",
]


class Peer(Protocol):
    """A connection as a world sees it (any endpoint's session): it can be closed."""

    @property
    def endpoint(self) -> str:
        """``robot``, ``environment`` or ``control``."""
        ...

    @property
    def outbox(self) -> Outbox:
        """Its frames waiting to be written."""
        ...

    def kick(self, code: str, message: str) -> None:
        """Close it from the server's side with a final error frame."""
        ...


class RobotPeer(Peer, Protocol):
    """A robot's connection as its world delivers to it."""

    name: str | None  # None until its hello registered it
    step_markers: bool  # it asked for a ``tick`` frame after each tick's deliveries
    radio_metadata: bool  # its deliver frames carry the receiver's radio metadata
    slow_episode: bool  # its outbox refused a copy and has not drained since
    slow_timer: asyncio.TimerHandle | None  # the episode's grace (slow_consumer disconnect)


class World:
    """One isolated world: its core, its robots' sessions, its environment, its clock."""

    def __init__(
        self,
        name: str,
        config: ServerConfig,
        counters: Counter[str],
        seed: int | None = None,
        radio: dict[str, Any] | None = None,
    ) -> None:
        self.name, self.config, self.counters = name, config, counters
        self.seed = config.seed if seed is None else seed
        # serve --trace records every world, each in its own file (trace_path).
        traced = config.trace is not None
        self.core: CommSystem = (TracedCore if traced else CommSystem)(
            self.seed,
            queue_limit=config.queue_limit,
            max_robots=config.max_robots,
            max_groups_per_robot=config.max_groups_per_robot,
            max_name_length=config.max_name_length,
        )
        if radio is not None:
            self.core.load_radio_profile(radio)
        elif config.radio is not None:
            self.core.load_radio_profile(load_radio_profile(config.radio))
        self.robots: dict[str, RobotPeer] = {}
        self.environment: Peer | None = None
        self.sessions: set[Peer] = set()
        self.clock_task: asyncio.Task[None] | None = None
        # This world's live events and per-tick log line (its own subscribers only).
        self.events: EventHub = EventHub(self.core, self.seed, name)
        # Delivery latency in ticks -> copies, counted only while metrics are on.
        self.latency: Counter[int] | None = Counter() if config.metrics_port is not None else None
        # Called with the new tick after the clock moved, before its deliveries
        # (``serve --scenario`` runs its timeline here, on the world it names).
        self.tick_hooks: list[Callable[[int], object]] = []
        self.trace: TraceWriter | None = None  # with serve --trace: its file (trace_path)
        # Receivers whose copies robots' sends made due this event-loop turn, in the order
        # they were named, and the one round scheduled for them (deliver_soon).
        self.soon: dict[str, None] = {}
        self._soon_round: asyncio.Handle | None = None

    def describe(self) -> dict[str, object]:
        """What list_worlds says about this world."""
        return {
            "name": self.name,
            "seed": self.seed,
            "tick": self.core.tick,
            "robots": len(self.core.list_robots()),
            "connections": len(self.sessions),
            "environment": self.environment is not None,
        }

    # --- delivery ----------------------------------------------------------------
    def deliver(self, names: Iterable[str]) -> int:
        """Hand the due copies of these robots to their connections; return how many."""
        frames: SharedFrames = {}  # one encoding per (message, received_tick)
        # The core says who is connected (a connected robot is a registered one); a
        # session whose robot it no longer connects (just removed, its connection not yet
        # closed) gets nothing.
        is_connected, robots = self.core.is_connected, self.robots
        return sum(
            self._deliver_one(robots[n], frames) for n in names if n in robots and is_connected(n)
        )

    def deliver_soon(self, names: Iterable[str]) -> None:
        """Deliver to these robots in this world's one round of the event-loop turn.

        Robots' sends make copies due at once; the reads that are ready in the same turn
        then share one round per receiver (one peek, one encoding pass, one write)
        instead of one per sender.  The round runs from a ``call_soon`` callback, or
        earlier from ``settle``, which everything else that reads or changes the
        world's queues calls first (a tick, an op, the world's close), so the copies
        are handed out exactly as if each sender's round had run at once; only the
        moment they reach the transport moves, by at most one loop turn.
        """
        self.soon.update(dict.fromkeys(names))
        if self._soon_round is None:
            self._soon_round = asyncio.get_running_loop().call_soon(self._run_soon)

    def settle(self) -> int:
        """Run the pending round of ``deliver_soon`` now (if any); how many it handed out."""
        if self._soon_round is None:
            return 0
        self._soon_round.cancel()
        return self._run_soon()

    def _run_soon(self) -> int:
        # A receiver gone since (disconnected, removed, its world closed) is skipped by
        # deliver: its copies stay queued, as for any robot that is not connected.
        self._soon_round = None
        names, self.soon = self.soon, {}
        return self.deliver(names)

    def _deliver_one(self, session: RobotPeer, frames: SharedFrames) -> int:
        assert session.name is not None
        name, outbox, total = session.name, session.outbox, 0
        if outbox.sealed:
            return 0  # closing: its copies stay queued for a resume (not a slow consumer)
        limit = outbox.max_frames
        while True:
            batch = self.core.peek_due(name, limit)
            if session.radio_metadata:  # encoded per copy: the metadata is the receiver's own
                encoded = [encode_deliver(copy, metadata=True) for copy in batch]
            else:
                encoded = encode_delivers(batch, frames)
            handed = outbox.put_many(encoded)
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

    def _outbox_full(self, session: RobotPeer) -> None:
        """The outbox refused a copy: an episode starts (counted under either policy;
        it ends when the outbox drains), then ``drop`` drops what is due and
        ``disconnect`` arms the episode's grace."""
        assert session.name is not None
        new_episode = not session.slow_episode
        if new_episode:
            session.slow_episode = True
            self.counters["connections.slow_consumer_episodes"] += 1
        if self.config.slow_consumer == "drop":
            dropped = self.core.drop_due(session.name, Reason.SLOW_CONSUMER)
            log.debug("slow_consumer_drop", name=session.name, dropped=dropped)
            return
        if new_episode:  # its own grace, from now
            session.slow_timer = asyncio.get_running_loop().call_later(
                self.config.slow_consumer_grace, self._check_slow, session
            )

    def _check_slow(self, session: RobotPeer) -> None:
        # Runs only while the episode that armed it lasts: on_space and on_close cancel it.
        # Its grace is over either way: a later refusal starts a new episode.  The turn's
        # send round first: copies it has not yet offered are no sign of a slow reader.
        self.settle()
        session.slow_timer = None
        session.slow_episode = False
        if (
            session.name is not None
            and self.core.is_robot_exist(session.name)
            and self.core.has_due(session.name)
        ):
            self.counters["connections.slow_consumer_closed"] += 1
            session.kick("slow_consumer", "the robot did not read its deliveries in time")

    async def run_tick(self, tick: int) -> int:
        """Advance the clock and deliver what is due, then step markers; wait for writes."""
        delivered, waits = self.begin_tick(tick)
        return await self.finish_tick(waits, delivered) if waits else delivered

    def begin_tick(self, tick: int) -> tuple[int, list[Awaitable[None]]]:
        """``run_tick`` up to its wait: the copies delivered, and the writes to wait for
        (none when every robot's outbox is already written: the environment's tick is
        then answered without an await).

        The turn's pending send round (``deliver_soon``) runs first, before the clock
        moves: its copies were due at the old tick (a TTL or the latency counts them
        there), and they reach each receiver before this tick's copies and marker.  The
        tick's own round stays synchronous, so its ack still follows its writes.
        """
        self.settle()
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
        waits: list[Awaitable[None]] = [
            s.outbox.wait_written(s.outbox.enqueued)
            for s in self.robots.values()
            if s.outbox.written < s.outbox.enqueued
        ]
        return delivered, waits

    async def finish_tick(self, waits: list[Awaitable[None]], delivered: int) -> int:
        """Wait until the tick's deliveries are written, within TICK_ACK_WAIT (counted
        when it runs out: the tick is acked anyway); ``delivered`` is handed back."""
        try:
            async with asyncio.timeout(TICK_ACK_WAIT):
                await asyncio.gather(*waits)
        except TimeoutError:
            self.counters["ticks.ack_wait_timeout"] += 1
        return delivered

    def start_clock(self, seconds: float) -> None:
        """Run this world's internal clock (only while no environment owns its time)."""
        self.clock_task = asyncio.create_task(self._run_clock(seconds), name=f"clock-{self.name}")

    async def _run_clock(self, seconds: float) -> None:
        while True:
            await asyncio.sleep(seconds)
            if self.environment is None:
                await self.run_tick(self.core.tick + 1)

    def kick_robot(self, name: str, code: str, message: str) -> None:
        """Close a robot's connection, if it has one; from now on it is no robot's
        session (``robots`` holds only the sessions of robots the core has connected)."""
        session = self.robots.pop(name, None)
        if session is None:
            return
        if self.core.is_robot_exist(name):
            self.core.disconnect(name)
        session.kick(code, message)

    def close(self, code: str, message: str) -> None:
        """Stop the clock and close every connection bound to this world, and its
        event subscribers (a panel's WebSocket on it too).  The turn's pending send
        round runs first, so its copies go out before the connections' final frames."""
        self.settle()
        if self.clock_task is not None:
            self.clock_task.cancel()
        self.events.close()  # first: a subscriber's last event goes out before its kick
        for session in list(self.sessions):
            session.kick(code, message)


def trace_path(path: str, world: str) -> str:
    """Where ``serve --trace PATH`` writes a world's trace: PATH for ``default`` (as
    before worlds), ``PATH.<world>`` beside it for any other (a world name holds no
    ``/``: letters, digits, '_', '.' and '-')."""
    return path if world == DEFAULT_WORLD else f"{path}.{world}"


class WorldRegistry:
    """The worlds one server hosts, by name; ``default`` always exists."""

    def __init__(self, config: ServerConfig, counters: Counter[str]) -> None:
        self.config, self.counters = config, counters
        self._worlds: dict[str, World] = {}
        # Names whose world died with its process (a Ray host's restart), each with the
        # sentence a hello or an op naming it gets, so the loss is never silent.
        self.lost: dict[str, str] = {}
        self.default = self.create(DEFAULT_WORLD)

    def __iter__(self) -> Iterator[World]:
        return iter(list(self._worlds.values()))

    def __len__(self) -> int:
        return len(self._worlds)

    def get(self, name: str | None) -> World:
        """The world named in a hello or an op (None is ``default``)."""
        world = self._worlds.get(DEFAULT_WORLD if name is None else name)
        if world is None and name in self.lost:
            raise WorldLostError(self.lost[name])
        if world is None:
            raise UnknownWorldError(f"no world named {quote(name)}; create_world makes one")
        return world

    def create(
        self, name: str, seed: int | None = None, radio: dict[str, Any] | None = None
    ) -> World:
        """A new, empty world; its clock starts if the server runs one."""
        if not isinstance(name, str):
            raise InvalidArgumentError("name", f"must be a string, not {quote(name)}")
        check_name(name, "name", self.config.max_name_length)
        if name in self._worlds:
            raise WorldExistsError(f"a world named {quote(name)} already exists")
        if len(self._worlds) >= self.config.max_worlds:
            raise TooManyWorldsError(
                f"this server hosts {self.config.max_worlds} worlds, its --max-worlds"
            )
        if seed is not None:
            check_seed(seed)  # a 64-bit integer: list_worlds and the trace carry it
        if radio is not None and not isinstance(radio, dict):
            raise InvalidArgumentError("radio", f"must be a [radio] table, not {quote(radio)}")
        world = World(name, self.config, self.counters, seed, radio)
        self._worlds[name] = world
        self.lost.pop(name, None)  # created again: no longer lost
        return world

    def remove(self, name: str) -> World:
        """Forget a world and close its connections (code ``world_removed``)."""
        if name == DEFAULT_WORLD:
            raise InvalidArgumentError("name", "the default world cannot be removed")
        world = self.get(name)
        del self._worlds[name]
        gone = WorldRemovedError(f"the world {quote(name)} was removed")
        world.close(gone.code, gone.message)
        log.info("world_removed", world=name)
        return world


class WorldHost(Protocol):
    """What the world ops run on: this server's registry, or a fleet's front."""

    def create_world(self, name: str, seed: object, radio: object) -> object: ...
    def list_worlds(self) -> object: ...
    def remove_world(self, name: str) -> object: ...


class WorldOwner(Protocol):
    """What ``LocalHost`` runs the world ops on: one server's own worlds."""

    @property
    def worlds(self) -> WorldRegistry:
        """Every hosted world, by name."""
        ...

    def create_world(
        self, name: str, seed: int | None = None, radio: dict[str, Any] | None = None
    ) -> World:
        """A new world (its clock and trace started as the server runs them)."""
        ...

    def remove_world(self, name: str) -> World:
        """Forget a world and close its connections."""
        ...


class LocalHost:
    """The world ops of one server: its own registry."""

    def __init__(self, server: WorldOwner) -> None:
        self.server = server

    def create_world(self, name: str, seed: object, radio: object) -> dict[str, object]:
        """create_world: the new world's description."""
        world = self.server.create_world(name, seed, radio)  # type: ignore[arg-type]
        return world.describe()

    def list_worlds(self) -> dict[str, object]:
        """list_worlds: every world by name."""
        return {"worlds": [w.describe() for w in self.server.worlds]}

    def remove_world(self, name: str) -> dict[str, object]:
        """remove_world: what the world held when it went."""
        world = self.server.remove_world(name)
        return {"removed": name, "connections_closed": len(world.sessions)}
