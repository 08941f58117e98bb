"""Multicast groups (Chapter 11 §4.1): who is in which group, both ways round."""

from __future__ import annotations

from commserver.core.records import RobotRecord
from commserver.core.state import ModelState
from commserver.core.validate import check_name
from commserver.exceptions import LimitExceededError
from commserver.quoting import quote


class Groups:
    """Joining and leaving groups; a group exists while it has a member."""

    __slots__ = ("_state",)

    def __init__(self, state: ModelState) -> None:
        self._state = state

    def list_groups(self) -> dict[str, list[str]]:
        """Every group with its sorted members."""
        return {group: sorted(members) for group, members in sorted(self._state.groups.items())}

    def add_to_group(self, group: str, name: str) -> bool:
        """Add a robot to a group, creating it; False if it was already a member."""
        state = self._state
        check_name(group, "group", state.max_name_length)
        record = state.record(name)
        if group in record.groups:
            return False
        if len(record.groups) >= state.max_groups_per_robot:
            raise LimitExceededError(
                f"robot {quote(name)} is already in {state.max_groups_per_robot} groups",
                code="too_many_groups",
            )
        record.groups.add(group)
        state.groups.setdefault(group, set()).add(name)
        return True

    def remove_from_group(self, group: str, name: str) -> bool:
        """Remove a robot from a group (gone when empty); False if it was not a member."""
        record = self._state.record(name)
        if group not in record.groups:
            return False
        self.leave(record, group)
        return True

    def leave(self, record: RobotRecord, group: str) -> None:
        """Take a robot out of one group it is in."""
        record.groups.discard(group)
        members = self._state.groups[group]
        members.discard(record.name)
        if not members:
            del self._state.groups[group]

    def reset(self) -> None:
        """No group any more (the records' own group sets are cleared with them)."""
        self._state.groups.clear()
