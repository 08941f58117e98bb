"""The per-copy path: taken when a radio model, an obstruction, link statistics, an
outcome sink or delivery metadata is on, and for every copy the medium puts on the air.

With no model on it decides exactly as the v1 fast path does
(``tests/core/test_golden.py`` replays v1 through it); it also feeds the per-link
counters and the outcome records, copy by copy (``ledger.py``).  A copy made at the
medium's tick boundary comes with that tick's ``Slot`` (``slot.py``): contention and
receive capacity then decide after the stages.  The common configuration (system-scope
values, a threshold channel, nothing asking for copies one by one) takes one loop per
message instead (``radio_fused.py``), with the same outcomes.
"""

from __future__ import annotations

from collections.abc import Iterable

from commserver.core import radio_fused
from commserver.core.draws import loss_draw
from commserver.core.ledger import Ledger
from commserver.core.medium import Medium
from commserver.core.outcomes import Queued
from commserver.core.pipeline import Link, Pipeline
from commserver.core.radio import burst, delay, expiry
from commserver.core.radio.context import CopyContext
from commserver.core.radio.delay import Placement
from commserver.core.radio_fused import Plan
from commserver.core.records import RobotRecord, pair_key
from commserver.core.rules import ThesisRules
from commserver.core.slot import Slot
from commserver.core.state import ModelState
from commserver.core.types import CAPABILITY_BIT, Copy, CopyMeta, Kind, Message, Reason, SendResult

# Read once: enum class attributes go through the metaclass, and these are per copy.
_P2P = Kind.P2P
_OUT_OF_RANGE = Reason.OUT_OF_RANGE
_QUEUE_FULL = Reason.QUEUE_FULL
_new = tuple.__new__  # a named tuple without its Python-level __new__ (one per copy)


