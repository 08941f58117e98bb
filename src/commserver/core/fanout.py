"""Candidates for a message: who is examined, and (with the spatial index) who is not.

p2p examines its one receiver; multicast the group's members; broadcast every other
robot, or, when a range applies and the world is big, only those the grid index finds
in range plus everyone unable to receive (so each reason matches a full scan).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from commserver.core.geometry import Geometry
from commserver.core.records import RobotRecord
from commserver.core.types import Kind, Message

# Below this many robots a range-limited broadcast scans everyone: the index costs more.
INDEX_THRESHOLD = 64


def multicast_receivers(groups: Mapping[str, set[str]], message: Message) -> list[str]:
    """A multicast's receivers: the group's members but the sender, sorted by name."""
    sender = message.sender
    return [n for n in sorted(groups.get(message.to, ())) if n != sender]


def candidates(
    robots: Mapping[str, RobotRecord],
    groups: Mapping[str, set[str]],
    geometry: Geometry,
    unable: set[str],
    message: Message,
    range_limit: float | None,
    *,
    index: bool = True,
) -> tuple[Iterable[str], int | None]:
    """Broadcast and multicast receivers to examine, and how many others the index
    found out of range (None for a full scan: nobody was skipped)."""
    if message.kind is Kind.MULTICAST:
        return multicast_receivers(groups, message), None
    sender = message.sender
    others = len(robots) - 1
    if not index or range_limit is None or others < INDEX_THRESHOLD:
        return [n for n in robots if n != sender], None
    in_range = {n for n in geometry.within(sender, range_limit) if n in robots}
    examined = (in_range | unable) - {sender}
    return examined, others - len(examined)
