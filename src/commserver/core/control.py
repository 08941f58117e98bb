"""The control panel's operations: the seed's CommunicationsSystem setters and getters.

Robot-level operations on an unknown robot raise UnknownRobotError; out-of-range values
raise InvalidArgumentError; either way nothing changes.
"""

from __future__ import annotations

from commserver.core.records import PairParams, RobotRecord, pair_key
from commserver.core.state import ModelState
from commserver.core.types import Kind, Reason
from commserver.core.validate import check_delay, check_name, check_probability, check_range
from commserver.exceptions import InvalidArgumentError, LimitExceededError
from commserver.quoting import quote


class ControlOps(ModelState):
    """System, robot, pair and group parameters (SRS 3.2.17-3.2.20, User Manual 4.2)."""

    # --- system parameters (User Manual table 4) ---------------------------------
    def startup_all_links(self) -> None:
        """Enable the system link (SRS 3.2.17, T-006)."""
        self.system.link_enabled = True

    def shutdown_all_links(self) -> None:
        """Disable the system link; pending copies go (SRS 3.2.17, OCL allLinkShutdown)."""
        self.system.link_enabled = False
        self._purge(lambda _copy: True, Reason.SYSTEM_LINK_DOWN)

    def set_range(self, range: float | None) -> None:
        """Set the system range, None for unlimited (SRS 3.2.19, T-008)."""
        self.system.range = check_range(range)

    def set_delay(self, delay: int) -> None:
        """Set the system delay in ticks (SRS 3.2.18, T-009)."""
        self.system.delay = check_delay(delay)

    def set_delivery_prob(self, prob: float | None) -> None:
        """Set the system delivery probability 0-100, None to unset (SRS 3.2.20, T-010)."""
        self.system.delivery_prob = check_probability(prob)

    def get_system(self) -> dict[str, object]:
        """The system parameters and the current tick."""
        s = self.system
        return {
            "link_enabled": s.link_enabled,
            "range": s.range,
            "delay": s.delay,
            "delivery_prob": s.delivery_prob,
            "tick": self.tick,
        }

    # --- a robot's links and capabilities (SRS 3.2.2, 3.2.17) --------------------
    def startup_send_link(self, name: str) -> None:
        """Enable a robot's send link (T-011)."""
        self._record(name).send_link = True

    def shutdown_send_link(self, name: str) -> None:
        """Disable a robot's send link; its copies in flight go (T-012, OCL sendAbility)."""
        self._record(name).send_link = False
        self._purge(lambda c: c.sender == name, Reason.SEND_LINK_DOWN)

    def startup_receive_link(self, name: str) -> None:
        """Enable a robot's receive link (T-013)."""
        record = self._record(name)
        record.receive_link = True
        self._refresh_unable(record)

    def shutdown_receive_link(self, name: str) -> None:
        """Disable a robot's receive link; its queue empties (T-014, OCL receiveAbility)."""
        record = self._record(name)
        record.receive_link = False
        self._refresh_unable(record)
        self._purge_queue(record, Reason.RECEIVE_LINK_DOWN)

    def enable_broadcast(self, name: str) -> None:
        """Give a robot the broadcast capability (T-015)."""
        self._set_capability(name, Kind.BROADCAST, True)

    def disable_broadcast(self, name: str) -> None:
        """Take the broadcast capability away (T-016, OCL BroadcastAbility1/2)."""
        self._set_capability(name, Kind.BROADCAST, False)

    def enable_p2p(self, name: str) -> None:
        """Give a robot the point-to-point capability (T-017)."""
        self._set_capability(name, Kind.P2P, True)

    def disable_p2p(self, name: str) -> None:
        """Take the point-to-point capability away (T-018, OCL P2PAbility1/2)."""
        self._set_capability(name, Kind.P2P, False)

    def enable_multicast(self, name: str) -> None:
        """Give a robot the multicast capability (Chapter 11 §4.1)."""
        self._set_capability(name, Kind.MULTICAST, True)

    def disable_multicast(self, name: str) -> None:
        """Take the multicast capability away (Chapter 11 §4.1)."""
        self._set_capability(name, Kind.MULTICAST, False)

    def _set_capability(self, name: str, kind: Kind, enabled: bool) -> None:
        record = self._record(name)
        bit = kind.capability
        self._change_capabilities(
            record, record.comm_type | bit if enabled else record.comm_type & ~bit
        )

    def set_robot_range(self, name: str, range: float | None) -> None:
        """Set a robot's own range, None for unlimited (SRS 3.2.19, T-019)."""
        self._record(name).range = check_range(range)

    def get_robot_range(self, name: str) -> float | None:
        """A robot's own range (None = unlimited)."""
        return self._record(name).range

    # --- pair parameters, symmetric (User Manual table 5) ------------------------
    def set_robot_delay(self, robot1: str, robot2: str, delay: int | None) -> None:
        """Set the delay of a robot pair, both ways (SRS 3.2.18, T-020)."""
        value = None if delay is None else check_delay(delay)
        self._pair(robot1, robot2).delay = value

    def get_robot_delay(self, robot1: str, robot2: str) -> int | None:
        """The delay of a robot pair (None = unset)."""
        return self._pair(robot1, robot2).delay

    def set_robot_delivery_prob(self, robot1: str, robot2: str, prob: float | None) -> None:
        """Set the delivery probability of a robot pair, both ways (SRS 3.2.20, T-021)."""
        value = check_probability(prob)
        self._pair(robot1, robot2).delivery_prob = value

    def get_robot_delivery_prob(self, robot1: str, robot2: str) -> float | None:
        """The delivery probability of a robot pair (None = unset)."""
        return self._pair(robot1, robot2).delivery_prob

    def _pair(self, robot1: str, robot2: str) -> PairParams:
        self._record(robot1)
        self._record(robot2)
        if robot1 == robot2:
            raise InvalidArgumentError("robot2", "must name a robot other than robot1")
        return self._pairs.setdefault(pair_key(robot1, robot2), PairParams())

    # --- robots ------------------------------------------------------------------
    def is_robot_exist(self, name: str) -> bool:
        """True when a robot of this name is registered (the seed's isRobotExist)."""
        return name in self._robots

    def list_robots(self) -> list[str]:
        """The names of every registered robot, sorted."""
        return sorted(self._robots)

    def get_robot(self, name: str) -> dict[str, object]:
        """One robot's full record."""
        return self._record(name).snapshot()

    def remove_robot(self, name: str) -> None:
        """Forget a robot: copies it holds or sent that are in flight go, as ``removed``.

        Its sent copies go too, so that a new robot registered under the same name
        never inherits copies its capabilities would forbid (OCL *Ability1, sendAbility).
        """
        record = self._record(name)
        self._purge(lambda c: name in (c.sender, c.receiver), Reason.REMOVED)
        for group in list(record.groups):
            self._leave(record, group)
        for names in self._unable.values():
            names.discard(name)
        self._connected.discard(name)
        self._pairs = {k: v for k, v in self._pairs.items() if name not in k}
        self.geometry.forget(name)  # where a forgotten robot was is forgotten too
        del self._robots[name]

    # --- multicast groups (Chapter 11 §4.1) --------------------------------------
    def list_groups(self) -> dict[str, list[str]]:
        """Every group with its sorted members."""
        return {group: sorted(members) for group, members in sorted(self._groups.items())}

    def add_to_group(self, group: str, name: str) -> bool:
        """Add a robot to a group, creating it; False if it was already a member."""
        check_name(group, "group", self.max_name_length)
        record = self._record(name)
        if group in record.groups:
            return False
        if len(record.groups) >= self.max_groups_per_robot:
            raise LimitExceededError(
                f"robot {quote(name)} is already in {self.max_groups_per_robot} groups",
                code="too_many_groups",
            )
        record.groups.add(group)
        self._groups.setdefault(group, set()).add(name)
        return True

    def remove_from_group(self, group: str, name: str) -> bool:
        """Remove a robot from a group (gone when empty); False if it was not a member."""
        record = self._record(name)
        if group not in record.groups:
            return False
        self._leave(record, group)
        return True

    def _leave(self, record: RobotRecord, group: str) -> None:
        record.groups.discard(group)
        members = self._groups[group]
        members.discard(record.name)
        if not members:
            del self._groups[group]
