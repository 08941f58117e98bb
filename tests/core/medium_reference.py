"""An obviously-correct, slow reference of the shared medium, for the stateful test.

Written from the medium's rules as protocol/control.md ("Medium ops") and
protocol/robot.md ("Delivery while the medium is on") state them, on top of the
thesis's reference (``reference.py``): plain dicts and lists, every tick between two
clock values walked one by one, every receiver scanned for every transmission.

- bandwidth: a FIFO transmit queue per sender; message i of L + O bytes finishes at
  f_i = max(t_i, f_prev) + 8(L + O)/R (R = 0: f_i = max(t_i, f_prev)) and leaves at the
  first tick d >= max(ceil(f_i), t_i + 1); f_prev is the finish of the last message
  that went on the air.  A full queue rejects the new message (``reject_new``) or drops
  its oldest ones until it fits (``drop_oldest``; a message bigger than the byte bound
  alone is rejected).
- when a message leaves at d it is first checked: past its TTL (d > t + ttl), or
  refused by the sender checks now, it is dropped and never goes on the air.
- contention at d: a half-duplex robot that transmits at d hears nothing at d; with the
  collision model, a receiver that hears two or more senders at d (within each
  sender's interference range: its set value, 0 = twice its range, never below its
  range; unlimited range is heard everywhere) loses every copy of that tick.  Without
  path loss there is no power to capture with.
- receive capacity at d: the copies that passed everything above take 8(L + O) bits
  each from the receiver's budget for d, in (sender, seq) order; one that does not fit
  is lost.
- the copy is then queued due at d + delay (if the receiver's queue has room), with
  expiry sent + ttl (the sender's TTL then); a copy past it goes when the clock moves,
  even if the TTL was unset since.

Parameters are held per scope (system, robot) as the ops set them; a robot's value
wins over the system's for the parameters a robot may have.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction

import msgpack

from tests.core.reference import Reference

DEFAULTS: dict[str, object] = {
    "bandwidth.tx_bits_per_tick": 0,
    "bandwidth.overhead_bytes": 0,
    "bandwidth.queue_messages": 1000,
    "bandwidth.queue_bytes": 0,
    "bandwidth.overflow": "reject_new",
    "rx_capacity.rx_bits_per_tick": 0,
    "contention.model": "none",
    "contention.interference_range": 0.0,
    "contention.capture_margin_db": "none",
    "contention.half_duplex": False,
    "expiry.ttl_ticks": "none",
}
SYSTEM_ONLY = {"contention.model"}


def size_on_air(content: object) -> int:
    """L: the content's msgpack size (a content msgpack cannot hold: its repr)."""
    try:
        return len(msgpack.packb(content, use_bin_type=True))
    except (OverflowError, TypeError, ValueError):
        return len(repr(content).encode())


@dataclass
class Waiting:
    """A message in its sender's transmit queue."""

    seq: int
    kind: str
    to: str
    content: object
    sent: int
    size: int


