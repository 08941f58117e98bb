"""Per directed link counters (EMANE-style per-reason drops), for the ``link_stats`` op.

Counted on the radio pipeline's path only, so the thesis's fast path pays nothing: the
pipeline runs when a radio model is on or link statistics are switched on.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

from commserver.core.types import Reason

Link = tuple[str, str]


@dataclass(slots=True)
class LinkCounters:
    """One directed link: copies created on it, delivered, and dropped by reason."""

    attempts: int = 0
    delivered: int = 0
    dropped: Counter[Reason] = field(default_factory=Counter)

    def snapshot(self, link: Link) -> dict[str, object]:
        """The link's row in a ``link_stats`` answer."""
        return {
            "sender": link[0],
            "receiver": link[1],
            "attempts": self.attempts,
            "delivered": self.delivered,
            "dropped": {str(r): n for r, n in sorted(self.dropped.items()) if n},
        }


class LinkStats:
    """Counters for every directed link that has carried a copy."""

    def __init__(self) -> None:
        self.links: dict[Link, LinkCounters] = {}
        self.enabled = False

    def counters(self, sender: str, receiver: str) -> LinkCounters:
        """The counters of sender -> receiver (created empty)."""
        key = (sender, receiver)
        found = self.links.get(key)
        if found is None:
            found = self.links[key] = LinkCounters()
        return found

    def one(self, sender: str, receiver: str) -> list[dict[str, object]]:
        """The row of one directed link (empty counters if it carried nothing)."""
        key = (sender, receiver)
        return [self.links.get(key, LinkCounters()).snapshot(key)]

    def of_robot(self, name: str) -> list[dict[str, object]]:
        """Every link from or to a robot, sorted."""
        return [c.snapshot(k) for k, c in sorted(self.links.items()) if name in k]

    def top(self, count: int) -> list[dict[str, object]]:
        """The ``count`` links with the most drops (ties by name)."""
        ranked = sorted(self.links.items(), key=lambda kv: (-kv[1].dropped.total(), kv[0]))
        return [c.snapshot(k) for k, c in ranked[:count]]

    def totals(self) -> tuple[int, int, Counter[Reason]]:
        """Attempts, deliveries and drops summed over every link."""
        dropped: Counter[Reason] = Counter()
        for counters in self.links.values():
            dropped.update(counters.dropped)
        links = self.links.values()
        return sum(c.attempts for c in links), sum(c.delivered for c in links), dropped
