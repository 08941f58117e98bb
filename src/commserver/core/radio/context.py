"""What a stage sees of one copy, and what a stateful stage keeps per directed link."""

from __future__ import annotations

from collections.abc import Mapping

from commserver.core.draws import Stream, copy_uniform, window_uniform
from commserver.core.params import Value


class LinkState:
    """Per directed link: the burst chain's state, FIFO's last tick, reorder's count."""

    __slots__ = ("bad", "last_received", "since_reorder")

    def __init__(self) -> None:
        self.bad = False  # Gilbert-Elliott: every link starts in the good state
        self.last_received = -1
        self.since_reorder = 0


class CopyContext:
    """One copy on its way through the stages; stages fill in what they compute."""

    __slots__ = (
        "content",
        "distance",
        "draw",
        "extra_loss_db",
        "key",
        "path_loss_db",
        "receiver",
        "rx_power_dbm",
        "sender",
        "sent_tick",
        "seq",
        "snr_db",
        "state",
        "values",
    )

    def __init__(
        self,
        key: bytes,
        sender: str,
        seq: int,
        receiver: str,
        sent_tick: int,
        values: Mapping[str, Value],
        state: LinkState,
    ) -> None:
        self.key, self.sender, self.seq, self.receiver = key, sender, seq, receiver
        self.sent_tick, self.values, self.state = sent_tick, values, state
        self.content: object = None
        self.distance: float | None = None
        self.extra_loss_db = 0.0
        self.path_loss_db: float | None = None
        self.rx_power_dbm: float | None = None
        self.snr_db: float | None = None
        self.draw: float | None = None  # the uniform that decided a drop, if any

    def uniform(self, stream: Stream, k: int = 0, copy: int = 0) -> float:
        """This copy's draw ``k`` in ``stream``."""
        return copy_uniform(self.key, stream, self.sender, self.seq, self.receiver, copy, k)

    def window_uniform(self, stream: Stream, window: int, k: int = 0) -> float:
        """This directed link's draw ``k`` in ``stream`` for one time window."""
        return window_uniform(self.key, stream, self.sender, self.receiver, window, k)

    def number(self, key: str) -> float:
        """A numeric parameter's effective value on this link."""
        value = self.values[key]
        assert isinstance(value, int | float)
        return value
