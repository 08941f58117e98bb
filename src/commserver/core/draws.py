"""Keyed draws and named streams: every random number is a function of its key only.

Stream 0 is the thesis's loss draw with v1's key, byte for byte (``loss_draw``).  Every
radio stage has its own stream (``Stream``); a per-copy draw is keyed by
``(seed, stream, sender, sender seq, receiver, copy index, k)`` and a per-link draw by
``(seed, stream, sender, receiver, window, k)``, so turning a model on, or dropping a copy
early, never shifts another model's draws, and the same per-sender streams give the same
deliveries however frames from different robots interleave.

``Keyed`` is the C type of ``commserver.core._draws`` where it was built (``pip install``
builds it where a C compiler is): the same numbers bit for bit, a draw costing one
BLAKE2b compression where hashlib's costs two.  ``PureKeyed`` is the reference and the
fallback; ``COMMSERVER_PURE_DRAWS=1`` in the environment forces it, and ``COMPILED``
tells which one is in use.
"""

from __future__ import annotations

import hashlib
import math
import os
from collections.abc import Sequence
from enum import IntEnum
from typing import Protocol, SupportsInt

_SCALE = 100.0 / 2**64
UNIT = 1.0 / 2**64  # a 64-bit digest as a uniform in [0, 1)


class Stream(IntEnum):
    """One stream per model that draws; 0 is the thesis's loss draw."""

    LOSS = 0
    RAMP = 1
    SHADOWING = 2
    RECEPTION = 3
    BURST = 4
    DUPLICATION = 5
    JITTER = 6
    REORDER = 7
    FADING = 8


def seed_key(seed: int) -> bytes:
    """The BLAKE2b key for a seed (any int, negative included)."""
    return seed.to_bytes(16, "big", signed=True)


def loss_draw(key: bytes, sender: str, seq: int, receiver: str) -> float:
    """A uniform number in [0, 100) for one copy; lost when it is >= the probability.

    ``keyed(key).unit(data) * 100`` is ``int.from_bytes(digest) * _SCALE`` exactly: both
    round the digest to a float first, then multiply by 100 times a power of two (exact
    scalings both), rounding the same product once."""
    data = f"{sender}\x00{seq}\x00{receiver}".encode()
    # Through the key's cached Keyed, C or pure: copying the pure one's keyed state
    # costs less than keying hashlib anew (about 9.9k instructions a draw against 11k).
    hasher = _by_key.get(key)
    if hasher is None:
        hasher = keyed(key)
    return hasher.unit(data) * 100.0


def pure_loss_draw(key: bytes, sender: str, seq: int, receiver: str) -> float:
    """``loss_draw`` as v1 computes it, with hashlib (the reference the tests check)."""
    data = f"{sender}\x00{seq}\x00{receiver}".encode()
    digest = hashlib.blake2b(data, key=key, digest_size=8).digest()
    return int.from_bytes(digest, "big") * _SCALE


def copy_uniform(
    key: bytes, stream: Stream, sender: str, seq: int, receiver: str, copy: int = 0, k: int = 0
) -> float:
    """A uniform number in [0, 1) for draw ``k`` of one copy in one stream."""
    # \x01 after the stream number: no per-copy key can equal a stream-0 key.
    data = f"{int(stream)}\x01{sender}\x00{seq}\x00{receiver}\x00{copy}\x00{k}".encode()
    return _unit(data, key)


def window_uniform(
    key: bytes, stream: Stream, sender: str, receiver: str, window: int, k: int = 0
) -> float:
    """A uniform number in [0, 1) for draw ``k`` of a directed link in one time window."""
    data = f"{int(stream)}\x02{sender}\x00{receiver}\x00{window}\x00{k}".encode()
    return _unit(data, key)


def _unit(data: bytes, key: bytes) -> float:
    digest = hashlib.blake2b(data, key=key, digest_size=8).digest()
    return int.from_bytes(digest, "big") * UNIT


STREAM_BYTES = {stream: str(int(stream)).encode() for stream in Stream}
# copy_pairs' key bytes before the receiver.  A name, not a literal at the ``%``: mypyc
# compiles a literal bytes format with %d into code that crashes when the number has
# too many digits to format (str's limit); the generic ``%`` raises ValueError.
_COPY_START = b"%d\x01%b\x00%d\x00"


