"""A robot's delivery queue: copies ordered by received tick, ties in arrival order.

This is the seed's PriorityQueue (OCL ``priorityQueue``): kept as a list sorted by
``(received_tick, arrival)`` so that the order itself is the invariant being checked.
"""

from __future__ import annotations

import bisect
from collections.abc import Callable, Iterator

from commserver.core.types import Copy

_Entry = tuple[int, int, Copy]


class DeliveryQueue:
    """Pending copies for one receiver, due in ``received_tick`` order."""

    __slots__ = ("_entries",)

    def __init__(self) -> None:
        self._entries: list[_Entry] = []

    def __len__(self) -> int:
        return len(self._entries)

    def __iter__(self) -> Iterator[Copy]:
        return (entry[2] for entry in self._entries)

    def push(self, copy: Copy, arrival: int) -> None:
        """Insert after every copy due at the same tick or earlier (arrival order)."""
        # Arrivals only grow, so a copy due no earlier than the last one goes at the end:
        # the common case (every copy with the same delay), without a search.
        entries, tick = self._entries, copy.received_tick
        if not entries or entries[-1][0] <= tick:
            entries.append((tick, arrival, copy))
        else:
            bisect.insort(entries, (tick, arrival, copy), key=lambda e: e[:2])

    def has_due(self, tick: int) -> bool:
        """True when the first copy is due at ``tick`` (received_tick <= tick)."""
        return bool(self._entries) and self._entries[0][0] <= tick

    def count_due(self, tick: int) -> int:
        """How many copies are due at ``tick``."""
        entries = self._entries
        if not entries or entries[0][0] > tick:
            return 0
        if entries[-1][0] <= tick:
            return len(entries)  # the common case: everything waiting is due
        return bisect.bisect_right(entries, tick, key=lambda e: e[0])

    def peek_due(self, tick: int, limit: int | None = None) -> list[Copy]:
        """The copies due at ``tick``, at most ``limit``, left in the queue."""
        count = self.count_due(tick)
        if limit is not None:
            count = min(count, limit)
        return [entry[2] for entry in self._entries[:count]]

    def pop_due(self, tick: int, limit: int | None = None) -> list[Copy]:
        """Remove and return the copies due at ``tick``, at most ``limit`` of them."""
        count = self.count_due(tick)
        if limit is not None:
            count = min(count, limit)
        taken = [entry[2] for entry in self._entries[:count]]
        del self._entries[:count]
        return taken

    def remove_if(self, predicate: Callable[[Copy], bool]) -> int:
        """Remove every copy the predicate selects; return how many were removed."""
        kept = [entry for entry in self._entries if not predicate(entry[2])]
        removed = len(self._entries) - len(kept)
        self._entries = kept
        return removed

    def take_if(self, predicate: Callable[[Copy], bool]) -> list[Copy]:
        """Remove every copy the predicate selects and return them, in queue order."""
        kept: list[_Entry] = []
        taken: list[Copy] = []
        for entry in self._entries:
            if predicate(entry[2]):
                taken.append(entry[2])
            else:
                kept.append(entry)
        self._entries = kept
        return taken

    def received_ticks(self) -> list[int]:
        """The received ticks in queue order (for checking OCL priorityQueue)."""
        return [entry[0] for entry in self._entries]
