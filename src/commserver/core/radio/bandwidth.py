"""Transmit bandwidth: a FIFO transmit queue per sender, drained at R bits per tick.

The rule (EMANE commeffect's serialisation, netem's ``rate``): message i of L bytes,
sent at tick t_i with overhead O, finishes at f_i = max(t_i, f_{i-1}) + 8(L + O) / R and
leaves at tick ceil(f_i) (never before t_i + 1: a tick's transmissions are resolved when
it ends).  f_{i-1} is the finish of the last message that actually went out: one dropped
from the queue (``drop_oldest``, ``expired``) uses no air time.  A broadcast is one
transmission, charged once.  Finish times are exact fractions, so ceil never rounds a
whole tick up.  R = 0 means unlimited: every message leaves at t_i + 1.  The queue's
bounds hold at any rate (unlimited, the queue still holds one tick's messages).
"""

from __future__ import annotations

import math
from collections import deque
from fractions import Fraction

from commserver.core.params import MAX_COUNT, Choice, Integer, Param
from commserver.core.radio.reception import content_bytes
from commserver.core.types import Message

PARAMS = (
    Param(
        "bandwidth",
        "tx_bits_per_tick",
        0,
        Integer(0, MAX_COUNT),
        role="sender",
        doc="R (0 = unlimited)",
        unit="bits/tick",
    ),
    Param(
        "bandwidth",
        "overhead_bytes",
        0,
        Integer(0, 2**20),
        role="sender",
        doc="O, per message",
        unit="bytes",
    ),
    Param(
        "bandwidth",
        "queue_messages",
        1000,
        Integer(0, 10**9),
        role="sender",
        doc="0 = no bound",
        unit="messages",
    ),
    Param(
        "bandwidth",
        "queue_bytes",
        0,
        Integer(0, MAX_COUNT),
        role="sender",
        doc="L + O summed; 0 = none",
        unit="bytes",
    ),
    Param(
        "bandwidth",
        "overflow",
        "reject_new",
        Choice("reject_new", "drop_oldest"),
        role="sender",
        doc="what a full queue does",
    ),
)


def size_of(content: object) -> int:
    """L: the content's msgpack size, as on the wire.  Content that msgpack cannot hold
    (only reachable through the Python API, e.g. an int past 64 bits) counts by its
    repr, so that a message is never refused for its size's sake."""
    try:
        return content_bytes(content)
    except (OverflowError, TypeError, ValueError):
        return len(repr(content).encode())


class Entry:
    """One message waiting to go out: its size on the air (L + O bytes)."""

    __slots__ = ("message", "size")

    def __init__(self, message: Message, size: int) -> None:
        self.message, self.size = message, size


class TransmitQueue:
    """One sender's queue: FIFO, bounded, with the finish time of the last departure."""

    __slots__ = ("busy", "bytes", "entries")

    def __init__(self) -> None:
        self.entries: deque[Entry] = deque()
        self.bytes = 0
        self.busy = Fraction(0)  # f of the last message that went out

    def __len__(self) -> int:
        return len(self.entries)

    def full(self, size: int, max_messages: int, max_bytes: int) -> bool:
        """True when one more message of ``size`` bytes would pass a bound (0 = none)."""
        return bool(
            (max_messages and len(self.entries) + 1 > max_messages)
            or (max_bytes and self.bytes + size > max_bytes)
        )

    def push(self, entry: Entry) -> None:
        """Append a message at the tail."""
        self.entries.append(entry)
        self.bytes += entry.size

    def pop(self) -> Entry:
        """Take the head (the oldest message)."""
        entry = self.entries.popleft()
        self.bytes -= entry.size
        return entry

    def finish(self, rate: int) -> Fraction:
        """f of the head: max(t, f_prev) + 8 * size / R (R = 0: no air time)."""
        head = self.entries[0]
        start = max(Fraction(head.message.sent_tick), self.busy)
        return start + Fraction(8 * head.size, rate) if rate else start

    def departure(self, rate: int, floor: int) -> int:
        """The tick the head leaves at: ceil(f), at least sent + 1 and ``floor``."""
        head = self.entries[0]
        return max(math.ceil(self.finish(rate)), head.message.sent_tick + 1, floor)
