"""Obstruction pushed by the environment: per directed link ``blocked`` or extra loss.

The environment's ``tick``/``update`` frames carry rows ``{a, b, blocked, extra_loss_db,
directed}``; a row replaces what was held for a->b (and b->a unless directed); a row with
neither blocked nor loss clears it.  A blocked link drops every copy as ``blocked``
(before range, like a wall ARGoS's range-and-bearing cannot see through); extra loss
enters the received power of path loss.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import NamedTuple

from commserver.core.params import Real
from commserver.core.validate import check_name
from commserver.exceptions import InvalidArgumentError
from commserver.quoting import clip, quote

ROW_KEYS = ("a", "b", "blocked", "extra_loss_db", "directed")
EXTRA_LOSS_DB = Real(0, 1000)  # an obstruction's extra loss in dB (1000: nothing gets by)
MAX_LINKS = 100_000  # obstructed directed links held at once: bounds what an environment
# (buggy or not) can make the server keep


class Obstruction(NamedTuple):
    """What stands between a sender and a receiver."""

    blocked: bool
    extra_loss_db: float


Row = tuple[str, str, Obstruction, bool]  # a, b, what, directed


class Obstructions:
    """The environment's obstruction per directed link."""

    def __init__(self) -> None:
        self.links: dict[tuple[str, str], Obstruction] = {}
        self._blocked = 0  # how many links are blocked (the range index's guard)

    def get(self, sender: str, receiver: str) -> Obstruction | None:
        """What obstructs sender -> receiver, if anything."""
        return self.links.get((sender, receiver))

    def any_blocked(self) -> bool:
        """True when some link is blocked."""
        return self._blocked > 0

    def check_room(self, rows: list[Row]) -> None:
        """Refuse rows that could take the store past MAX_LINKS (nothing applies)."""
        new = {
            k for a, b, _w, directed in rows for k in ([(a, b)] if directed else [(a, b), (b, a)])
        }
        if len(self.links) + len(new - self.links.keys()) > MAX_LINKS:
            raise InvalidArgumentError(
                "obstructions",
                f"at most {MAX_LINKS} directed links may be obstructed at once; clear some first",
            )

    def apply(self, rows: Iterable[Row]) -> None:
        """Apply checked rows in order."""
        for a, b, what, directed in rows:
            for key in [(a, b)] if directed else [(a, b), (b, a)]:
                old = self.links.pop(key, None)
                self._blocked -= bool(old and old.blocked)
                if what.blocked or what.extra_loss_db:
                    self.links[key] = what
                    self._blocked += what.blocked

    def forget(self, name: str) -> None:
        """Drop every row naming a removed robot."""
        self.links = {k: v for k, v in self.links.items() if name not in k}
        self._blocked = sum(v.blocked for v in self.links.values())


def check_row(row: object, index: int, max_name_length: int) -> Row:
    """One obstruction row, every field checked and named."""
    where = f"obstructions[{index}]"
    if not isinstance(row, Mapping):
        raise InvalidArgumentError(
            where, f"must be an object with a, b and blocked or extra_loss_db, not {quote(row)}"
        )
    unknown = sorted(map(str, set(row) - set(ROW_KEYS)))
    if unknown:
        raise InvalidArgumentError(
            f"{where}.{clip(str(unknown[0]))}", f"is not a field; rows take {', '.join(ROW_KEYS)}"
        )
    a = check_name(row.get("a"), f"{where}.a", max_name_length)
    b = check_name(row.get("b"), f"{where}.b", max_name_length)
    if a == b:
        raise InvalidArgumentError(f"{where}.b", "must name a robot other than a")
    blocked, directed = row.get("blocked", False), row.get("directed", False)
    for name, flag in (("blocked", blocked), ("directed", directed)):
        if not isinstance(flag, bool):
            raise InvalidArgumentError(
                f"{where}.{name}", f"must be true or false, not {quote(flag)}"
            )
    loss = EXTRA_LOSS_DB(row.get("extra_loss_db", 0.0), f"{where}.extra_loss_db")
    assert isinstance(loss, float)
    return a, b, Obstruction(bool(blocked), loss), bool(directed)
