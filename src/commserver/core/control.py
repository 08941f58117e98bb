"""The control panel's operations: the seed's CommunicationsSystem setters and getters.

Robot-level operations on an unknown robot raise UnknownRobotError; out-of-range values
raise InvalidArgumentError; either way nothing changes.
"""

from __future__ import annotations

from dataclasses import replace

from commserver.core.records import PairParams, RobotRecord, SystemParams, pair_key
from commserver.core.state import ModelState
from commserver.core.stats import Stats
from commserver.core.types import Kind, Reason
from commserver.core.validate import check_delay, check_name, check_probability, check_range
from commserver.exceptions import CapacityError, InvalidArgumentError, LimitExceededError
from commserver.quoting import quote

UNSET_PAIR = PairParams()  # never mutated: setters store a replaced copy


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
        """Set the system range, None for not set (SRS 3.2.19, T-008; ranges add up)."""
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
        self._settable(name).send_link = True

    def shutdown_send_link(self, name: str) -> None:
        """Disable a robot's send link; its copies in flight go (T-012, OCL sendAbility)."""
        self._settable(name).send_link = False
        self._purge(lambda c: c.sender == name, Reason.SEND_LINK_DOWN)

    def startup_receive_link(self, name: str) -> None:
        """Enable a robot's receive link (T-013)."""
        record = self._settable(name)
        record.receive_link = True
        self._refresh_unable(record)

    def shutdown_receive_link(self, name: str) -> None:
        """Disable a robot's receive link; its queue empties (T-014, OCL receiveAbility)."""
        record = self._settable(name)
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
        """Set a robot's own range, None for not set (SRS 3.2.19, T-019; ranges add up)."""
        self._settable(name).range = check_range(range)

    def _settable(self, name: str) -> RobotRecord:
        """The record a robot parameter is set on: the registered robot's, or for a name
        not registered yet a preset that its registration takes over (so a scenario can
        be set up before the robots connect)."""
        record = self._robots.get(name) or self._presets.get(name)
        if record is not None:
            return record
        check_name(name, "name", self.max_name_length)
        if self.max_robots is not None and len(self._presets) >= self.max_robots:
            raise CapacityError(f"the server holds {self.max_robots} presets already")
        record = self._presets[name] = RobotRecord(name, 0)
        return record

    # --- pair parameters, symmetric (User Manual table 5) ------------------------
    def set_robot_delay(self, robot1: str, robot2: str, delay: int | None) -> None:
        """Set the delay of a robot pair, both ways (SRS 3.2.18, T-020)."""
        value = None if delay is None else check_delay(delay)
        self._set_pair(robot1, robot2, replace(self._pair(robot1, robot2), delay=value))

    def get_robot_delay(self, robot1: str, robot2: str) -> int | None:
        """The delay of a robot pair (None = unset); changes nothing."""
        return self._pair(robot1, robot2).delay

    def set_robot_delivery_prob(self, robot1: str, robot2: str, prob: float | None) -> None:
        """Set the delivery probability of a robot pair, both ways (SRS 3.2.20, T-021)."""
        value = check_probability(prob)
        pair = replace(self._pair(robot1, robot2), delivery_prob=value)
        self._set_pair(robot1, robot2, pair)

    def get_robot_delivery_prob(self, robot1: str, robot2: str) -> float | None:
        """The delivery probability of a robot pair (None = unset); changes nothing."""
        return self._pair(robot1, robot2).delivery_prob

    def list_pairs(self) -> list[dict[str, object]]:
        """Every pair with a parameter set, sorted by its two names."""
        return [
            {"robot1": a, "robot2": b, "delay": p.delay, "delivery_prob": p.delivery_prob}
            for (a, b), p in sorted(self._pairs.items())
        ]

    def _pair(self, robot1: str, robot2: str) -> PairParams:
        """A pair's parameters, read only: an unset pair is not stored (so a read
        changes nothing and sends keep their no-pairs fast path).  Either robot may be
        one that has not registered yet."""
        check_name(robot1, "robot1", self.max_name_length)
        check_name(robot2, "robot2", self.max_name_length)
        if robot1 == robot2:
            raise InvalidArgumentError("robot2", "must name a robot other than robot1")
        return self._pairs.get(pair_key(robot1, robot2), UNSET_PAIR)

    def _set_pair(self, robot1: str, robot2: str, pair: PairParams) -> None:
        key = pair_key(robot1, robot2)
        if pair == UNSET_PAIR:
            self._pairs.pop(key, None)  # both unset again: as if never set
        else:
            self._pairs[key] = pair

    # --- robots ------------------------------------------------------------------
    def is_robot_exist(self, name: str) -> bool:
        """True when a robot of this name is registered (the seed's isRobotExist)."""
        return name in self._robots

    def list_robots(self) -> list[str]:
        """The names of every registered robot, sorted."""
        return sorted(self._robots)

    def get_robot(self, name: str) -> dict[str, object]:
        """One robot's full record; for a name not registered yet but given parameters,
        its preset (``registered`` false, ``comm_type`` 0 until its hello)."""
        preset = self._presets.get(name)
        if preset is not None and name not in self._robots:
            return preset.snapshot(False, registered=False)
        return self._record(name).snapshot(name in self._connected)

    def remove_robot(self, name: str) -> None:
        """Forget a robot: copies it holds or sent that are in flight go, as ``removed``.

        Its sent copies go too, so that a new robot registered under the same name
        never inherits copies its capabilities would forbid (OCL *Ability1, sendAbility).
        A name's preset (and pair settings) go the same way.
        """
        if name not in self._robots and self._presets.pop(name, None) is not None:
            self._pairs = {k: v for k, v in self._pairs.items() if name not in k}
            return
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

    def reset(self, remove_robots: bool = False) -> list[str]:
        """Parameters, pairs, presets, groups and counters back to their defaults.

        Pending copies go uncounted (the counters restart at zero, so both identities
        hold), and each robot's message numbers restart, so the loss draws after a
        reset are those of a fresh server with the same seed.  Robots keep their
        registration and comm_type, or are all forgotten with ``remove_robots``; the
        tick and the geometry stay (the environment owns them).  Returns the robots
        removed.
        """
        removed = list(self._robots) if remove_robots else []
        for name in removed:
            self.remove_robot(name)
        self.system = SystemParams()
        self._pairs, self._presets, self._groups = {}, {}, {}
        for record in self._robots.values():
            record.queue.remove_if(lambda _copy: True)
            record.send_link = record.receive_link = True
            record.range, record.next_seq, record.sent, record.received = None, 0, 0, 0
            record.groups.clear()
            self._refresh_unable(record)
        self.stats = Stats()
        return removed

    def get_config(self) -> dict[str, object]:
        """The model's own settings: the seed of every draw and its limits."""
        return {
            "seed": self.seed,
            "queue_limit": self.queue_limit,
            "max_robots": self.max_robots,
            "max_groups_per_robot": self.max_groups_per_robot,
            "max_name_length": self.max_name_length,
        }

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
