"""draws.Keyed in C (_draws.c): the same numbers as draws.PureKeyed, bit for bit."""

from collections.abc import Sequence
from typing import SupportsInt

class Keyed:
    """A key's BLAKE2b draws, the state after the key block computed once."""

    def __init__(self, key: bytes) -> None: ...
    def unit(self, data: bytes) -> float:
        """The uniform in [0, 1) of one draw's key bytes."""
    def pair(self, head: bytes) -> tuple[float, float]:
        """``(unit(head + b"0"), unit(head + b"1"))``."""
    def copy_pairs(
        self, stream: SupportsInt, sender: str, seq: int, receivers: Sequence[str]
    ) -> list[float]:
        """Draws 0 and 1 of copy 0 in ``stream`` for each receiver, flat."""
