"""The shared medium at work: transmit queues, air time, contention, expiry.

With bandwidth, receive capacity or contention on (``Medium.boundary``), ``send`` puts
an accepted message in its sender's transmit queue instead of fanning it out: only a
message the sender checks passed comes here (``Traffic.send`` runs them first).  When
the clock moves to ``new``, every transmission leaving at a tick d <= new is resolved,
tick by tick, in the canonical order (tick, sender, sender seq, receiver): the sender
checks run again first (this part is built with the thesis's rules; a message they now
refuse is rejected and never goes on the air), then the copies go through part 1's
stages (``RadioPath``), then contention (half-duplex, collision) and receive capacity
(``Slot``), and are queued due at d + their delay.  Nothing depends on the order frames
arrived in.  With a TTL set, copies older than it are dropped when the clock moves past
it (a copy keeps the TTL it was sent with, even when the TTL is unset later).
"""

from __future__ import annotations

from commserver.core.ledger import Ledger
from commserver.core.medium import Medium, whole
from commserver.core.radio import contention, pathloss, rxcap, sinr
from commserver.core.radio import expiry as expiry_rule
from commserver.core.radio.bandwidth import Entry, size_of
from commserver.core.radio_path import RadioPath
from commserver.core.records import RobotRecord
from commserver.core.rules import ThesisRules
from commserver.core.slot import Slot
from commserver.core.state import ModelState
from commserver.core.types import Message, Reason, SendResult


