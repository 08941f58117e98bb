"""The per-copy path: taken when a radio model, an obstruction, link statistics, an
outcome sink or delivery metadata is on.  With no model on it decides exactly as the
v1 fast path does (``tests/core/test_golden.py`` replays v1 through it); it also feeds
the per-link counters and the outcome records, copy by copy.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING

from commserver.core.draws import loss_draw
from commserver.core.outcomes import Delivered, Dropped, Queued
from commserver.core.pipeline import Link, Pipeline
from commserver.core.radio import burst, delay
from commserver.core.radio.context import CopyContext
from commserver.core.radio.delay import Placement
from commserver.core.radio_ops import RadioOps
from commserver.core.records import RobotRecord, pair_key
from commserver.core.rules import ThesisRules
from commserver.core.types import CAPABILITY_BIT, Copy, CopyMeta, Kind, Message, Reason, SendResult

if TYPE_CHECKING:
    from commserver.core.medium_path import Slot

# Read once: enum class attributes go through the metaclass, and these are per copy.
_P2P = Kind.P2P
_OUT_OF_RANGE = Reason.OUT_OF_RANGE
_QUEUE_FULL = Reason.QUEUE_FULL
_new = tuple.__new__  # a named tuple without its Python-level __new__ (one per copy)


class RadioPath(ThesisRules, RadioOps):
    """Fan-out through the stages, and the observed purges and deliveries."""

    _slot: Slot | None = None  # the medium's tick being resolved (``medium_path.py``)
    _ttl_on = False  # some TTL is set: each copy carries its expiry tick

    def _fan_out_radio(self, record: RobotRecord, message: Message, result: SendResult) -> None:
        """Every candidate through the stages.  The range index may skip the out-of-range
        ones in bulk only when nothing needs them one by one (link counters, a sink) and no
        link is blocked (``blocked`` comes before range)."""
        range_limit = self.effective_range(record)
        candidates: Iterable[str] = (message.to,)
        skipped = None
        if message.kind is not _P2P:
            candidates, skipped = self._candidates(
                message,
                range_limit,
                index=not (
                    self.link_stats.enabled
                    or self.outcomes.active
                    or self.radio.obstructions.any_blocked()
                ),
            )
        if skipped is not None:
            self.stats.created += skipped
            self._count_drop(result, Reason.OUT_OF_RANGE, skipped)
        for receiver in candidates:
            self._offer_radio(message, self._robots[receiver], range_limit, result)

    def _offer_radio(
        self,
        message: Message,
        receiver: RobotRecord,
        range_limit: float | None,
        result: SendResult,
    ) -> None:
        """One candidate through the stages, in the issue's order; queue or drop."""
        name, sender, radio = receiver.name, message.sender, self.radio
        link = radio.link(sender, name)
        slot = self._slot
        sent = message.sent_tick if slot is None else slot.tick  # the medium: on air at
        ctx = CopyContext(
            radio.key,
            radio.hasher,
            sender,
            message.seq,
            name,
            sent,
            link.values,
            link.state,
            link.nums,
        )
        ctx.content = message.content
        if slot is not None and slot.interference:  # sinr contention (medium_path)
            ctx.interference_mw = slot.interference.get(name, {}).get(sender, 0.0)
        self._created(sender, name)
        reason = self._decide(message, receiver, range_limit, link, ctx)
        if reason is None and slot is not None:
            reason = slot.reason(sender, name) or slot.overload(name, sender, message.seq)
            if reason is not None:  # half-duplex, collision, receive capacity
                self._lost_on_air(name, reason)
        if reason is not None:
            self._drop_copy(result, ctx, reason)
            return
        if len(receiver.queue) >= self.queue_limit:  # the queue bound, before duplication
            self._drop_copy(result, ctx, _QUEUE_FULL)
            return
        pair = self._pairs.get(pair_key(sender, name)) if self._pairs else None
        base = self._delay(pair)
        if not link.duplication:  # the common case: the original only
            self._queue_copy(result, message, receiver, ctx, 0, delay.place(ctx, 0, base))
            return
        for copy in range(radio.copies(link, ctx)):
            if copy:
                self._created(sender, name)
                if slot is not None and slot.overload(name, sender, message.seq):
                    self._lost_on_air(name, Reason.RX_OVERLOAD)  # a duplicate's bits too
                    self._drop_copy(result, ctx, Reason.RX_OVERLOAD, copy)
                    continue
                if len(receiver.queue) >= self.queue_limit:  # a duplicate needs room too
                    self._drop_copy(result, ctx, _QUEUE_FULL, copy)
                    continue
            self._queue_copy(result, message, receiver, ctx, copy, delay.place(ctx, copy, base))

    def _decide(
        self,
        message: Message,
        receiver: RobotRecord,
        range_limit: float | None,
        link: Link,
        ctx: CopyContext,
    ) -> Reason | None:
        """links and capabilities -> blocked -> range -> ramp -> path loss + reception ->
        the thesis's probability -> burst; the first drop reason, or None."""
        if not receiver.receive_link:
            return Reason.RECEIVE_LINK_DOWN
        if not receiver.comm_type & CAPABILITY_BIT[message.kind]:
            return Reason.NO_CAPABILITY
        sender, name = message.sender, receiver.name
        obstructions = self.radio.obstructions
        obstruction = obstructions.get(sender, name) if obstructions.links else None
        if obstruction is not None:
            if obstruction.blocked:
                return Reason.BLOCKED
            ctx.extra_loss_db = obstruction.extra_loss_db
        if range_limit is not None or link.needs_distance or self.metadata:
            distance = ctx.distance = self.geometry.distance(sender, name)
            if distance is None and (range_limit is not None or link.needs_distance):
                return _OUT_OF_RANGE  # a distance-dependent rule needs a distance
            if range_limit is not None and distance is not None and distance > range_limit:
                return _OUT_OF_RANGE
        if link.ramp or link.path_loss:
            reason = Pipeline.channel(link, ctx)
            if reason is not None:
                return reason
        if self._pairs or self.system.delivery_prob is not None:  # else 100: no draw
            probability = self.effective_probability(sender, name)
            if probability < 100:
                draw = loss_draw(self._key, sender, message.seq, name)
                if draw >= probability:
                    ctx.draw = draw / 100.0
                    return Reason.LOST
        return burst.decide(ctx) if link.burst else None

    def _queue_copy(
        self,
        result: SendResult,
        message: Message,
        receiver: RobotRecord,
        ctx: CopyContext,
        copy: int,
        placement: Placement,
    ) -> None:
        slot = self._slot
        meta = None
        name = receiver.name
        if self.metadata:
            meta = CopyMeta(
                ctx.distance,
                ctx.path_loss_db,
                ctx.rx_power_dbm,
                ctx.snr_db,
                copy > 0,
                placement.base,
                placement.propagation,
                placement.jitter,
                None if slot is None else slot.tick - message.sent_tick,
            )
        tick = placement.received_tick
        expires = self._expires(message) if self._ttl_on else None
        receiver.queue.push(_new(Copy, (message, name, tick, meta, expires)))
        self.stats.pending += 1
        result.queued.append(name)
        if tick <= self.tick and name in self._connected:
            result.due_now.append(name)
        if self.outcomes.active:
            self.outcomes.emit(Queued(self.tick, message.sender, message.seq, name, copy, tick))

    def _expires(self, message: Message) -> int | None:
        return None  # the medium's expiry sets it (``MediumPath``)

    def _lost_on_air(self, receiver: str, reason: Reason) -> None:
        """Count a copy the medium lost at its receiver (``MediumPath``)."""

    def _created(self, sender: str, receiver: str) -> None:
        self.stats.created += 1
        if self.link_stats.enabled:
            self.link_stats.counters(sender, receiver).attempts += 1

    def _drop_copy(
        self, result: SendResult, ctx: CopyContext, reason: Reason, copy: int = 0
    ) -> None:
        self._count_drop(result, reason)
        if self.link_stats.enabled:
            self.link_stats.counters(ctx.sender, ctx.receiver).dropped[reason] += 1
        if self.outcomes.active:
            self.outcomes.emit(
                Dropped(
                    self.tick,
                    ctx.sender,
                    ctx.seq,
                    ctx.receiver,
                    reason,
                    copy,
                    ctx.distance,
                    ctx.rx_power_dbm,
                    ctx.draw,
                )
            )

    # --- purges: a link or capability went off ---------------------------------------
    def _purge(self, predicate: Callable[[Copy], bool], reason: Reason) -> int:
        """As ``ModelState._purge``; with link stats or a sink, copy by copy."""
        if not (self.link_stats.enabled or self.outcomes.active):
            return super()._purge(predicate, reason)
        removed = [c for r in self._robots.values() for c in r.queue.take_if(predicate)]
        self._purged(removed, reason)
        return len(removed)

    def _purge_queue(self, record: RobotRecord, reason: Reason) -> int:
        """As ``ModelState._purge_queue``; with link stats or a sink, copy by copy."""
        if not (self.link_stats.enabled or self.outcomes.active):
            return super()._purge_queue(record, reason)
        removed = record.queue.take_if(lambda _copy: True)
        self._purged(removed, reason)
        return len(removed)

    def _purged(self, removed: list[Copy], reason: Reason) -> None:
        self.stats.drop(reason, len(removed), was_pending=True)
        for c in removed:
            if self.link_stats.enabled:
                self.link_stats.counters(c.sender, c.receiver).dropped[reason] += 1
            if self.outcomes.active:
                self.outcomes.emit(Dropped(self.tick, c.sender, c.message.seq, c.receiver, reason))

    def _delivered(self, copies: list[Copy]) -> None:
        for c in copies:
            if self.link_stats.enabled:
                self.link_stats.counters(c.sender, c.receiver).delivered += 1
            if self.outcomes.active:
                self.outcomes.emit(
                    Delivered(self.tick, c.sender, c.message.seq, c.receiver, c.received_tick)
                )
