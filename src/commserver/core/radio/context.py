"""What a stage sees of one copy, and what a stateful stage keeps per directed link."""

from __future__ import annotations

from collections.abc import Mapping

from commserver.core.draws import (
    COMPILED,
    STREAM_BYTES,
    UNIT,
    Draws,
    PureKeyed,
    Stream,
    copy_prefix,
)
from commserver.core.params import Value

_from_bytes = int.from_bytes  # read once: per draw
# Without the C Keyed, the draws hash inline (a Python call fewer a draw); with it, one
# flag's test a draw, not a type check.
_PURE = not COMPILED
_STREAM = tuple(STREAM_BYTES[stream] for stream in Stream)  # by number: a draw's first bytes
_COPY0 = b"0\x00"  # the original's copy index in a draw's key bytes ("%d\x00" % 0)
_COPY0_K = (b"0\x000", b"0\x001")  # ... and draw 0 or 1 ("%d\x00%d" % (0, k))


class LinkState:
    """Per directed link: the burst chain's state, FIFO's last tick, reorder's count."""

    __slots__ = ("bad", "last_received", "since_reorder")

    def __init__(self) -> None:
        self.bad = False  # Gilbert-Elliott: every link starts in the good state
        self.last_received = -1
        self.since_reorder = 0


def numbers_of(values: Mapping[str, Value]) -> dict[str, float]:
    """The numeric parameters as floats (what the stages compute with)."""
    return {k: float(v) for k, v in values.items() if isinstance(v, int | float)}


class CopyContext:
    """One copy on its way through the stages; stages fill in what they compute."""

    __slots__ = (
        "content",
        "distance",
        "draw",
        "extra_loss_db",
        "hasher",
        "interference_mw",
        "key",
        "nums",
        "path_loss_db",
        "prefix",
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
        hasher: Draws,
        sender: str,
        seq: int,
        receiver: str,
        sent_tick: int,
        values: Mapping[str, Value],
        state: LinkState,
        nums: Mapping[str, float] | None = None,
    ) -> None:
        self.key, self.sender, self.seq, self.receiver = key, sender, seq, receiver
        self.hasher = hasher
        self.nums = numbers_of(values) if nums is None else nums  # numeric parameters
        self.prefix = b""  # built at the first per-copy draw
        self.sent_tick, self.values, self.state = sent_tick, values, state
        self.content: object = None
        self.distance: float | None = None
        self.extra_loss_db = 0.0
        self.path_loss_db: float | None = None
        self.rx_power_dbm: float | None = None
        self.snr_db: float | None = None
        self.draw: float | None = None  # the uniform that decided a drop, if any
        self.interference_mw = 0.0  # sinr contention: the other transmissions heard

    def uniform(self, stream: Stream, k: int = 0, copy: int = 0) -> float:
        """This copy's draw ``k`` in ``stream`` (equal to ``draws.copy_uniform``)."""
        prefix = self.prefix or self._prefix()
        common = not copy and k < 2  # copy 0, k 0 or 1: a join costs less than a format
        hasher = self.hasher
        if not _PURE or type(hasher) is not PureKeyed:
            if common:
                return hasher.unit(_STREAM[stream] + prefix + _COPY0_K[k])
            return hasher.unit(b"%b%b%d\x00%d" % (_STREAM[stream], prefix, copy, k))
        # PureKeyed.unit inline, from the state already fed the stream's number
        state = hasher.streams[stream].copy()
        state.update(prefix + _COPY0_K[k] if common else b"%b%d\x00%d" % (prefix, copy, k))
        return _from_bytes(state.digest(), "big") * UNIT

    def uniform_pair(self, stream: Stream, copy: int = 0) -> tuple[float, float]:
        """Draws 0 and 1 of ``stream`` for copy ``copy``: ``(uniform(stream, 0, copy),
        uniform(stream, 1, copy))`` exactly, in one call (``Keyed.pair``: the key bytes
        both draws share are hashed once)."""
        prefix = self.prefix
        if not prefix:  # the copy's first draw (usually this one: shadowing's pair)
            # copy_prefix inline (once per copy), the same bytes
            prefix = f"\x01{self.sender}\x00{self.seq}\x00{self.receiver}\x00".encode()
            self.prefix = prefix
        hasher = self.hasher
        if not _PURE or type(hasher) is not PureKeyed:
            if not copy:
                return hasher.pair(_STREAM[stream] + prefix + _COPY0)
            return hasher.pair(b"%b%b%d\x00" % (_STREAM[stream], prefix, copy))
        # PureKeyed.pair inline, from the state already fed the stream's number
        first = hasher.streams[stream].copy()
        first.update(prefix + _COPY0 if not copy else b"%b%d\x00" % (prefix, copy))
        second = first.copy()
        first.update(b"0")
        second.update(b"1")
        return (
            _from_bytes(first.digest(), "big") * UNIT,
            _from_bytes(second.digest(), "big") * UNIT,
        )

    def _prefix(self) -> bytes:
        """The key bytes every per-copy draw of this copy shares (built once, at the
        first draw: a copy dropped before any draw never builds it)."""
        prefix = self.prefix = copy_prefix(self.sender, self.seq, self.receiver)
        return prefix

    def window_uniform(self, stream: Stream, window: int, k: int = 0) -> float:
        """This directed link's draw ``k`` in ``stream`` for one time window."""
        # draws.window_uniform's key bytes, hashed with this seed's Keyed
        data = f"{int(stream)}\x02{self.sender}\x00{self.receiver}\x00{window}\x00{k}"
        return self.hasher.unit(data.encode())
