"""What happened, as records: the one feed for the trace, metrics, events and the panel.

The core emits one record per decision to the sinks attached with
``CommSystem.attach_sink``: a message ``Rejected`` at the sender, a copy ``Queued``
(with the tick it is due), a copy ``Dropped`` (its reason and the values that decided
it: distance, rx power, the draw), a copy ``Delivered``.  Sinks are plain callables run
synchronously inside the core's call; they must not call back into the core.  With no
sink attached the core builds no record at all (the feed costs nothing).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from commserver.core.types import Reason


@dataclass(frozen=True, slots=True)
class Rejected:
    """A message refused at the sender (system link, send link, capability, address)."""

    tick: int
    sender: str
    seq: int
    reason: Reason


@dataclass(frozen=True, slots=True)
class Queued:
    """A copy put in its receiver's queue, due at ``received_tick``."""

    tick: int
    sender: str
    seq: int
    receiver: str
    copy: int  # 0 for the original, 1.. for duplicates
    received_tick: int


@dataclass(frozen=True, slots=True)
class Dropped:
    """A copy that will never be delivered, and what decided it.

    ``distance``, ``rx_power_dbm`` and ``draw`` are None when the deciding stage did not
    use them (a link down needs none; a loss draw is the uniform number compared).
    ``seq`` is the sender's message number; ``copy`` 0 is the original.
    """

    tick: int
    sender: str
    seq: int
    receiver: str
    reason: Reason
    copy: int = 0
    distance: float | None = None
    rx_power_dbm: float | None = None
    draw: float | None = None


@dataclass(frozen=True, slots=True)
class Delivered:
    """A copy handed to its receiver's connection at ``tick``."""

    tick: int
    sender: str
    seq: int
    receiver: str
    received_tick: int


Outcome = Rejected | Queued | Dropped | Delivered
Sink = Callable[[Outcome], None]


class OutcomeFeed:
    """The attached sinks; ``active`` is False when there are none (nothing is built)."""

    __slots__ = ("_sinks", "active")

    def __init__(self) -> None:
        self._sinks: list[Sink] = []
        self.active = False

    def attach(self, sink: Sink) -> None:
        """Start sending every outcome to ``sink``."""
        self._sinks.append(sink)
        self.active = True

    def detach(self, sink: Sink) -> None:
        """Stop sending outcomes to ``sink`` (a sink not attached is ignored)."""
        if sink in self._sinks:
            self._sinks.remove(sink)
        self.active = bool(self._sinks)

    def emit(self, outcome: Outcome) -> None:
        """Hand one record to every sink, in the order they were attached."""
        for sink in self._sinks:
            sink(outcome)
