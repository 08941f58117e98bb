"""The shared medium at work: transmit queues, the tick boundary, and its ops.

With bandwidth, receive capacity or contention on (``Medium.boundary``), ``send`` puts
an accepted message in its sender's transmit queue instead of fanning it out.  When the
clock moves to ``new``, every transmission leaving at a tick d <= new is resolved, tick
by tick, in the canonical order (tick, sender, sender seq, receiver): the sender checks
run again first (a message they refuse is rejected and never goes on the air), then the
copies go through part 1's stages, then contention (half-duplex, collision) and receive
capacity, and are queued due at d + their delay.  Nothing depends on the order frames arrived in.
With a TTL set, copies older than it are dropped when the clock moves past it (a copy
keeps the TTL it was sent with, even when the TTL is unset later).
"""

from __future__ import annotations

from commserver.core.medium import Medium, whole
from commserver.core.outcomes import Rejected
from commserver.core.radio import contention, expiry, pathloss, rxcap, sinr
from commserver.core.radio.bandwidth import Entry, size_of
from commserver.core.radio_path import RadioPath
from commserver.core.records import RobotRecord
from commserver.core.types import Kind, Message, Reason, SendResult
from commserver.core.validate import check_tick
from commserver.core.world import WorldOps
from commserver.exceptions import TickNotIncreasingError


class Slot:
    """One tick's transmissions on the air: who transmits, who collides, rx budgets."""

    __slots__ = ("budgets", "colliding", "deaf", "first", "interference", "sizes", "tick")

    def __init__(self, tick: int, sizes: dict[tuple[str, int], int]) -> None:
        self.tick = tick
        self.sizes = sizes  # (sender, seq) -> L + O bytes of each transmission
        self.first: dict[str, int] = {}  # sender -> its first seq in this tick
        for sender, seq in sizes:
            self.first.setdefault(sender, seq)  # sizes are in (sender, seq) order
        self.deaf: set[str] = set()  # half-duplex receivers that transmit in this tick
        self.colliding: dict[str, set[str]] = {}  # receiver -> senders that collide there
        # sinr: receiver -> sender -> the others' summed power there (mW)
        self.interference: dict[str, dict[str, float]] = {}
        self.budgets = rxcap.Budgets({})

    def reason(self, sender: str, receiver: str) -> Reason | None:
        """half_duplex or collision for the copy sender -> receiver, else None."""
        if receiver in self.deaf:
            return Reason.HALF_DUPLEX
        if sender in self.colliding.get(receiver, ()):
            return Reason.COLLISION
        return None

    def overload(self, receiver: str, sender: str, seq: int) -> Reason | None:
        """Receive capacity: ``rx_overload`` unless this copy's 8(L + O) bits fit (and
        are then taken from the receiver's budget)."""
        if self.budgets.admit(receiver, 8 * self.sizes[(sender, seq)]):
            return None
        return Reason.RX_OVERLOAD


