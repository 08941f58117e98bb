"""``commserver trace show FILE``: print records, one a line, filtered.

Filters combine (all must hold): ``--robot NAME`` (any record naming it, as sender,
receiver or robot), ``--link A,B`` (sender A, receiver B), ``--from``/``--to`` (tick
range, inclusive), ``--reason`` (a drop or rejection reason), ``--type``.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any

Record = dict[str, Any]
ROBOT_FIELDS = ("name", "sender", "receiver", "to")


@dataclass(frozen=True, slots=True)
class Filter:
    """Which records to show; None means any."""

    robot: str | None = None
    link: tuple[str, str] | None = None
    first: int | None = None
    last: int | None = None
    reason: str | None = None
    types: frozenset[str] | None = None

    def keeps(self, r: Record, tick: int) -> bool:
        """True when the record passes every filter (``tick``: the clock at the record)."""
        if self.types is not None and r["type"] not in self.types:
            return False
        if self.robot is not None and self.robot not in (r.get(f) for f in ROBOT_FIELDS):
            return False
        if self.link is not None and (r.get("sender"), r.get("receiver")) != self.link:
            return False
        if self.reason is not None and r.get("reason") != self.reason:
            return False
        if self.first is not None and tick < self.first:
            return False
        return self.last is None or tick <= self.last


def shown(records: Iterable[Record], keep: Filter) -> Iterator[str]:
    """The lines to print: each kept record as compact JSON (bytes as hex)."""
    tick = 0
    for record in records:
        tick = record.get("tick", tick) if record["type"] != "header" else 0
        if keep.keeps(record, tick):
            yield json.dumps(record, default=_plain, separators=(", ", ": "))


def _plain(value: object) -> object:
    if isinstance(value, bytes | bytearray | memoryview):
        return bytes(value).hex()
    return str(value)
