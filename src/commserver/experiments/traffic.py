"""What robots send in ``commserver run``: [[traffic]] patterns as core.send calls.

Each pattern sends, from each of its senders in name order, one message every
``every`` ticks from ``start``: a broadcast, a point-to-point message to ``to``, or a
multicast to ``group``.  The content is a string of ``size`` characters that starts
with the sender's message number, so a delivery names the message it copies.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

from commserver.core import BROADCAST_ADDRESS, Kind
from commserver.experiments.model import Traffic

KINDS = {"broadcast": Kind.BROADCAST, "p2p": Kind.P2P, "group": Kind.MULTICAST}


@dataclass(frozen=True, slots=True)
class Send:
    """One message to send: who, how, to whom."""

    sender: str
    kind: Kind
    to: str


class TrafficPlan:
    """The scenario's traffic patterns over its robots."""

    def __init__(self, patterns: Sequence[Traffic], robots: Sequence[str]) -> None:
        self.patterns = [
            (p, [s for s in (sorted(robots) if p.senders == "*" else p.senders) if s != p.to])
            for p in patterns
        ]
        self.counts: dict[str, int] = {}

    def sends(self, tick: int) -> Iterator[tuple[Send, int]]:
        """The messages of ``tick``, each with its content size."""
        for pattern, senders in self.patterns:
            if tick < pattern.start or (tick - pattern.start) % pattern.every:
                continue
            kind = KINDS[pattern.pattern]
            to = pattern.to or pattern.group or BROADCAST_ADDRESS
            for sender in senders:
                yield Send(sender, kind, to), pattern.size

    def content(self, sender: str, size: int) -> str:
        """The next message's content: ``N|`` padded with dots to ``size`` characters."""
        number = self.counts.get(sender, 0)
        self.counts[sender] = number + 1
        return f"{number}|".ljust(size, ".")
