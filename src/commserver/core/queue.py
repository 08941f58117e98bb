"""A robot's delivery queue: copies ordered by received tick, ties in arrival order.

This is the seed's PriorityQueue (OCL ``priorityQueue``), kept sorted by
``(received_tick, arrival)`` so that the order itself is the invariant being checked.
A copy is inserted after every copy due at the same tick or earlier, and copies only
ever arrive later than the ones queued, so the order needs no arrival number: the
queue is two parallel lists, the received ticks (for bisecting) and the copies (so
handing out a batch is one slice, not a loop).
"""

from __future__ import annotations

import bisect
from collections.abc import Callable, Iterator

from commserver.core.types import Copy


class DeliveryQueue:
    """Pending copies for one receiver, due in ``received_tick`` order.

    ``ticks`` and ``copies`` are the two parallel lists; the plain fan-out
    (``Traffic._fan_out_plain``) appends to both at once where ``push`` would (at the
    end, when no queued copy is due later), so a copy costs it no call.  Anything else
    goes through the methods, which keep the lists parallel and sorted.
    """

    __slots__ = ("copies", "ticks")

    def __init__(self) -> None:
        self.ticks: list[int] = []
        self.copies: list[Copy] = []

    def __len__(self) -> int:
        return len(self.copies)

    def __iter__(self) -> Iterator[Copy]:
        return iter(self.copies)

    def push(self, copy: Copy) -> None:
        """Insert after every copy due at the same tick or earlier (arrival order)."""
        # The common case (every copy with the same delay) goes at the end, unsearched.
        ticks, tick = self.ticks, copy.received_tick
        if not ticks or ticks[-1] <= tick:
            ticks.append(tick)
            self.copies.append(copy)
        else:
            at = bisect.bisect_right(ticks, tick)
            ticks.insert(at, tick)
            self.copies.insert(at, copy)

    def offer(self, copy: Copy, limit: int) -> bool:
        """``push`` unless ``limit`` copies wait already; True when it was queued."""
        copies = self.copies
        if len(copies) >= limit:
            return False
        ticks, tick = self.ticks, copy.received_tick
        if not ticks or ticks[-1] <= tick:  # as in push, without the call
            ticks.append(tick)
            copies.append(copy)
        else:
            self.push(copy)
        return True

    def has_due(self, tick: int) -> bool:
        """True when the first copy is due at ``tick`` (received_tick <= tick)."""
        return bool(self.ticks) and self.ticks[0] <= tick

    def count_due(self, tick: int) -> int:
        """How many copies are due at ``tick``."""
        ticks = self.ticks
        if not ticks or ticks[0] > tick:
            return 0
        if ticks[-1] <= tick:
            return len(ticks)  # the common case: everything waiting is due
        return bisect.bisect_right(ticks, tick)

    def peek_due(self, tick: int, limit: int | None = None) -> list[Copy]:
        """The copies due at ``tick``, at most ``limit``, left in the queue."""
        ticks = self.ticks
        count = len(ticks) if ticks and ticks[-1] <= tick else self.count_due(tick)
        if limit is not None and limit < count:
            count = limit
        return self.copies[:count]

    def pop_due(self, tick: int, limit: int | None = None) -> list[Copy]:
        """Remove and return the copies due at ``tick``, at most ``limit`` of them."""
        ticks = self.ticks
        count = len(ticks) if ticks and ticks[-1] <= tick else self.count_due(tick)
        if limit is not None and limit < count:
            count = limit
        copies = self.copies
        if count == len(copies):  # all of them: hand the list over, no copy
            self.ticks, self.copies = [], []
            return copies
        del ticks[:count]
        taken = copies[:count]
        del copies[:count]
        return taken

    def remove_if(self, predicate: Callable[[Copy], bool]) -> int:
        """Remove every copy the predicate selects; return how many were removed."""
        before = len(self.copies)
        self._keep([c for c in self.copies if not predicate(c)])
        return before - len(self.copies)

    def take_if(self, predicate: Callable[[Copy], bool]) -> list[Copy]:
        """Remove every copy the predicate selects and return them, in queue order."""
        kept: list[Copy] = []
        taken: list[Copy] = []
        for copy in self.copies:
            (taken if predicate(copy) else kept).append(copy)
        self._keep(kept)
        return taken

    def _keep(self, kept: list[Copy]) -> None:
        """Keep only these copies (a subsequence, so still in order)."""
        self.copies = kept
        self.ticks = [c.received_tick for c in kept]

    def received_ticks(self) -> list[int]:
        """The received ticks in queue order (for checking OCL priorityQueue)."""
        return list(self.ticks)
