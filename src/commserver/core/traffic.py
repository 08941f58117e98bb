"""Messages in, copies out: ``send`` and handing out the copies that are due.

``send`` runs the thesis's sender checks on every message first (``rules.py``); only an
accepted message goes on, to exactly one of: the medium's transmit queue (bandwidth,
receive capacity or contention on: ``medium_path.py``), the radio path (any radio model,
obstruction, link statistics, sink or metadata on: ``radio_path.py``), or the thesis's
own fast path here, untouched since v1.  Parameters are fixed at send time: range =
system + robot range, delay = system + pair delay, probability = average of the set
ones of system and pair (User Manual 4.2).
"""

from __future__ import annotations

from collections.abc import Iterable

from commserver.core.draws import loss_draw
from commserver.core.fanout import multicast_receivers
from commserver.core.ledger import Ledger
from commserver.core.medium import Medium
from commserver.core.medium_path import MediumPath
from commserver.core.radio_path import RadioPath
from commserver.core.records import RobotRecord, pair_key
from commserver.core.rules import ThesisRules
from commserver.core.state import ModelState
from commserver.core.types import CAPABILITY_BIT, Copy, Kind, Message, Reason, SendResult
from commserver.exceptions import UnknownRobotError

# Read once: on Python 3.11 ``Kind.P2P`` goes through the enum metaclass's __getattr__
# (~130 ns, against ~10 ns for a module constant), three times per p2p message here.
_P2P, _MULTICAST = Kind.P2P, Kind.MULTICAST
_LINK_DOWN, _NO_CAPABILITY = Reason.RECEIVE_LINK_DOWN, Reason.NO_CAPABILITY
_QUEUE_FULL = Reason.QUEUE_FULL
_P2P_BIT = CAPABILITY_BIT[Kind.P2P]
_new = tuple.__new__


