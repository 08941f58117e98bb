"""CommSystem: the seed's CommunicationsSystem as a pure, deterministic model.

Calls in, outcomes out: register robots, send messages, advance the clock, take the
copies that are due.  The rules are the thesis's (SRS 3.2, OCL Chapter 6, User Manual
4.2): see ``send`` for the order of the checks and the parameter combination rules.
Radio v2 (``radio/``, ``pipeline.py``) adds channel models, all off by default: with
none on, a copy takes the v1 path (``_offer``) exactly; with any on, ``_offer_radio``
runs the stages in the issue's order.  Control and world operations live in the
``ControlOps``, ``WorldOps``, ``RadioOps`` and ``MediumOps`` parts; the shared medium
(part 2: transmit queues, the tick boundary) in ``medium_path.py``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from commserver.core.control import ControlOps
from commserver.core.draw import loss_draw
from commserver.core.linkstats import LinkStats
from commserver.core.medium import Medium
from commserver.core.medium_ops import MediumOps
from commserver.core.outcomes import OutcomeFeed, Rejected
from commserver.core.pipeline import Pipeline
from commserver.core.records import RobotRecord, pair_key
from commserver.core.types import (
    CAPABILITY_BIT,
    Copy,
    Kind,
    Message,
    Reason,
    SendResult,
)
from commserver.core.validate import (
    check_comm_type,
    check_name,
)
from commserver.core.world import WorldOps
from commserver.exceptions import CapacityError, NameInUseError, UnknownRobotError

# Read once: on Python 3.11 ``Kind.P2P`` goes through the enum metaclass's __getattr__
# (~130 ns, against ~10 ns for a module constant), three times per p2p message here.
_P2P = Kind.P2P
_new = tuple.__new__


class CommSystem(MediumOps, ControlOps, WorldOps):
    """The whole communication model; see the module docstring."""

    def __init__(self, seed: int = 0, **limits: Any) -> None:
        super().__init__(seed, **limits)
        self.radio = Pipeline(self._key)
        self.link_stats = LinkStats()
        self.outcomes = OutcomeFeed()
        self.metadata = False  # fill Copy.meta (robots asked for delivery metadata)
        self.medium = Medium()  # part 2: bandwidth, rx capacity, contention, expiry
        self.profile: Mapping[str, object] | None = None  # the loaded radio profile

    # --- registration and connection -----------------------------------------------
    def register(self, name: str, comm_type: int) -> bool:
        """Register a robot (SRS 3.2.1-3.2.2, OCL UniqueName); True when it resumed.

        A name whose robot is disconnected resumes its record (parameters, queue,
        groups) and takes the new comm_type; a name held by a connected robot is refused.
        """
        check_name(name, "name", self.max_name_length)
        capability = check_comm_type(comm_type)
        record = self._robots.get(name)
        if record is not None and name in self._connected:
            raise NameInUseError(name)
        resumed = record is not None
        if record is None:
            if self.max_robots is not None and len(self._robots) >= self.max_robots:
                raise CapacityError(f"the server holds {self.max_robots} robots already")
            preset = self._presets.pop(name, None)  # parameters set before it connected
            record = self._robots[name] = preset or RobotRecord(name, capability)
            self.geometry.registered(name)
        self._change_capabilities(record, capability)
        self._connected.add(name)
        return resumed

    def disconnect(self, name: str) -> None:
        """Mark a robot's connection gone; its record and queue stay for a resume."""
        self._record(name)
        self._connected.discard(name)

    def is_connected(self, name: str) -> bool:
        """True while a registered robot's connection is live: the one place this is kept."""
        return name in self._connected

    def update_geometry(
        self,
        distances: Iterable[Sequence[object]] = (),
        positions: Mapping[str, object] | None = None,
        obstructions: Iterable[object] | None = None,
    ) -> None:
        """Apply pair distances, positions and obstruction rows; all or nothing."""
        checked = self.check_obstructions(obstructions or ())
        super().update_geometry(distances, positions)
        self._apply_obstructions(checked)

    def reset(self, remove_robots: bool = False) -> list[str]:
        """As ``ControlOps.reset``, and the radio as it started: every model off again
        but for the loaded radio profile, which applies anew; obstruction, link state
        and link counters cleared, the medium off with empty transmit queues.  Attached
        sinks and delivery metadata stay (they belong to the server's faces and its
        robots)."""
        removed = super().reset(remove_robots)
        self.radio = Pipeline(self._key)
        self.link_stats = LinkStats()
        self.medium = Medium()  # transmit queues emptied uncounted, as the queues are
        self._ttl_on = False
        self._refresh_forced()
        if self.profile is not None:
            self.load_radio_profile(self.profile)
        return removed

    def remove_robot(self, name: str) -> None:
        """Forget a robot (see ``ControlOps.remove_robot``), its radio settings too.

        Its link counters stay: they account for copies that were created, so that the
        links' totals keep equalling the global counters.
        """
        robot = self.medium.robots.get(name)
        while robot is not None and robot.queue.entries:
            self._drop_message(name, robot.queue.pop().message, Reason.REMOVED)
        super().remove_robot(name)
        self.radio.forget(name)
        self.medium.forget(name)

    # --- sending (SRS 3.2.3-3.2.16, OCL sendMessage) ---------------------------------
    def send(self, sender: str, kind: Kind, to: str, content: object) -> SendResult:
        """Send one message and fan it out into the receivers' queues.

        Sender side, in order: system link, send link, capability, and for p2p an
        unknown or self receiver.  Then per candidate: receive link, capability,
        range, loss draw, queue bound.  Parameters are fixed at send time:
        range = system + robot range, delay = system + pair delay,
        probability = average of the set ones of system and pair (User Manual 4.2).
        """
        record = self._robots.get(sender)
        if record is None:
            raise UnknownRobotError(sender)
        seq = record.next_seq
        record.next_seq = seq + 1
        # tuple.__new__: the named tuple's own __new__ is a Python call per message.
        message: Message = _new(Message, (sender, kind, to, content, seq, self.tick))
        stats = self.stats
        stats.accepted += 1
        reason = self._sender_check(record, kind, to)
        if reason is None and self.medium.boundary:  # the medium: into the transmit queue
            reason = self._transmit(record, message)
            if reason is None:
                return SendResult()
        if reason is not None:
            stats.rejected[reason] += 1
            if self.outcomes.active:
                self.outcomes.emit(Rejected(self.tick, sender, seq, reason))
            return SendResult(reason)
        stats.fanned_out += 1
        record.sent += 1
        if self.radio.active:
            result = SendResult()
            self._fan_out_radio(record, message, result)
            return result
        if kind is _P2P:
            return self._send_p2p(record, message)
        result = SendResult()
        self._fan_out(record, message, result)
        return result

    def _send_p2p(self, record: RobotRecord, message: Message) -> SendResult:
        """``_fan_out`` of a p2p message, without its loop and lists: one receiver."""
        to = message.to
        self.stats.created += 1
        outcome = self._offer(message, self._robots[to], self.effective_range(record))
        if isinstance(outcome, Reason):
            self.stats.drop(outcome)
            return SendResult(None, [], [], {outcome: 1})
        due = [to] if outcome <= self.tick and to in self._connected else []
        return SendResult(None, [to], due)

    def _sender_check(self, record: RobotRecord, kind: Kind, to: str) -> Reason | None:
        if not self.system.link_enabled:
            return Reason.SYSTEM_LINK_DOWN
        if not record.send_link:
            return Reason.SEND_LINK_DOWN
        if not record.comm_type & CAPABILITY_BIT[kind]:
            return Reason.NO_CAPABILITY
        if kind is _P2P and to not in self._robots:
            return Reason.UNKNOWN_RECEIVER
        if kind is _P2P and to == record.name:
            return Reason.SELF_ADDRESS
        return None

    # --- the v1 fast path: no radio model on -----------------------------------------
    def _fan_out(self, record: RobotRecord, message: Message, result: SendResult) -> None:
        range_limit = self.effective_range(record)
        candidates: Iterable[str]
        if message.kind is _P2P:  # the common case, without a call
            candidates, skipped = (message.to,), None
        else:
            candidates, skipped = self._candidates(message, range_limit)
        if skipped is not None:  # the index already applied the range
            range_limit = None
        if skipped:
            self.stats.created += skipped
            self._count_drop(result, Reason.OUT_OF_RANGE, skipped)
        tick, connected, robots, offer = self.tick, self._connected, self._robots, self._offer
        queued, due_now, examined = result.queued, result.due_now, 0
        for receiver in candidates:
            examined += 1
            outcome = offer(message, robots[receiver], range_limit)
            if not isinstance(outcome, Reason):
                queued.append(receiver)
                if outcome <= tick and receiver in connected:
                    due_now.append(receiver)
            else:
                self._count_drop(result, outcome)
        self.stats.created += examined

    def _offer(
        self, message: Message, receiver: RobotRecord, range_limit: float | None
    ) -> Reason | int:
        """Copy checks at send time: queue the copy and return its received tick, or
        return the reason it is dropped."""
        if not receiver.receive_link:
            return Reason.RECEIVE_LINK_DOWN
        if not receiver.comm_type & CAPABILITY_BIT[message.kind]:
            return Reason.NO_CAPABILITY
        sender, name, system = message.sender, receiver.name, self.system
        if range_limit is not None:
            distance = self.geometry.distance(sender, name)
            if distance is None or distance > range_limit:
                return Reason.OUT_OF_RANGE
        pair = self._pairs.get(pair_key(sender, name)) if self._pairs else None
        if pair is not None or system.delivery_prob is not None:  # else 100: no draw
            probability = self._probability(pair.delivery_prob if pair is not None else None)
            if probability < 100 and loss_draw(self._key, sender, message.seq, name) >= probability:
                return Reason.LOST
        received_tick = message.sent_tick + (system.delay if pair is None else self._delay(pair))
        copy: Copy = _new(Copy, (message, name, received_tick, None, None))
        if not receiver.queue.offer(copy, self.queue_limit):
            return Reason.QUEUE_FULL
        self.stats.pending += 1
        return received_tick

    # --- delivery (OCL getMessage) -------------------------------------------------
    def take_due(self, name: str, limit: int | None = None) -> list[Copy]:
        """Hand out a connected robot's copies with received_tick <= the current tick."""
        record = self._robots.get(name)
        if record is None:
            raise UnknownRobotError(name)
        if name not in self._connected:
            return []
        copies = record.queue.pop_due(self.tick, limit)
        count = len(copies)
        stats = self.stats
        stats.delivered += count
        stats.pending -= count
        record.received += count
        if self.link_stats.enabled or self.outcomes.active:
            self._delivered(copies)
        return copies

    def peek_due(self, name: str, limit: int | None = None) -> list[Copy]:
        """The copies ``take_due`` would hand out, without handing them out."""
        record = self._robots.get(name)
        if record is None:
            raise UnknownRobotError(name)
        return record.queue.peek_due(self.tick, limit) if name in self._connected else []

    def count_due(self, name: str) -> int:
        """How many of a robot's copies are due now, connected or not."""
        return self._record(name).queue.count_due(self.tick)

    def has_due(self, name: str) -> bool:
        """True when a robot has a copy due at the current tick."""
        return self._record(name).queue.has_due(self.tick)

    def drop_due(self, name: str, reason: Reason) -> int:
        """Drop a robot's copies that are due now (e.g. ``slow_consumer``); return how many."""
        record = self._record(name)
        if self.link_stats.enabled or self.outcomes.active:
            removed = record.queue.pop_due(self.tick)
            self._purged(removed, reason)
            return len(removed)
        dropped = len(record.queue.pop_due(self.tick))
        self.stats.drop(reason, dropped, was_pending=True)
        return dropped

    def snapshot_stats(self) -> dict[str, object]:
        """The stats operation: tick, robot counts, messages and copies counters."""
        return {
            "tick": self.tick,
            "robots": len(self._robots),
            "connected": len(self._connected),
            "messages": self.stats.messages_snapshot(),
            "copies": self.stats.copies_snapshot(),
            "geometry": {
                "unregistered_names": self.geometry.unregistered,
                "dropped_unregistered": self.geometry.dropped,
            },
        }

    def records(self) -> Iterable[RobotRecord]:
        """Every robot record (read-only use: invariant checks and reports)."""
        return self._robots.values()
