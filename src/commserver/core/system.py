"""CommSystem: the seed's CommunicationsSystem as a pure, deterministic model.

Calls in, outcomes out: register robots, send messages, advance the clock, take the
copies that are due.  The rules are the thesis's (SRS 3.2, OCL Chapter 6, User Manual
4.2): see ``send`` for the order of the checks and the parameter combination rules.
"""

from __future__ import annotations

from collections.abc import Iterable

from commserver.core.control import ControlOps
from commserver.core.draw import loss_draw
from commserver.core.records import PairParams, RobotRecord, pair_key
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
from commserver.exceptions import CapacityError, NameInUseError

# Below this many robots a range-limited broadcast scans everyone: the index costs more.
INDEX_THRESHOLD = 64


class CommSystem(ControlOps, WorldOps):
    """The whole communication model; see the module docstring."""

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

    # --- sending (SRS 3.2.3-3.2.16, OCL sendMessage) ---------------------------------
    def send(self, sender: str, kind: Kind, to: str, content: object) -> SendResult:
        """Send one message and fan it out into the receivers' queues.

        Sender side, in order: system link, send link, capability, and for p2p an
        unknown or self receiver.  Then per candidate: receive link, capability,
        range, loss draw, queue bound.  Parameters are fixed at send time:
        range = system + robot range, delay = system + pair delay,
        probability = average of the set ones of system and pair (User Manual 4.2).
        """
        record = self._record(sender)
        message = Message(sender, kind, to, content, record.next_seq, self.tick)
        record.next_seq += 1
        self.stats.accepted += 1
        result = SendResult(message.seq)
        reason = self._sender_check(record, kind, to)
        if reason is not None:
            self.stats.rejected[reason] += 1
            result.rejected = reason
            return result
        self.stats.fanned_out += 1
        record.sent += 1
        self._fan_out(record, message, result)
        return result

    def _sender_check(self, record: RobotRecord, kind: Kind, to: str) -> Reason | None:
        if not self.system.link_enabled:
            return Reason.SYSTEM_LINK_DOWN
        if not record.send_link:
            return Reason.SEND_LINK_DOWN
        if not record.comm_type & CAPABILITY_BIT[kind]:
            return Reason.NO_CAPABILITY
        if kind is Kind.P2P and to not in self._robots:
            return Reason.UNKNOWN_RECEIVER
        if kind is Kind.P2P and to == record.name:
            return Reason.SELF_ADDRESS
        return None

    def effective_range(self, sender: RobotRecord) -> float | None:
        """Sum of the set ones of system range and the sender's range; None if neither."""
        system_range, robot_range = self.system.range, sender.range
        if system_range is None:
            return robot_range
        return system_range if robot_range is None else system_range + robot_range

    def effective_delay(self, sender: str, receiver: str) -> int:
        """System delay plus the pair's delay (unset = 0)."""
        return self._delay(self._pairs.get(pair_key(sender, receiver)))

    def _delay(self, pair: PairParams | None) -> int:
        return self.system.delay + (pair.delay or 0 if pair is not None else 0)

    def effective_probability(self, sender: str, receiver: str) -> float:
        """Average of the set ones of system and pair probability; 100 when neither."""
        pair = self._pairs.get(pair_key(sender, receiver))
        return self._probability(pair.delivery_prob if pair is not None else None)

    def _probability(self, pair_prob: float | None) -> float:
        system_prob = self.system.delivery_prob
        if system_prob is None:
            return 100.0 if pair_prob is None else pair_prob
        return system_prob if pair_prob is None else (system_prob + pair_prob) / 2

    def _fan_out(self, record: RobotRecord, message: Message, result: SendResult) -> None:
        range_limit = self.effective_range(record)
        candidates: Iterable[str]
        if message.kind is Kind.P2P:  # the common case, without a call
            candidates, skipped = (message.to,), None
        else:
            candidates, skipped = self._candidates(record, message, range_limit)
        if skipped is not None:  # the index already applied the range
            range_limit = None
        if skipped:
            self.stats.created += skipped
            self._count_drop(result, Reason.OUT_OF_RANGE, skipped)
        tick, connected = self.tick, self._connected
        for receiver in candidates:
            self.stats.created += 1
            outcome = self._offer(message, self._robots[receiver], range_limit)
            if not isinstance(outcome, Reason):
                result.queued.append(receiver)
                if outcome <= tick and receiver in connected:
                    result.due_now.append(receiver)
            else:
                self._count_drop(result, outcome)

    def _candidates(
        self, record: RobotRecord, message: Message, range_limit: float | None
    ) -> tuple[Iterable[str], int | None]:
        """Broadcast and multicast receivers to examine; with the index, also how many
        others are out of range.

        The count is None for a full scan.  With the index, the able receivers it
        returns are all in range; everyone unable to receive is examined too, so their
        reason is the same as a full scan's (receive link and capability come first).
        """
        if message.kind is Kind.MULTICAST:
            return [n for n in sorted(self._groups.get(message.to, ())) if n != record.name], None
        others = len(self._robots) - 1
        if range_limit is None or others < INDEX_THRESHOLD:
            return [n for n in self._robots if n != record.name], None
        robots = self._robots
        in_range = {n for n in self.geometry.within(record.name, range_limit) if n in robots}
        examined = (in_range | self._unable[Kind.BROADCAST]) - {record.name}
        return examined, others - len(examined)

    def _offer(
        self, message: Message, receiver: RobotRecord, range_limit: float | None
    ) -> Reason | int:
        """Copy checks at send time: queue the copy and return its received tick, or
        return the reason it is dropped."""
        if not receiver.receive_link:
            return Reason.RECEIVE_LINK_DOWN
        if not receiver.comm_type & CAPABILITY_BIT[message.kind]:
            return Reason.NO_CAPABILITY
        if range_limit is not None:
            distance = self.geometry.distance(message.sender, receiver.name)
            if distance is None or distance > range_limit:
                return Reason.OUT_OF_RANGE
        pair = self._pairs.get(pair_key(message.sender, receiver.name)) if self._pairs else None
        if pair is not None or self.system.delivery_prob is not None:  # else 100: no draw
            probability = self._probability(pair.delivery_prob if pair is not None else None)
            if (
                probability < 100
                and loss_draw(self._key, message.sender, message.seq, receiver.name) >= probability
            ):
                return Reason.LOST
        if len(receiver.queue) >= self.queue_limit:
            return Reason.QUEUE_FULL
        received_tick = message.sent_tick + (
            self.system.delay if pair is None else self._delay(pair)
        )
        self._arrival += 1
        receiver.queue.push(Copy(message, receiver.name, received_tick), self._arrival)
        self.stats.pending += 1
        return received_tick

    def _count_drop(self, result: SendResult, reason: Reason, count: int = 1) -> None:
        if count:
            self.stats.drop(reason, count)
            result.dropped[reason] = result.dropped.get(reason, 0) + count

    # --- delivery (OCL getMessage) -------------------------------------------------
    def take_due(self, name: str, limit: int | None = None) -> list[Copy]:
        """Hand out a connected robot's copies with received_tick <= the current tick."""
        record = self._record(name)
        if name not in self._connected:
            return []
        copies = record.queue.pop_due(self.tick, limit)
        self.stats.delivered += len(copies)
        self.stats.pending -= len(copies)
        record.received += len(copies)
        return copies

    def peek_due(self, name: str, limit: int | None = None) -> list[Copy]:
        """The copies ``take_due`` would hand out, without handing them out."""
        record = self._record(name)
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
        }

    def records(self) -> Iterable[RobotRecord]:
        """Every robot record (read-only use: invariant checks and reports)."""
        return self._robots.values()
