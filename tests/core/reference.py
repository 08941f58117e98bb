"""An obviously-correct, slow reference of the delivery rules, for the stateful test.

It is written from the rules as the README states them (User Manual 4.2, SRS 3.2, the
OCL invariants), not from the core's code: plain dicts and lists, every copy decided
by scanning everything, no index, no fast paths.  The stateful test applies each call
to both, only when the real model accepted it (validation is tested elsewhere), and
compares every queue after every step.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from commserver.core.draws import loss_draw, seed_key

BITS = {"broadcast": 1, "p2p": 2, "multicast": 4}


@dataclass
class Robot:
    comm_type: int = 0
    send_link: bool = True
    receive_link: bool = True
    range: float | None = None
    connected: bool = False
    groups: set[str] = field(default_factory=set)
    seq: int = 0


# A pending copy: (received_tick, arrival, sender, seq, kind, to, content)
Entry = tuple[int, int, str, int, str, str, object]


@dataclass
class Reference:
    seed: int
    queue_limit: int
    tick: int = 0
    link: bool = True
    range: float | None = None
    delay: int = 0
    prob: float | None = None
    robots: dict[str, Robot] = field(default_factory=dict)
    presets: dict[str, Robot] = field(default_factory=dict)
    pair_delay: dict[frozenset[str], int] = field(default_factory=dict)
    pair_prob: dict[frozenset[str], float] = field(default_factory=dict)
    distances: dict[frozenset[str], float] = field(default_factory=dict)
    positions: dict[str, tuple[float, float]] = field(default_factory=dict)
    queues: dict[str, list[Entry]] = field(default_factory=dict)
    arrivals: int = 0

    # --- robots -----------------------------------------------------------------------
    def register(self, name: str, comm_type: int) -> None:
        robot = self.robots.get(name) or self.presets.pop(name, None) or Robot()
        self.robots[name] = robot
        self.queues.setdefault(name, [])
        lost = [kind for kind, bit in BITS.items() if robot.comm_type & bit and not comm_type & bit]
        robot.comm_type, robot.connected = comm_type, True
        for kind in lost:  # copies of a kind it lost, sent or held, go
            self._drop(_of_kind(kind, name))

    def disconnect(self, name: str) -> None:
        self.robots[name].connected = False

    def remove(self, name: str) -> None:
        if name not in self.robots:
            self.presets.pop(name, None)
        else:
            del self.robots[name]
            del self.queues[name]
            for queue in self.queues.values():
                queue[:] = [e for e in queue if e[2] != name]
        for table in (self.pair_delay, self.pair_prob):
            for key in [k for k in table if name in k]:
                del table[key]
        # Where a removed robot was is forgotten too (issue 18: geometry is kept for
        # robots only): its position and every distance it is part of.
        self.positions.pop(name, None)
        for key in [k for k in self.distances if name in k]:
            del self.distances[key]

    def settable(self, name: str) -> Robot:
        return self.robots.get(name) or self.presets.setdefault(name, Robot())

    # --- control ----------------------------------------------------------------------
    def robot_op(self, op: str, name: str) -> None:
        if op.endswith("_send_link"):
            self.settable(name).send_link = op.startswith("startup")
            if op.startswith("shutdown"):
                self._drop(lambda e, _owner: e[2] == name)
        elif op.endswith("_receive_link"):
            self.settable(name).receive_link = op.startswith("startup")
            if op.startswith("shutdown") and name in self.queues:
                self.queues[name] = []
        else:
            kind = op.split("_")[1]
            robot = self.robots[name]
            if op.startswith("enable"):
                robot.comm_type |= BITS[kind]
            else:
                robot.comm_type &= ~BITS[kind]
                self._drop(_of_kind(kind, name))

    def system_link(self, up: bool) -> None:
        self.link = up
        if not up:
            for name in self.queues:
                self.queues[name] = []

    def set_pair_delay(self, a: str, b: str, delay: int | None) -> None:
        if delay is None:
            self.pair_delay.pop(frozenset((a, b)), None)
        else:
            self.pair_delay[frozenset((a, b))] = delay

    def set_pair_prob(self, a: str, b: str, prob: float | None) -> None:
        if prob is None:
            self.pair_prob.pop(frozenset((a, b)), None)
        else:
            self.pair_prob[frozenset((a, b))] = prob

    def membership(self, group: str, name: str, join: bool) -> None:
        groups = self.robots[name].groups
        if join:
            groups.add(group)
        else:
            groups.discard(group)

    def geometry(self, a: str, b: str, d: float | None, xy: tuple[float, float]) -> None:
        if d is None:
            self.distances.pop(frozenset((a, b)), None)
        else:
            self.distances[frozenset((a, b))] = d
        self.positions[a] = xy

    # --- sending and delivery ---------------------------------------------------------
    def advance(self, tick: int) -> None:
        """The clock moved on to ``tick`` (the model accepted it)."""
        self.tick = tick

    def send(self, sender: str, kind: str, to: str, content: object) -> None:
        robot = self.robots[sender]
        seq = robot.seq
        robot.seq += 1
        if self.sender_ok(sender, kind, to):
            self.fan_out(sender, seq, kind, to, content)

    def sender_ok(self, sender: str, kind: str, to: str) -> bool:
        """The sender-side checks: system link, send link, capability, p2p receiver."""
        robot = self.robots[sender]
        if not (self.link and robot.send_link and robot.comm_type & BITS[kind]):
            return False
        return not (kind == "p2p" and (to not in self.robots or to == sender))

    def candidates(self, sender: str, kind: str, to: str) -> list[str]:
        """Who a message is for (the copy checks then decide each)."""
        if kind == "p2p":
            candidates = [to]
        elif kind == "broadcast":
            candidates = [n for n in self.robots if n != sender]
        else:
            candidates = [n for n, r in self.robots.items() if to in r.groups and n != sender]
        return candidates

    def fan_out(self, sender: str, seq: int, kind: str, to: str, content: object) -> None:
        """Every candidate's copy through the copy checks, queued at the current tick."""
        for receiver in self.candidates(sender, kind, to):
            if self._arrives(sender, seq, kind, receiver) and self.has_room(receiver):
                self.enqueue(receiver, sender, seq, kind, to, content)

    def enqueue(
        self, receiver: str, sender: str, seq: int, kind: str, to: str, content: object
    ) -> int:
        """Queue a copy due at the current tick + its delay; return its arrival number."""
        self.arrivals += 1
        received = self.tick + self.delay + self.pair_delay.get(frozenset((sender, receiver)), 0)
        self.queues[receiver].append((received, self.arrivals, sender, seq, kind, to, content))
        return self.arrivals

    def has_room(self, receiver: str) -> bool:
        return len(self.queues[receiver]) < self.queue_limit

    def reach(self, sender: str) -> float | None:
        """The sender's range: the sum of the set ones of system and robot range."""
        ranges = [r for r in (self.range, self.robots[sender].range) if r is not None]
        return sum(ranges) if ranges else None

    def _arrives(self, sender: str, seq: int, kind: str, receiver: str) -> bool:
        """Receive link, capability, range and the loss draw (the queue bound apart)."""
        target = self.robots[receiver]
        if not (target.receive_link and target.comm_type & BITS[kind]):
            return False
        reach = self.reach(sender)
        if reach is not None:
            distance = self._distance(sender, receiver)
            if distance is None or distance > reach:
                return False
        probs = [
            p
            for p in (self.prob, self.pair_prob.get(frozenset((sender, receiver))))
            if p is not None
        ]
        probability = sum(probs) / len(probs) if probs else 100.0
        return not (
            probability < 100
            and loss_draw(seed_key(self.seed), sender, seq, receiver) >= probability
        )

    def _distance(self, a: str, b: str) -> float | None:
        explicit = self.distances.get(frozenset((a, b)))
        if explicit is not None:
            return explicit
        if a in self.positions and b in self.positions:
            return math.dist(self.positions[a], self.positions[b])
        return None

    def take_due(self, name: str) -> list[Entry]:
        if not self.robots[name].connected:
            return []
        queue = sorted(self.queues[name])
        due = [e for e in queue if e[0] <= self.tick]
        self.queues[name] = [e for e in queue if e[0] > self.tick]
        return due

    def _drop(self, predicate: Callable[[Entry, str], bool]) -> None:
        """Drop every pending copy the predicate selects; it sees each queue's owner."""
        for owner, queue in self.queues.items():
            self.queues[owner] = [e for e in queue if not predicate(e, owner)]


def _of_kind(kind: str, name: str) -> Callable[[Entry, str], bool]:
    """Copies of ``kind`` that ``name`` sent or holds."""
    return lambda entry, owner: entry[4] == kind and name in (entry[2], owner)
