"""Counters that account for every message and every copy.

At every moment:
    messages.accepted == messages.fanned_out + sum(messages.rejected.values())
    copies.created   == copies.delivered + copies.pending + sum(copies.dropped.values())
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

from commserver.core.types import Reason


@dataclass(slots=True)
class Stats:
    """The model's global message and copy counters."""

    accepted: int = 0
    fanned_out: int = 0
    rejected: Counter[Reason] = field(default_factory=Counter)
    created: int = 0
    delivered: int = 0
    pending: int = 0
    dropped: Counter[Reason] = field(default_factory=Counter)

    def drop(self, reason: Reason, count: int = 1, *, was_pending: bool = False) -> None:
        """Count ``count`` copies dropped for ``reason`` (taken out of pending if queued)."""
        if count:
            self.dropped[reason] += count
            if was_pending:
                self.pending -= count

    def messages_snapshot(self) -> dict[str, object]:
        """The ``messages`` part of the stats operation."""
        return {
            "accepted": self.accepted,
            "fanned_out": self.fanned_out,
            "rejected": {str(r): n for r, n in sorted(self.rejected.items()) if n},
        }

    def copies_snapshot(self) -> dict[str, object]:
        """The ``copies`` part of the stats operation."""
        return {
            "created": self.created,
            "delivered": self.delivered,
            "pending": self.pending,
            "dropped": {str(r): n for r, n in sorted(self.dropped.items()) if n},
        }
