"""Counters that account for every message and every copy.

At every moment:
    messages.accepted == messages.fanned_out + sum(messages.rejected.values())
                         + messages.transmitting   (the medium's transmit queues; 0 off)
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
    transmitting: int = 0  # accepted messages waiting in a transmit queue (the medium)
    show_transmitting: bool = False  # the medium was on: the snapshot shows the count

    def drop(self, reason: Reason, count: int = 1, *, was_pending: bool = False) -> None:
        """Count ``count`` copies dropped for ``reason`` (taken out of pending if queued)."""
        if count:
            self.dropped[reason] += count
            if was_pending:
                self.pending -= count

    def messages_snapshot(self) -> dict[str, object]:
        """The ``messages`` part of the stats operation."""
        snapshot: dict[str, object] = {
            "accepted": self.accepted,
            "fanned_out": self.fanned_out,
            "rejected": {str(r): n for r, n in sorted(self.rejected.items()) if n},
        }
        if self.show_transmitting or self.transmitting:
            snapshot["transmitting"] = self.transmitting
        return snapshot

    def copies_snapshot(self) -> dict[str, object]:
        """The ``copies`` part of the stats operation."""
        return {
            "created": self.created,
            "delivered": self.delivered,
            "pending": self.pending,
            "dropped": {str(r): n for r, n in sorted(self.dropped.items()) if n},
        }
