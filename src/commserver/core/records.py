"""The model's state records: system parameters, robot records, pair parameters."""

from __future__ import annotations

from dataclasses import dataclass, field

from commserver.core.queue import DeliveryQueue


@dataclass(slots=True)
class SystemParams:
    """System-wide parameters (User Manual table 4); None means not set."""

    link_enabled: bool = True
    range: float | None = None
    delay: int = 0
    delivery_prob: float | None = None


@dataclass(frozen=True, slots=True)
class PairParams:
    """Parameters of one unordered robot pair (User Manual table 5); None means unset."""

    delay: int | None = None
    delivery_prob: float | None = None


@dataclass(slots=True)
class RobotRecord:
    """The seed's RobotCommRecord, plus multicast groups and counters."""

    name: str
    comm_type: int  # a Capability mask, kept as a plain int
    send_link: bool = True
    receive_link: bool = True
    range: float | None = None
    groups: set[str] = field(default_factory=set)
    queue: DeliveryQueue = field(default_factory=DeliveryQueue)
    next_seq: int = 0
    sent: int = 0
    received: int = 0

    def can(self, capability: int) -> bool:
        """True when the robot has this capability bit."""
        return bool(self.comm_type & capability)

    def snapshot(self, connected: bool, *, registered: bool = True) -> dict[str, object]:
        """The full record as the get_robot operation returns it (``connected`` is the
        registry's to say: the record does not hold it)."""
        return {
            "name": self.name,
            "registered": registered,
            "comm_type": self.comm_type,
            "connected": connected,
            "send_link": self.send_link,
            "receive_link": self.receive_link,
            "range": self.range,
            "groups": sorted(self.groups),
            "queued": len(self.queue),
            "sent": self.sent,
            "received": self.received,
        }


def pair_key(a: str, b: str) -> tuple[str, str]:
    """The key of an unordered pair: setting (A, B) is setting (B, A)."""
    return (a, b) if a <= b else (b, a)
