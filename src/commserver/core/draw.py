"""The per-copy loss draw: a keyed hash, never a shared random stream.

Each copy's uniform number in [0, 100) comes from BLAKE2b keyed by the seed over
(sender, the sender's own message sequence number, receiver).  The outcome of one copy
therefore does not depend on how frames from different robots interleave on the
network: the same per-sender streams give the same deliveries, run after run.
"""

from __future__ import annotations

import hashlib

_SCALE = 100.0 / 2**64


def seed_key(seed: int) -> bytes:
    """The BLAKE2b key for a seed (any int, negative included)."""
    return seed.to_bytes(16, "big", signed=True)


def loss_draw(key: bytes, sender: str, seq: int, receiver: str) -> float:
    """A uniform number in [0, 100) for one copy; lost when it is >= the probability."""
    data = f"{sender}\x00{seq}\x00{receiver}".encode()
    digest = hashlib.blake2b(data, key=key, digest_size=8).digest()
    return int.from_bytes(digest, "big") * _SCALE
