"""One tick's transmissions on the air (the shared medium): who transmits, who
collides, the receivers' capacity budgets.

The medium (``medium_path.py``) fills a Slot in before any copy of the tick is made;
the radio path (``radio_path.py``) asks it, copy by copy, whether contention or
receive capacity loses the copy, and counts a loss at its receiver through it.
"""

from __future__ import annotations

from commserver.core.medium import Medium
from commserver.core.radio import rxcap
from commserver.core.types import Reason


class Slot:
    """One tick's transmissions: deaf and colliding receivers, rx budgets."""

    __slots__ = (
        "budgets",
        "colliding",
        "deaf",
        "first",
        "interference",
        "medium",
        "sizes",
        "tick",
    )

    def __init__(self, tick: int, sizes: dict[tuple[str, int], int], medium: Medium) -> None:
        self.tick = tick
        self.sizes = sizes  # (sender, seq) -> L + O bytes of each transmission
        self.medium = medium  # where a copy lost on the air is counted
        self.first: dict[str, int] = {}  # sender -> its first seq in this tick
        for sender, seq in sizes:
            self.first.setdefault(sender, seq)  # sizes are in (sender, seq) order
        self.deaf: set[str] = set()  # half-duplex receivers that transmit in this tick
        self.colliding: dict[str, set[str]] = {}  # receiver -> senders that collide there
        # sinr: receiver -> sender -> the others' summed power there (mW)
        self.interference: dict[str, dict[str, float]] = {}
        self.budgets = rxcap.Budgets({})

    def reason(self, sender: str, receiver: str) -> Reason | None:
        """half_duplex or collision for the copy sender -> receiver, else None."""
        if receiver in self.deaf:
            return Reason.HALF_DUPLEX
        if sender in self.colliding.get(receiver, ()):
            return Reason.COLLISION
        return None

    def overload(self, receiver: str, sender: str, seq: int) -> Reason | None:
        """Receive capacity: ``rx_overload`` unless this copy's 8(L + O) bits fit (and
        are then taken from the receiver's budget)."""
        if self.budgets.admit(receiver, 8 * self.sizes[(sender, seq)]):
            return None
        return Reason.RX_OVERLOAD

    def lost(self, receiver: str, reason: Reason) -> None:
        """Count a copy the medium lost at its receiver (its ``medium.lost``)."""
        self.medium.robot(receiver).lost[reason] += 1