@dataclass
class MediumReference(Reference):
    system_medium: dict[str, object] = field(default_factory=dict)
    robot_medium: dict[str, dict[str, object]] = field(default_factory=dict)
    transmit: dict[str, list[Waiting]] = field(default_factory=dict)
    busy: dict[str, Fraction] = field(default_factory=dict)  # f of the last one on air
    expiry: dict[int, int] = field(default_factory=dict)  # arrival number -> last tick

    # --- parameters ---------------------------------------------------------------
    def set_medium(self, model: str, params: dict[str, object], robot: str | None) -> None:
        """Apply an accepted set_[robot_]<model>: None unsets a value at that scope."""
        scope = self.system_medium if robot is None else self.robot_medium.setdefault(robot, {})
        for key, value in params.items():
            if value is None:
                scope.pop(f"{model}.{key}", None)
            else:
                scope[f"{model}.{key}"] = value

    def value(self, name: str, key: str) -> object:
        """A robot's effective value: robot scope > system > default."""
        own = {} if key in SYSTEM_ONLY else self.robot_medium.get(name, {})
        return own.get(key, self.system_medium.get(key, DEFAULTS[key]))

    def at_boundary(self) -> bool:
        """Bandwidth, receive capacity or contention on at some scope."""
        scopes = [self.system_medium, *self.robot_medium.values()]
        return any(
            s.get("bandwidth.tx_bits_per_tick")
            or s.get("rx_capacity.rx_bits_per_tick")
            or s.get("contention.half_duplex")
            or s.get("contention.model") == "collision"
            for s in scopes
        )

    def number(self, name: str, key: str) -> float:
        """A numeric parameter's effective value."""
        found = self.value(name, key)
        assert isinstance(found, int | float)
        return found

    def last_tick(self, sender: str, sent: int) -> int | None:
        return (
            None
            if self.value(sender, "expiry.ttl_ticks") == "none"
            else (sent + int(self.number(sender, "expiry.ttl_ticks")))
        )

    # --- robots -------------------------------------------------------------------
    def remove(self, name: str) -> None:
        super().remove(name)
        self.robot_medium.pop(name, None)
        self.transmit.pop(name, None)
        self.busy.pop(name, None)

    # --- sending: into the transmit queue -----------------------------------------
    def send(self, sender: str, kind: str, to: str, content: object) -> None:
        robot = self.robots[sender]
        seq = robot.seq
        robot.seq += 1
        if not self.sender_ok(sender, kind, to):
            return
        if not self.at_boundary():
            self.fan_out(sender, seq, kind, to, content)
            return
        size = size_on_air(content) + int(self.number(sender, "bandwidth.overhead_bytes"))
        queue = self.transmit.setdefault(sender, [])
        if self._full(sender, queue, size):
            if self.value(sender, "bandwidth.overflow") == "reject_new":
                return
            while queue and self._full(sender, queue, size):
                queue.pop(0)  # the oldest goes, no air time used
            if self._full(sender, queue, size):
                return
        queue.append(Waiting(seq, kind, to, content, self.tick, size))

    def _full(self, sender: str, queue: list[Waiting], size: int) -> bool:
        most = int(self.number(sender, "bandwidth.queue_messages"))
        most_bytes = int(self.number(sender, "bandwidth.queue_bytes"))
        held = sum(w.size for w in queue)
        return bool((most and len(queue) + 1 > most) or (most_bytes and held + size > most_bytes))

    # --- the clock: every tick walked, then expiry ---------------------------------
    def advance(self, tick: int) -> None:
        for d in range(self.tick + 1, tick + 1):
            if any(self.transmit.values()):
                self._resolve(d)
        self.tick = tick
        for name, queue in self.queues.items():  # each copy keeps the TTL it was sent with
            self.queues[name] = [e for e in queue if self.expiry.get(e[1], tick) >= tick]

    def _finish(self, sender: str, waiting: Waiting) -> Fraction:
        rate = int(self.number(sender, "bandwidth.tx_bits_per_tick"))
        start = max(Fraction(waiting.sent), self.busy.get(sender, Fraction(0)))
        return start + Fraction(8 * waiting.size, rate) if rate else start

    def _leaving(self, sender: str, d: int) -> list[Waiting]:
        """The messages of one sender that go on the air at tick d."""
        queue, out = self.transmit.get(sender, []), []
        while queue:
            head = queue[0]
            finish = self._finish(sender, head)
            if max(math.ceil(finish), head.sent + 1) > d:
                break
            queue.pop(0)
            last = self.last_tick(sender, head.sent)
            if (last is not None and d > last) or not self.sender_ok(sender, head.kind, head.to):
                continue  # dropped before the air: no air time
            self.busy[sender] = finish
            out.append(head)
        return out

    def _resolve(self, d: int) -> None:
        on_air = [(s, w) for s in sorted(self.transmit) for w in self._leaving(s, d)]
        transmitting = {s for s, _ in on_air}
        budget = {
            name: int(self.number(name, "rx_capacity.rx_bits_per_tick")) for name in self.robots
        }
        self.tick, was = d, self.tick
        for sender, waiting in on_air:
            for receiver in self.candidates(sender, waiting.kind, waiting.to):
                if not self._arrives(sender, waiting.seq, waiting.kind, receiver):
                    continue
                if self._lost_on_air(sender, receiver, transmitting):
                    continue
                if budget[receiver]:
                    if 8 * waiting.size > budget[receiver]:
                        continue
                    budget[receiver] -= 8 * waiting.size
                if not self.has_room(receiver):
                    continue
                arrival = self.enqueue(
                    receiver, sender, waiting.seq, waiting.kind, waiting.to, waiting.content
                )
                last = self.last_tick(sender, waiting.sent)
                if last is not None:
                    self.expiry[arrival] = last
        self.tick = was

    def _lost_on_air(self, sender: str, receiver: str, transmitting: set[str]) -> bool:
        """Half-duplex (the receiver transmits at d) or a collision at the receiver."""
        if self.value(receiver, "contention.half_duplex") and receiver in transmitting:
            return True
        if self.system_medium.get("contention.model") != "collision":
            return False
        heard = [s for s in transmitting if s != receiver and self._hears(s, receiver)]
        return len(heard) >= 2 and sender in heard

    def _hears(self, sender: str, receiver: str) -> bool:
        reach = self.reach(sender)
        if reach is None:
            return True
        interference = self.number(sender, "contention.interference_range")
        reach = max(interference or 2.0 * reach, reach)
        distance = self._distance(sender, receiver)
        return distance is not None and distance <= reach

    def fan_out(self, sender: str, seq: int, kind: str, to: str, content: object) -> None:
        """Off the boundary: at once, as the thesis's, each copy with its expiry."""
        for receiver in self.candidates(sender, kind, to):
            if self._arrives(sender, seq, kind, receiver) and self.has_room(receiver):
                arrival = self.enqueue(receiver, sender, seq, kind, to, content)
                last = self.last_tick(sender, self.tick)
                if last is not None:
                    self.expiry[arrival] = last