class Draws(Protocol):
    """What a seed's draws offer the hot path: ``Keyed`` (C) and ``PureKeyed`` both."""

    def unit(self, data: bytes) -> float:
        """The uniform in [0, 1) of one draw's key bytes."""
        ...

    def pair(self, head: bytes) -> tuple[float, float]:
        """``(unit(head + b"0"), unit(head + b"1"))``."""
        ...

    def copy_pairs(
        self, stream: SupportsInt, sender: str, seq: int, receivers: Sequence[str]
    ) -> list[float]:
        """Draws 0 and 1 of copy 0 in ``stream`` for each receiver, flat."""
        ...


class PureKeyed:
    """A seed's keyed BLAKE2b with hashlib: the reference, and the fallback where the C
    ``Keyed`` was not built.  Copying a keyed state costs less than keying a new one,
    and the hot path draws several numbers per copy.  ``unit(data)`` equals
    ``_unit(data, key)`` exactly.  (Keying once saves no compression here: CPython's
    BLAKE2b buffers two blocks, the padded key and a short draw's bytes, and compresses
    both at the digest.)

    ``streams[s]``: the keyed state already fed a per-copy draw's first bytes, the
    stream's number (CopyContext's draws hash inline from it when this is the Keyed in
    use).  BLAKE2b hashes the bytes it is fed however they are split into updates: the
    numbers are the same.
    """

    __slots__ = ("keyed", "streams")

    def __init__(self, key: bytes) -> None:
        self.keyed = hashlib.blake2b(key=key, digest_size=8)  # copied per draw, never updated
        self.streams: dict[Stream, hashlib.blake2b] = {}
        for stream in Stream:
            fed = self.streams[stream] = self.keyed.copy()
            fed.update(STREAM_BYTES[stream])

    def unit(self, data: bytes) -> float:
        """The uniform in [0, 1) of one draw's key bytes."""
        hasher = self.keyed.copy()
        hasher.update(data)
        return int.from_bytes(hasher.digest(), "big") * UNIT

    def pair(self, head: bytes) -> tuple[float, float]:
        """``(unit(head + b"0"), unit(head + b"1"))``: draws 0 and 1 of one key whose
        bytes before ``k`` are ``head`` (a per-copy draw's ``head`` is the stream's
        number, then ``copy_prefix``, then the copy index and ``\x00``)."""
        first = self.keyed.copy()
        first.update(head)
        second = first.copy()
        first.update(b"0")
        second.update(b"1")
        return (
            int.from_bytes(first.digest(), "big") * UNIT,
            int.from_bytes(second.digest(), "big") * UNIT,
        )

    def copy_pairs(
        self, stream: SupportsInt, sender: str, seq: int, receivers: Sequence[str]
    ) -> list[float]:
        """Draws 0 and 1 of the original copy (copy 0) in ``stream`` for each receiver of
        one message, flat: ``[u0(r0), u1(r0), u0(r1), u1(r1), ...]``, each equal to
        ``copy_uniform(key, stream, sender, seq, r, 0, k)``.  One call per message and
        stream, so a fan-out pays the call once, not per copy."""
        out: list[float] = []
        start = _COPY_START % (int(stream), sender.encode(), seq)
        for receiver in receivers:
            out.extend(self.pair(start + receiver.encode() + b"\x000\x00"))
        return out


def _compiled_keyed() -> bool:
    """Whether ``Keyed`` is the C type: built, and not refused by the environment."""
    return not os.environ.get("COMMSERVER_PURE_DRAWS")


try:
    if not _compiled_keyed():
        raise ImportError("COMMSERVER_PURE_DRAWS is set")
    from commserver.core._draws import Keyed as Keyed
except ImportError:
    Keyed = PureKeyed  # type: ignore[misc,assignment]  # the same interface, in Python
    COMPILED = False
else:
    COMPILED = True

_by_key: dict[bytes, Keyed] = {}  # loss_draw's hasher per key (a world's seed)
MAX_CACHED_KEYS = 1024  # past this the cache starts again


def keyed(key: bytes) -> Keyed:
    """The cached ``Keyed`` of a key, made at its first use."""
    if len(_by_key) >= MAX_CACHED_KEYS:
        _by_key.clear()
    hasher = _by_key[key] = Keyed(key)
    return hasher


def copy_prefix(sender: str, seq: int, receiver: str) -> bytes:
    """The part of a per-copy draw's key that all its streams share (see copy_uniform)."""
    return f"\x01{sender}\x00{seq}\x00{receiver}\x00".encode()


def standard_normal(u1: float, u2: float) -> float:
    """Box-Muller: a N(0, 1) variate from two uniforms in [0, 1)."""
    return math.sqrt(-2.0 * math.log(1.0 - u1)) * math.cos(2.0 * math.pi * u2)