class Traffic:
    """Sending (SRS 3.2.3-3.2.16, OCL sendMessage) and delivery (OCL getMessage)."""

    __slots__ = (
        "_connected",
        "_ledger",
        "_medium",
        "_medium_path",
        "_outcomes",
        "_pairs",
        "_radio",
        "_robots",
        "_rules",
        "_state",
        "_system",
    )

    def __init__(
        self,
        state: ModelState,
        rules: ThesisRules,
        ledger: Ledger,
        radio: RadioPath,
        medium: MediumPath,
    ) -> None:
        self._state = state
        self._rules = rules
        self._ledger = ledger
        self._radio = radio
        self._medium_path = medium
        self._medium: Medium = medium.medium
        # Never replaced (changed in place): held here for the per-message path.
        self._robots = state.robots
        self._connected = state.connected
        self._system = state.system
        self._pairs = state.pairs
        self._outcomes = ledger.outcomes

    # --- sending ----------------------------------------------------------------------
    def send(self, sender: str, kind: Kind, to: str, content: object) -> SendResult:
        """Send one message and fan it out into the receivers' queues.

        Sender side, in order: system link, send link, capability, and for p2p an
        unknown or self receiver.  Then per candidate: receive link, capability,
        range, loss draw, queue bound.
        """
        record = self._robots.get(sender)
        if record is None:
            raise UnknownRobotError(sender)
        state = self._state
        seq = record.next_seq
        record.next_seq = seq + 1
        # tuple.__new__: the named tuple's own __new__ is a Python call per message.
        message: Message = _new(Message, (sender, kind, to, content, seq, state.tick))
        stats = state.stats
        stats.accepted += 1
        reason = self._rules.sender_check(record, kind, to)
        if reason is None and self._medium.boundary:  # checked: into the transmit queue
            reason = self._medium_path.transmit(record, message)
            if reason is None:
                return SendResult()
        if reason is not None:
            stats.rejected[reason] += 1
            if self._outcomes.active:
                self._ledger.rejected(sender, seq, reason)
            return SendResult(reason)
        stats.fanned_out += 1
        record.sent += 1
        radio = self._radio
        if radio.pipeline.active:
            result = SendResult()
            radio.fan_out(record, message, result)
            return result
        if kind is _P2P:
            return self._send_p2p(record, message)
        result = SendResult()
        self._fan_out(record, message, result)
        return result

    def _send_p2p(self, record: RobotRecord, message: Message) -> SendResult:
        """``_fan_out`` of a p2p message, without its loop and lists: one receiver; with
        no range, pair or probability set, ``_offer``'s checks inline (same order)."""
        to = message[2]  # Message.to by index: a field name is a descriptor call
        state, system = self._state, self._system
        stats = state.stats
        stats.created += 1
        receiver = self._robots[to]
        if (
            self._pairs
            or system.delivery_prob is not None
            or system.range is not None
            or record.range is not None
        ):
            outcome = self._offer(message, receiver, self._rules.effective_range(record))
        elif not receiver.receive_link:
            outcome = _LINK_DOWN
        elif not receiver.comm_type & _P2P_BIT:
            outcome = _NO_CAPABILITY
        elif len(ticks := (queue := receiver.queue).ticks) >= state.queue_limit:
            outcome = _QUEUE_FULL
        else:  # _offer's plain case, inline (as in _fan_out_plain)
            outcome = message[5] + system.delay
            copy: Copy = _new(Copy, (message, to, outcome, None, None))
            if ticks and ticks[-1] > outcome:
                queue.push(copy)
            else:
                ticks.append(outcome)
                queue.copies.append(copy)
            stats.pending += 1
        if isinstance(outcome, Reason):
            stats.drop(outcome)
            return SendResult(None, [], [], {outcome: 1})
        due = [to] if outcome <= state.tick and to in self._connected else []
        return SendResult(None, [to], due)

    # --- the v1 fast path: no radio model on -----------------------------------------
    def _fan_out(self, record: RobotRecord, message: Message, result: SendResult) -> None:
        range_limit = self._rules.effective_range(record)
        if (
            range_limit is None
            and message.kind is not _P2P
            and not self._pairs
            and self._system.delivery_prob is None
        ):
            self._fan_out_plain(message, result)
        else:
            self._fan_out_each(message, result, range_limit)

    def _fan_out_each(
        self, message: Message, result: SendResult, range_limit: float | None
    ) -> None:
        """Every candidate through ``_offer``, one by one (any range, pair or probability)."""
        candidates: Iterable[str]
        if message.kind is _P2P:  # the common case, without a call
            candidates, skipped = (message.to,), None
        else:
            candidates, skipped = self._rules.candidates(message, range_limit)
        if skipped is not None:  # the index already applied the range
            range_limit = None
        state, count_drop = self._state, self._ledger.count_drop
        if skipped:
            state.stats.created += skipped
            count_drop(result, Reason.OUT_OF_RANGE, skipped)
        tick, connected, robots, offer = state.tick, self._connected, self._robots, self._offer
        queued, due_now, examined = result.queued, result.due_now, 0
        for receiver in candidates:
            examined += 1
            outcome = offer(message, robots[receiver], range_limit)
            if not isinstance(outcome, Reason):
                queued.append(receiver)
                if outcome <= tick and receiver in connected:
                    due_now.append(receiver)
            else:
                count_drop(result, outcome)
        state.stats.created += examined

    def _fan_out_plain(self, message: Message, result: SendResult) -> None:
        """``_fan_out`` of a plain broadcast or multicast (no range, no pair parameters,
        no delivery probability: the common case) in one loop: every copy of the message
        is received at the same tick, and no check needs more than the receiver's record.

        Same receivers in the same order, same checks in ``_offer``'s order, same counts
        (drops counted per reason in the order they first occur, as one by one would).
        """
        state, sender = self._state, message.sender
        received_tick = message.sent_tick + self._system.delay
        bit, limit = CAPABILITY_BIT[message.kind], state.queue_limit
        robots = self._robots
        receivers: Iterable[tuple[str, RobotRecord]]
        if message.kind is _MULTICAST:
            names = multicast_receivers(state.groups, message)
            receivers, examined = [(n, robots[n]) for n in names], len(names)
        else:  # every other robot, in registration order (the sender is one of them)
            receivers, examined = robots.items(), len(robots) - 1
        queued = result.queued
        append = queued.append
        drops: dict[Reason, int] = {}
        for name, receiver in receivers:
            if name == sender:
                continue
            if not receiver.receive_link:
                reason = _LINK_DOWN
            elif not receiver.comm_type & bit:
                reason = _NO_CAPABILITY
            elif len(ticks := (queue := receiver.queue).ticks) >= limit:
                reason = _QUEUE_FULL
            else:
                copy: Copy = _new(Copy, (message, name, received_tick, None, None))
                if ticks and ticks[-1] > received_tick:
                    queue.push(copy)  # behind a later copy (a delay lowered): bisected
                else:  # DeliveryQueue.push's common case, inline: at the end
                    ticks.append(received_tick)
                    queue.copies.append(copy)
                append(name)
                continue
            drops[reason] = drops.get(reason, 0) + 1
        stats = state.stats
        stats.created += examined
        stats.pending += len(queued)
        if drops:
            count_drop = self._ledger.count_drop
            for reason, count in drops.items():
                count_drop(result, reason, count)
        if received_tick <= state.tick:
            connected = self._connected
            if len(connected) == len(robots):  # everyone registered is connected
                result.due_now[:] = queued
            else:
                result.due_now[:] = [n for n in queued if n in connected]

    def _offer(
        self, message: Message, receiver: RobotRecord, range_limit: float | None
    ) -> Reason | int:
        """Copy checks at send time: queue the copy and return its received tick, or
        return the reason it is dropped."""
        if not receiver.receive_link:
            return Reason.RECEIVE_LINK_DOWN
        if not receiver.comm_type & CAPABILITY_BIT[message.kind]:
            return Reason.NO_CAPABILITY
        state = self._state
        sender, name, system = message.sender, receiver.name, self._system
        if range_limit is not None:
            distance = state.geometry.distance(sender, name)
            if distance is None or distance > range_limit:
                return Reason.OUT_OF_RANGE
        pairs = self._pairs
        pair = pairs.get(pair_key(sender, name)) if pairs else None
        if pair is not None or system.delivery_prob is not None:  # else 100: no draw
            rules = self._rules
            probability = rules.probability(pair.delivery_prob if pair is not None else None)
            if probability < 100 and loss_draw(state.key, sender, message.seq, name) >= probability:
                return Reason.LOST
        received_tick = message.sent_tick + (
            system.delay if pair is None else self._rules.delay(pair)
        )
        copy: Copy = _new(Copy, (message, name, received_tick, None, None))
        if not receiver.queue.offer(copy, state.queue_limit):
            return Reason.QUEUE_FULL
        state.stats.pending += 1
        return received_tick

    # --- delivery (OCL getMessage) -------------------------------------------------
    def take_due(self, name: str, limit: int | None = None) -> list[Copy]:
        """Hand out a connected robot's copies with received_tick <= the current tick."""
        record = self._robots.get(name)
        if record is None:
            raise UnknownRobotError(name)
        if name not in self._connected:
            return []
        state = self._state
        copies = record.queue.pop_due(state.tick, limit)
        count = len(copies)
        stats = state.stats
        stats.delivered += count
        stats.pending -= count
        record.received += count
        ledger = self._ledger
        if ledger.link_stats.enabled or self._outcomes.active:
            ledger.delivered(copies)
        return copies

    def peek_due(self, name: str, limit: int | None = None) -> list[Copy]:
        """The copies ``take_due`` would hand out, without handing them out."""
        record = self._robots.get(name)
        if record is None:
            raise UnknownRobotError(name)
        if name not in self._connected:
            return []
        return record.queue.peek_due(self._state.tick, limit)

    def count_due(self, name: str) -> int:
        """How many of a robot's copies are due now, connected or not."""
        return self._state.record(name).queue.count_due(self._state.tick)

    def has_due(self, name: str) -> bool:
        """True when a robot has a copy due at the current tick."""
        return self._state.record(name).queue.has_due(self._state.tick)

    def drop_due(self, name: str, reason: Reason) -> int:
        """Drop a robot's copies that are due now (e.g. ``slow_consumer``); return how many."""
        state, ledger = self._state, self._ledger
        record = state.record(name)
        if ledger.link_stats.enabled or self._outcomes.active:
            removed = record.queue.pop_due(state.tick)
            ledger.purged(removed, reason)
            return len(removed)
        dropped = len(record.queue.pop_due(state.tick))
        state.stats.drop(reason, dropped, was_pending=True)
        return dropped
