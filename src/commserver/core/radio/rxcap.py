"""Receive capacity: at most rx_bits_per_tick of copies reach a receiver per tick.

SubT's broker caps what a robot can take in; EMANE drops what overflows a receive
buffer.  Copies on the air in one tick are admitted in the canonical order (sender
name, then sender seq, then copy index): each is taken if its 8(L + O) bits fit in what
is left of the receiver's budget for that tick, and dropped as ``rx_overload`` if not
(a later, smaller copy may still fit).  0 = unlimited.
"""

from __future__ import annotations

from commserver.core.params import MAX_COUNT, Integer, Param

PARAMS = (
    Param(
        "rx_capacity",
        "rx_bits_per_tick",
        0,
        Integer(0, MAX_COUNT),
        role="receiver",
        doc="0 = unlimited",
        unit="bits/tick",
    ),
)


class Budgets:
    """What is left of each limited receiver's capacity in the tick being resolved."""

    __slots__ = ("left",)

    def __init__(self, capacities: dict[str, int]) -> None:
        self.left = dict(capacities)  # only receivers with a limit

    def admit(self, receiver: str, bits: int) -> bool:
        """Take ``bits`` from the receiver's budget; False (and nothing taken) if too big."""
        left = self.left.get(receiver)
        if left is None:
            return True
        if bits > left:
            return False
        self.left[receiver] = left - bits
        return True
