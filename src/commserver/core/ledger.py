"""What happened to copies, counted: drops by reason, per-link counters, outcome records.

Every part that drops, purges or hands out copies counts them here, so the global
counters (``Stats``), the link counters (``link_stats``) and the outcome feed (the
trace, metrics, events and the panel) can never disagree.  With neither link
statistics nor a sink on, a purge is counted in bulk (the thesis's fast path).
"""

from __future__ import annotations

from collections.abc import Callable

from commserver.core.linkstats import LinkStats
from commserver.core.outcomes import Delivered, Dropped, OutcomeFeed, Rejected
from commserver.core.radio.context import CopyContext
from commserver.core.records import RobotRecord
from commserver.core.state import ModelState
from commserver.core.types import Copy, Reason, SendResult


class Ledger:
    """The link counters and the outcome feed, and the counting every drop goes through."""

    __slots__ = ("_state", "link_stats", "outcomes")

    def __init__(self, state: ModelState) -> None:
        self._state = state
        self.link_stats = LinkStats()
        self.outcomes = OutcomeFeed()

    def reset(self) -> None:
        """Link counters cleared; attached sinks stay (they belong to the server's faces)."""
        self.link_stats = LinkStats()

    def count_drop(self, result: SendResult, reason: Reason, count: int = 1) -> None:
        """A dropped copy in the global counters and in the send's answer."""
        if count:
            self._state.stats.drop(reason, count)
            result.dropped[reason] = result.dropped.get(reason, 0) + count

    def rejected(self, sender: str, seq: int, reason: Reason) -> None:
        """A message refused whole (counted by the caller), as an outcome record."""
        if self.outcomes.active:
            self.outcomes.emit(Rejected(self._state.tick, sender, seq, reason))

    def created(self, sender: str, receiver: str) -> None:
        """A copy made on the per-copy path."""
        self._state.stats.created += 1
        if self.link_stats.enabled:
            self.link_stats.counters(sender, receiver).attempts += 1

    def drop_copy(
        self, result: SendResult, ctx: CopyContext, reason: Reason, copy: int = 0
    ) -> None:
        """A copy the per-copy path dropped, with what the stages knew of it."""
        self.count_drop(result, reason)
        if self.link_stats.enabled:
            self.link_stats.counters(ctx.sender, ctx.receiver).dropped[reason] += 1
        if self.outcomes.active:
            self.outcomes.emit(
                Dropped(
                    self._state.tick,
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
    def purge(self, predicate: Callable[[Copy], bool], reason: Reason) -> int:
        """Drop every pending copy the predicate selects, counted under ``reason``.

        The thesis re-checks links and capabilities when a copy is handed out; we
        apply that check at the moment a link or capability goes off instead, so the
        OCL invariants (allLinkShutdown, sendAbility, receiveAbility, *Ability1/2)
        hold of the queues at every instant, not only at delivery time.
        """
        robots = self._state.robots.values()
        if not (self.link_stats.enabled or self.outcomes.active):
            removed = sum(record.queue.remove_if(predicate) for record in robots)
            self._state.stats.drop(reason, removed, was_pending=True)
            return removed
        taken = [c for r in robots for c in r.queue.take_if(predicate)]
        self.purged(taken, reason)
        return len(taken)

    def purge_queue(self, record: RobotRecord, reason: Reason) -> int:
        """Drop every copy waiting for one robot."""
        if not (self.link_stats.enabled or self.outcomes.active):
            removed = record.queue.remove_if(lambda _copy: True)
            self._state.stats.drop(reason, removed, was_pending=True)
            return removed
        taken = record.queue.take_if(lambda _copy: True)
        self.purged(taken, reason)
        return len(taken)

    def purged(self, removed: list[Copy], reason: Reason) -> None:
        """Pending copies that went, copy by copy."""
        self._state.stats.drop(reason, len(removed), was_pending=True)
        tick = self._state.tick
        for c in removed:
            if self.link_stats.enabled:
                self.link_stats.counters(c.sender, c.receiver).dropped[reason] += 1
            if self.outcomes.active:
                self.outcomes.emit(Dropped(tick, c.sender, c.message.seq, c.receiver, reason))

    def delivered(self, copies: list[Copy]) -> None:
        """Copies handed out, copy by copy (link statistics or a sink on)."""
        tick = self._state.tick
        for c in copies:
            if self.link_stats.enabled:
                self.link_stats.counters(c.sender, c.receiver).delivered += 1
            if self.outcomes.active:
                self.outcomes.emit(
                    Delivered(tick, c.sender, c.message.seq, c.receiver, c.received_tick)
                )