class RadioPath:
    """Fan-out through the stages of the radio pipeline, copy by copy."""

    __slots__ = (
        "_ledger",
        "_medium",
        "_plan",
        "_plan_for",
        "_rules",
        "_state",
        "metadata",
        "pipeline",
    )

    def __init__(
        self, state: ModelState, rules: ThesisRules, ledger: Ledger, medium: Medium
    ) -> None:
        self._state = state
        self._rules = rules
        self._ledger = ledger
        self._medium = medium  # for the TTL a new copy carries
        self.pipeline = Pipeline(state.key)
        self.metadata = False  # fill Copy.meta (robots asked for delivery metadata)
        self._plan: Plan | None = None  # the fused loop's, for the parameters in _plan_for
        self._plan_for: tuple[object, int] = (None, -1)  # (ParamStore, its version)

    def reset(self) -> None:
        """Every radio model off again, no obstruction, no link state."""
        self.pipeline = Pipeline(self._state.key)

    def fan_out(
        self, record: RobotRecord, message: Message, result: SendResult, slot: Slot | None = None
    ) -> None:
        """Every candidate through the stages.  The range index may skip the out-of-range
        ones in bulk only when nothing needs them one by one (link counters, a sink) and no
        link is blocked (``blocked`` comes before range).  The common configuration
        takes the fused loop (``radio_fused``)."""
        range_limit = self._rules.effective_range(record)
        # p2p: one copy, for which the loop's setup costs more than it saves
        plan = None if slot is not None or message.kind is _P2P else self._fused_plan()
        if plan is not None:
            self._fused(plan, message, range_limit, result)
            return
        candidates: Iterable[str] = (message.to,)
        skipped = None
        if message.kind is not _P2P:
            ledger = self._ledger
            candidates, skipped = self._rules.candidates(
                message,
                range_limit,
                index=not (
                    ledger.link_stats.enabled
                    or ledger.outcomes.active
                    or self.pipeline.obstructions.any_blocked()
                ),
            )
        if skipped is not None:
            self._state.stats.created += skipped
            self._ledger.count_drop(result, Reason.OUT_OF_RANGE, skipped)
        robots = self._state.robots
        for receiver in candidates:
            self._offer(message, robots[receiver], range_limit, result, slot)

    def _fused_plan(self) -> Plan | None:
        """The fused loop's plan if this message may take it: nothing asks for copies one
        by one (metadata, link statistics, a sink), no obstruction and no pair parameter
        (its delay and probability), and ``radio_fused.plan_of`` covers the values
        (worked out once per parameter version)."""
        ledger, pipeline = self._ledger, self.pipeline
        if (
            radio_fused.FORCE_GENERAL
            or self.metadata
            or ledger.link_stats.enabled
            or ledger.outcomes.active
            or pipeline.obstructions.links
            or self._state.pairs
        ):
            return None
        params = pipeline.params
        if self._plan_for[0] is not params or self._plan_for[1] != params.version:
            self._plan_for = (params, params.version)  # reset() makes a new store
            self._plan = radio_fused.plan_of(params)
        return self._plan

    def _fused(
        self, plan: Plan, message: Message, range_limit: float | None, result: SendResult
    ) -> None:
        """``fan_out`` through the fused loop: the same candidates (the range index's
        distances reused), the bulk-skipped ones counted first as there.  A fan-out to
        fewer than ``MIN_COPIES`` takes the stages copy by copy (p2p never comes here)."""
        state = self._state
        found, skipped = self._rules.candidates(message, range_limit)
        candidates = list(found)
        near = None
        if skipped is not None:  # the index ran for this very message
            near = state.geometry.last_near
            state.stats.created += skipped
            self._ledger.count_drop(result, _OUT_OF_RANGE, skipped)
        if len(candidates) < radio_fused.MIN_COPIES:
            robots = state.robots
            for receiver in candidates:
                self._offer(message, robots[receiver], range_limit, result, None)
            return
        medium = self._medium
        ttl = medium.of(message.sender)["expiry.ttl_ticks"] if medium.expiring else None
        radio_fused.fan_out(
            state, self.pipeline, ttl, plan, candidates, near, range_limit, message, result
        )

    def _offer(
        self,
        message: Message,
        receiver: RobotRecord,
        range_limit: float | None,
        result: SendResult,
        slot: Slot | None,
    ) -> None:
        """One candidate through the stages, in the issue's order; queue or drop."""
        name, sender, radio, ledger = receiver.name, message.sender, self.pipeline, self._ledger
        link = radio.link(sender, name)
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
        ledger.created(sender, name)
        reason = self._decide(message, receiver, range_limit, link, ctx)
        if reason is None and slot is not None:
            reason = slot.reason(sender, name) or slot.overload(name, sender, message.seq)
            if reason is not None:  # half-duplex, collision, receive capacity
                slot.lost(name, reason)
        if reason is not None:
            ledger.drop_copy(result, ctx, reason)
            return
        queue_limit = self._state.queue_limit
        if len(receiver.queue) >= queue_limit:  # the queue bound, before duplication
            ledger.drop_copy(result, ctx, _QUEUE_FULL)
            return
        pairs = self._state.pairs
        pair = pairs.get(pair_key(sender, name)) if pairs else None
        base = self._rules.delay(pair)
        if not link.duplication:  # the common case: the original only
            self._queue(result, message, receiver, ctx, 0, delay.place(ctx, 0, base), slot)
            return
        for copy in range(radio.copies(link, ctx)):
            if copy:
                ledger.created(sender, name)
                if slot is not None and slot.overload(name, sender, message.seq):
                    slot.lost(name, Reason.RX_OVERLOAD)  # a duplicate's bits too
                    ledger.drop_copy(result, ctx, Reason.RX_OVERLOAD, copy)
                    continue
                if len(receiver.queue) >= queue_limit:  # a duplicate needs room too
                    ledger.drop_copy(result, ctx, _QUEUE_FULL, copy)
                    continue
            self._queue(result, message, receiver, ctx, copy, delay.place(ctx, copy, base), slot)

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
        sender, name, state = message.sender, receiver.name, self._state
        obstructions = self.pipeline.obstructions
        obstruction = obstructions.get(sender, name) if obstructions.links else None
        if obstruction is not None:
            if obstruction.blocked:
                return Reason.BLOCKED
            ctx.extra_loss_db = obstruction.extra_loss_db
        if range_limit is not None or link.needs_distance or self.metadata:
            distance = ctx.distance = state.geometry.distance(sender, name)
            if distance is None and (range_limit is not None or link.needs_distance):
                return _OUT_OF_RANGE  # a distance-dependent rule needs a distance
            if range_limit is not None and distance is not None and distance > range_limit:
                return _OUT_OF_RANGE
        if link.ramp or link.path_loss:
            reason = Pipeline.channel(link, ctx)
            if reason is not None:
                return reason
        if state.pairs or state.system.delivery_prob is not None:  # else 100: no draw
            probability = self._rules.effective_probability(sender, name)
            if probability < 100:
                draw = loss_draw(state.key, sender, message.seq, name)
                if draw >= probability:
                    ctx.draw = draw / 100.0
                    return Reason.LOST
        return burst.decide(ctx) if link.burst else None

    def _queue(
        self,
        result: SendResult,
        message: Message,
        receiver: RobotRecord,
        ctx: CopyContext,
        copy: int,
        placement: Placement,
        slot: Slot | None,
    ) -> None:
        state, medium = self._state, self._medium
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
        expires = None
        if medium.expiring:  # the medium's TTL, fixed when the copy is made
            ttl = medium.of(message.sender)["expiry.ttl_ticks"]
            expires = expiry.expires(ttl, message.sent_tick)
        receiver.queue.push(_new(Copy, (message, name, tick, meta, expires)))
        state.stats.pending += 1
        result.queued.append(name)
        if tick <= state.tick and name in state.connected:
            result.due_now.append(name)
        outcomes = self._ledger.outcomes
        if outcomes.active:
            outcomes.emit(Queued(state.tick, message.sender, message.seq, name, copy, tick))