class MediumPath(RadioPath, WorldOps):
    """Transmit queues, the boundary resolution, expiry, and the medium's ops."""

    medium: Medium
    _slot: Slot | None = None

    def _sender_check(self, record: RobotRecord, kind: Kind, to: str) -> Reason | None:
        raise NotImplementedError  # the thesis's sender checks, in ``CommSystem``

    # --- sending: into the transmit queue ------------------------------------------
    def _transmit(self, record: RobotRecord, message: Message) -> Reason | None:
        """Queue an accepted message; ``tx_queue_full`` when the queue refuses it."""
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
                self._drop_message(record.name, queue.pop().message, Reason.TX_QUEUE_FULL)
            if queue.full(size, *bounds):  # alone bigger than the byte bound
                robot.dropped[Reason.TX_QUEUE_FULL] += 1
                return Reason.TX_QUEUE_FULL
        queue.push(Entry(message, size))
        self.stats.transmitting += 1
        return None

    def _drop_message(self, sender: str, message: Message, reason: Reason) -> None:
        """A queued message that never goes on the air (counted as rejected)."""
        self.stats.transmitting -= 1
        self.stats.rejected[reason] += 1
        self.medium.robot(sender).dropped[reason] += 1
        if self.outcomes.active:
            self.outcomes.emit(Rejected(self.tick, sender, message.seq, reason))

    # --- the tick boundary ----------------------------------------------------------
    def advance(self, tick: int) -> list[str]:
        """Move the clock; first resolve every transmission leaving by ``tick``, and
        after it drop copies past their TTL."""
        check_tick(tick)
        if tick <= self.tick:
            raise TickNotIncreasingError(tick, self.tick)
        if self.stats.transmitting:
            old = self.tick
            self._resolve_until(tick)
            self.tick = old  # the clock itself moves in WorldOps.advance
        due = super().advance(tick)
        if not self.medium.carrying:
            return due
        self._expire_copies()
        return self.due_robots()

    def _resolve_until(self, new: int) -> None:
        floor = self.tick + 1
        while True:
            heads = [(q.departure(self._rate(n), floor), n) for n, q in self.medium.waiting()]
            if not heads or min(heads)[0] > new:
                return
            tick = min(heads)[0]
            departing = [
                entry for d, name in heads if d == tick for entry in self._departing(name, tick)
            ]
            self.tick = tick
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
        record = self._robots[name]
        out: list[tuple[str, Entry]] = []
        while queue.entries and queue.departure(rate, tick) == tick:
            finish, entry = queue.finish(rate), queue.pop()
            message = entry.message
            last = expiry.expires(ttl, message.sent_tick)
            reason = Reason.EXPIRED if last is not None and tick > last else None
            reason = reason or self._sender_check(record, message.kind, message.to)
            if reason is not None:
                self.tick = tick
                self._drop_message(name, message, reason)
                continue  # no air time used
            queue.busy = finish
            out.append((name, entry))
        return out

    def _air(self, tick: int, departing: list[tuple[str, Entry]]) -> None:
        """Resolve one tick's transmissions together, in (sender, seq) order."""
        slot = Slot(tick, {(e.message.sender, e.message.seq): e.size for _, e in departing})
        self._contend(slot, sorted({name for name, _ in departing}))
        slot.budgets = rxcap.Budgets(
            {
                name: whole(v)
                for name in self._robots
                if (v := self.medium.of(name)["rx_capacity.rx_bits_per_tick"])
            }
        )
        self._slot = slot
        try:
            for name, entry in departing:
                self._go(name, entry.message)
        finally:
            self._slot = None

    def _go(self, name: str, message: Message) -> None:
        """One transmission on the air (``_departing`` ran the sender checks)."""
        record = self._robots[name]
        self.stats.transmitting -= 1
        self.stats.fanned_out += 1
        record.sent += 1
        self.medium.robot(name).transmitted += 1
        self._fan_out_radio(record, message, SendResult())

    # --- contention -------------------------------------------------------------------
    def _contend(self, slot: Slot, senders: list[str]) -> None:
        """Fill in the slot's deaf receivers and, per receiver, the colliding senders."""
        model = self.medium.params.system.get("contention.model", "none")
        transmitting = set(senders)
        for receiver in self._robots:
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
        obstruction = self.radio.obstructions.get(sender, receiver)
        if obstruction is not None and obstruction.blocked:
            return False
        reach = self.effective_range(self._robots[sender])
        if reach is None:
            return True
        set_range = float(self.medium.of(sender)["contention.interference_range"])  # type: ignore[arg-type]
        reach = max(set_range or 2.0 * reach, reach)
        distance = self.geometry.distance(sender, receiver)
        return distance is not None and distance <= reach

    def _power(self, sender: str, seq: int, receiver: str, tick: int) -> float | None:
        """The received power of sender's transmission at receiver (None without path
        loss or a distance): the same keyed draws the copy itself would get."""
        link = self.radio.link(sender, receiver)
        distance = self.geometry.distance(sender, receiver)
        if not link.path_loss or distance is None:
            return None
        ctx = self.radio.context(link, sender, seq, receiver, tick)
        ctx.distance = distance
        obstruction = self.radio.obstructions.get(sender, receiver)
        ctx.extra_loss_db = obstruction.extra_loss_db if obstruction else 0.0
        pathloss.receive_power(ctx)
        return ctx.rx_power_dbm

    def _lost_on_air(self, receiver: str, reason: Reason) -> None:
        self.medium.robot(receiver).lost[reason] += 1

    # --- expiry at the receivers ----------------------------------------------------
    def _expire_copies(self) -> None:
        tick = self.tick
        for record in self._robots.values():
            removed = record.queue.take_if(lambda c: c.expires is not None and c.expires < tick)
            if removed:
                self.medium.robot(record.name).lost[Reason.EXPIRED] += len(removed)
                self._purged(removed, Reason.EXPIRED)

    def _expires(self, message: Message) -> int | None:
        return expiry.expires(self.medium.of(message.sender)["expiry.ttl_ticks"], message.sent_tick)
