"""The shared medium's state (radio v2, part 2): its parameters, the senders' transmit
queues, and per-robot counters.

Four models, all off by default: ``bandwidth`` (transmit queues), ``rx_capacity``,
``contention`` and ``expiry`` (``radio/`` holds each rule).  Their parameters live in
their own store at two scopes, system and robot (a robot's bandwidth, capacity, TTL,
...); a pair or directed link has none.  ``boundary`` is True while bandwidth, receive
capacity or contention is on: then every message waits in its sender's queue and a
tick's transmissions are resolved together at the tick boundary (``medium_path.py``).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterator

from commserver.core.params import Param, ParamStore, Value
from commserver.core.radio import bandwidth, contention, expiry, rxcap
from commserver.core.radio.bandwidth import TransmitQueue
from commserver.core.types import Reason

PARAMS: tuple[Param, ...] = (
    *bandwidth.PARAMS,
    *rxcap.PARAMS,
    *contention.PARAMS,
    *expiry.PARAMS,
)
TABLE: dict[str, Param] = {p.key: p for p in PARAMS}
MODELS: dict[str, tuple[Param, ...]] = {}
for _param in PARAMS:
    MODELS[_param.model] = (*MODELS.get(_param.model, ()), _param)
ROBOT_MODELS = tuple(m for m, params in MODELS.items() if any(p.role for p in params))


def whole(value: Value) -> int:
    """An integer parameter's value (the checks made it an int)."""
    assert isinstance(value, int)
    return value


class RobotMedium:
    """One robot's transmit queue and its medium counters (sender and receiver side)."""

    __slots__ = ("dropped", "lost", "queue", "transmitted")

    def __init__(self) -> None:
        self.queue = TransmitQueue()
        self.transmitted = 0  # messages that went on the air
        self.dropped: Counter[Reason] = Counter()  # its messages: tx_queue_full, expired
        self.lost: Counter[Reason] = Counter()  # copies to it: collision, half_duplex, ...

    def snapshot(self) -> dict[str, object]:
        """The ``medium`` part of get_robot."""
        return {
            "tx_queue": {"messages": len(self.queue), "bytes": self.queue.bytes},
            "transmitted": self.transmitted,
            "dropped": {str(r): n for r, n in sorted(self.dropped.items()) if n},
            "lost": {str(r): n for r, n in sorted(self.lost.items()) if n},
        }


class Medium:
    """Medium parameters (system and robot scope), queues and counters."""

    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        """Off, as it started: no parameter, no queue, no counter (a reset; the parts
        that hold this medium keep holding it)."""
        self.params = ParamStore(TABLE)
        self.robots: dict[str, RobotMedium] = {}
        self.boundary = False  # resolve transmissions at the tick boundary
        self.expiring = False  # some TTL is set: new copies carry their expiry tick
        self.carrying = False  # some TTL was set: a queued copy may carry an expiry tick
        self.seen = False  # was ever on: stats show ``transmitting`` from then on
        self._cache: dict[str, dict[str, Value]] = {}
        self._version = -1

    def refresh(self) -> None:
        """Recompute which models are on (after any parameter change)."""
        values = [self.params.system, *self.params.robot.values()]
        self.boundary = any(
            v.get("bandwidth.tx_bits_per_tick")
            or v.get("rx_capacity.rx_bits_per_tick")
            or v.get("contention.half_duplex")
            or v.get("contention.model", "none") != "none"
            for v in values
        )
        self.expiring = any(v.get("expiry.ttl_ticks", "none") != "none" for v in values)
        # A copy's TTL is fixed when it is sent: unsetting the TTL later keeps it.
        self.carrying = self.carrying or self.expiring
        self.seen = self.seen or self.boundary

    def of(self, name: str) -> dict[str, Value]:
        """A robot's effective medium parameters: robot scope > system > default."""
        if self._version != self.params.version:
            self._cache.clear()
            self._version = self.params.version
        found = self._cache.get(name)
        if found is None:
            own, system = self.params.robot.get(name, {}), self.params.system
            found = self._cache[name] = {
                key: own.get(key, system.get(key, p.default))
                if p.role
                else system.get(key, p.default)
                for key, p in TABLE.items()
            }
        return found

    def robot(self, name: str) -> RobotMedium:
        """A robot's queue and counters (created empty)."""
        found = self.robots.get(name)
        if found is None:
            found = self.robots[name] = RobotMedium()
        return found

    def waiting(self) -> Iterator[tuple[str, TransmitQueue]]:
        """Every non-empty transmit queue, by sender name (the canonical order)."""
        for name in sorted(self.robots):
            queue = self.robots[name].queue
            if queue.entries:
                yield name, queue

    def transmitting(self) -> int:
        """Messages in every transmit queue."""
        return sum(len(r.queue) for r in self.robots.values())

    def forget(self, name: str) -> None:
        """Drop a removed robot's parameters (its queue is emptied by the caller)."""
        self.params.forget(name)
        self.robots.pop(name, None)
        self.refresh()