class MediumPath:
    """Transmit queues, the resolution at the tick boundary, and expiry."""

    __slots__ = ("_ledger", "_radio", "_rules", "_state", "medium")

    def __init__(
        self,
        state: ModelState,
        rules: ThesisRules,
        ledger: Ledger,
        radio: RadioPath,
        medium: Medium,
    ) -> None:
        self._state = state
        self._rules = rules  # the sender checks, run again as a message leaves
        self._ledger = ledger
        self._radio = radio
        self.medium = medium

    # --- sending: into the transmit queue ------------------------------------------
    def transmit(self, record: RobotRecord, message: Message) -> Reason | None:
        """Queue a message the sender checks accepted; ``tx_queue_full`` when the
        queue refuses it."""
        values = self.medium.of(record.name)
        size = size_of(message.content) + whole(values["bandwidth.overhead_bytes"])
        robot = self.medium.robot(record.name)
        queue = robot.queue
        # The bounds hold at any rate: unlimited, a queue still holds a tick's messages.
        bounds = (whole(values["bandwidth.queue_messages"]), whole(values["bandwidth.queue_bytes"]))
        if queue.full(size, *bounds):
            if values["bandwidth.overflow"] == "reject_new":
                robot.dropped[Reason.TX_QUEUE_FULL] += 1
                return Reason.TX_QUEUE_FULL
            while queue.entries and queue.full(size, *bounds):
                self.drop_message(record.name, queue.pop().message, Reason.TX_QUEUE_FULL)
            if queue.full(size, *bounds):  # alone bigger than the byte bound
                robot.dropped[Reason.TX_QUEUE_FULL] += 1
                return Reason.TX_QUEUE_FULL
        queue.push(Entry(message, size))
        self._state.stats.transmitting += 1
        return None

    def drop_message(self, sender: str, message: Message, reason: Reason) -> None:
        """A queued message that never goes on the air (counted as rejected)."""
        stats = self._state.stats
        stats.transmitting -= 1
        stats.rejected[reason] += 1
        self.medium.robot(sender).dropped[reason] += 1
        self._ledger.rejected(sender, message.seq, reason)

    def drop_queue(self, name: str) -> None:
        """A removed robot's queued messages, rejected as ``removed``."""
        robot = self.medium.robots.get(name)
        while robot is not None and robot.queue.entries:
            self.drop_message(name, robot.queue.pop().message, Reason.REMOVED)

    # --- the tick boundary ----------------------------------------------------------
    def resolve(self, new: int) -> None:
        """Every transmission leaving by tick ``new``, tick by tick; the clock is left
        where it was (``Clock.advance`` moves it)."""
        if not self._state.stats.transmitting:
            return
        old = self._state.tick
        self._resolve_until(new)
        self._state.tick = old

    def _resolve_until(self, new: int) -> None:
        state = self._state
        floor = state.tick + 1
        while True:
            heads = [(q.departure(self._rate(n), floor), n) for n, q in self.medium.waiting()]
            if not heads or min(heads)[0] > new:
                return
            tick = min(heads)[0]
            departing = [
                entry for d, name in heads if d == tick for entry in self._departing(name, tick)
            ]
            state.tick = tick
            self._air(tick, departing)
            floor = tick + 1

    def _rate(self, name: str) -> int:
        return whole(self.medium.of(name)["bandwidth.tx_bits_per_tick"])

    def _departing(self, name: str, tick: int) -> list[tuple[str, Entry]]:
        """The messages of one sender that go on the air at ``tick``.

        An expired message, and one the sender checks now refuse (a link or capability
        went off, or its receiver went, while it waited), is dropped here, before
        contention: it uses no air time, collides with nothing and deafens no one.
        """
        queue, rate = self.medium.robot(name).queue, self._rate(name)
        ttl = self.medium.of(name)["expiry.ttl_ticks"]
        record = self._state.robots[name]
        out: list[tuple[str, Entry]] = []
        while queue.entries and queue.departure(rate, tick) == tick:
            finish, entry = queue.finish(rate), queue.pop()
            message = entry.message
            last = expiry_rule.expires(ttl, message.sent_tick)
            reason = Reason.EXPIRED if last is not None and tick > last else None
            reason = reason or self._rules.sender_check(record, message.kind, message.to)
            if reason is not None:
                self._state.tick = tick
                self.drop_message(name, message, reason)
                continue  # no air time used
            queue.busy = finish
            out.append((name, entry))
        return out

    def _air(self, tick: int, departing: list[tuple[str, Entry]]) -> None:
        """Resolve one tick's transmissions together, in (sender, seq) order."""
        sizes = {(e.message.sender, e.message.seq): e.size for _, e in departing}
        slot = Slot(tick, sizes, self.medium)
        self._contend(slot, sorted({name for name, _ in departing}))
        slot.budgets = rxcap.Budgets(
            {
                name: whole(v)
                for name in self._state.robots
                if (v := self.medium.of(name)["rx_capacity.rx_bits_per_tick"])
            }
        )
        for name, entry in departing:
            self._go(name, entry.message, slot)

    def _go(self, name: str, message: Message, slot: Slot) -> None:
        """One transmission on the air (``_departing`` ran the sender checks)."""
        record = self._state.robots[name]
        stats = self._state.stats
        stats.transmitting -= 1
        stats.fanned_out += 1
        record.sent += 1
        self.medium.robot(name).transmitted += 1
        self._radio.fan_out(record, message, SendResult(), slot)

    # --- contention -------------------------------------------------------------------
    def _contend(self, slot: Slot, senders: list[str]) -> None:
        """Fill in the slot's deaf receivers and, per receiver, the colliding senders."""
        model = self.medium.params.system.get("contention.model", "none")
        transmitting = set(senders)
        for receiver in self._state.robots:
            values = self.medium.of(receiver)
            if values["contention.half_duplex"] and receiver in transmitting:
                slot.deaf.add(receiver)
                continue
            if model == "none":
                continue
            heard = [s for s in senders if s != receiver and self._hears(s, receiver)]
            if model == "sinr":
                found = sinr.interference(heard, self._powers(slot), receiver)
                if found is not None:  # else no powers: aloha below
                    slot.interference[receiver] = found
                    continue
            margin = values["contention.capture_margin_db"]
            capture = None if margin == "none" else float(margin)  # type: ignore[arg-type]
            losers, _ = contention.losers(heard, self._powers(slot), receiver, capture)
            if losers:
                slot.colliding[receiver] = losers

    def _powers(self, slot: Slot) -> contention.Power:
        """(sender, receiver) -> rx power of the sender's first transmission in the slot."""
        return lambda s, r: self._power(s, slot.first[s], r, slot.tick)

    def _hears(self, sender: str, receiver: str) -> bool:
        """Within the sender's interference range of the receiver (never below its range)."""
        obstruction = self._radio.pipeline.obstructions.get(sender, receiver)
        if obstruction is not None and obstruction.blocked:
            return False
        reach = self._rules.effective_range(self._state.robots[sender])
        if reach is None:
            return True
        set_range = float(self.medium.of(sender)["contention.interference_range"])  # type: ignore[arg-type]
        reach = max(set_range or 2.0 * reach, reach)
        distance = self._state.geometry.distance(sender, receiver)
        return distance is not None and distance <= reach

    def _power(self, sender: str, seq: int, receiver: str, tick: int) -> float | None:
        """The received power of sender's transmission at receiver (None without path
        loss or a distance): the same keyed draws the copy itself would get."""
        radio = self._radio.pipeline
        link = radio.link(sender, receiver)
        distance = self._state.geometry.distance(sender, receiver)
        if not link.path_loss or distance is None:
            return None
        ctx = radio.context(link, sender, seq, receiver, tick)
        ctx.distance = distance
        obstruction = radio.obstructions.get(sender, receiver)
        ctx.extra_loss_db = obstruction.extra_loss_db if obstruction else 0.0
        pathloss.receive_power(ctx)
        return ctx.rx_power_dbm

    # --- expiry at the receivers ----------------------------------------------------
    def expire_copies(self) -> None:
        """Drop the copies past their TTL (only once some TTL was ever set)."""
        if not self.medium.carrying:
            return
        tick = self._state.tick
        for record in self._state.robots.values():
            removed = record.queue.take_if(lambda c: c.expires is not None and c.expires < tick)
            if removed:
                self.medium.robot(record.name).lost[Reason.EXPIRED] += len(removed)
                self._ledger.purged(removed, Reason.EXPIRED)
