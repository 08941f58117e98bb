"""The [[at]] timeline: which control ops fall due as the clock moves.

Order, at every tick T (the same in ``serve --scenario`` and ``commserver run``):
the clock moves to T, then every entry occurrence with tick <= T that has not run
runs, earliest tick first and in file order within a tick, and only then are the
copies due at T handed out.  So ``shutdown_receive_link`` at T means nothing reaches
that robot at T, and ``set_delay`` at T applies to the messages sent during T.
A clock that jumps (tick 5 to 10) runs each skipped occurrence, in the same order.
"""

from __future__ import annotations

import heapq
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

from commserver.experiments.scenario import Entry


@dataclass(frozen=True, slots=True)
class Occurrence:
    """One entry at one of its ticks."""

    tick: int
    entry: Entry


class Timeline:
    """The pending occurrences of a scenario's entries, earliest first."""

    def __init__(self, entries: Sequence[Entry], after: int = 0) -> None:
        """Schedule the entries' occurrences at ticks > ``after`` (those <= it ran)."""
        self._entries = list(entries)
        self._heap: list[tuple[int, int]] = []
        for entry in self._entries:
            first = _first_after(entry, after)
            if first is not None:
                self._heap.append((first, entry.index))
        heapq.heapify(self._heap)
        self._by_index = {entry.index: entry for entry in self._entries}

    def due(self, tick: int) -> Iterator[Occurrence]:
        """Pop every occurrence at or before ``tick``, in timeline order."""
        heap = self._heap
        while heap and heap[0][0] <= tick:
            at, index = heapq.heappop(heap)
            entry = self._by_index[index]
            following = _first_after(entry, at)
            if following is not None:
                heapq.heappush(heap, (following, index))
            yield Occurrence(at, entry)

    def next_pending(self) -> Occurrence | None:
        """The occurrence that runs next, if any."""
        if not self._heap:
            return None
        at, index = self._heap[0]
        return Occurrence(at, self._by_index[index])

    def __len__(self) -> int:
        return len(self._heap)


def _first_after(entry: Entry, after: int) -> int | None:
    """The entry's first tick strictly after ``after``, or None when it has no more."""
    if entry.tick > after:
        return entry.tick
    if entry.every is None:
        return None
    steps = (after - entry.tick) // entry.every + 1
    tick = entry.tick + steps * entry.every
    return tick if entry.until is None or tick <= entry.until else None
