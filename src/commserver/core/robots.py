"""The robot registry: records, who is connected, presets, links and capabilities.

Registration and resumption (SRS 3.2.1-3.2.2, OCL UniqueName), a robot's links and
capabilities (SRS 3.2.2, 3.2.17) and its own range.  Robot-level operations on an
unknown robot raise UnknownRobotError; out-of-range values raise InvalidArgumentError;
either way nothing changes.  Taking a link or capability away purges the copies it
forbids at once (``Ledger.purge``).
"""

from __future__ import annotations

from commserver.core.groups import Groups
from commserver.core.ledger import Ledger
from commserver.core.records import RobotRecord
from commserver.core.state import ModelState
from commserver.core.types import Kind, Reason
from commserver.core.validate import check_comm_type, check_name, check_range
from commserver.exceptions import CapacityError, NameInUseError


class Robots:
    """Who is registered and connected, and each robot's links and capabilities."""

    __slots__ = ("_groups", "_ledger", "_state")

    def __init__(self, state: ModelState, ledger: Ledger, groups: Groups) -> None:
        self._state = state
        self._ledger = ledger
        self._groups = groups

    # --- registration and connection -----------------------------------------------
    def register(self, name: str, comm_type: int) -> bool:
        """Register a robot (SRS 3.2.1-3.2.2, OCL UniqueName); True when it resumed.

        A name whose robot is disconnected resumes its record (parameters, queue,
        groups) and takes the new comm_type; a name held by a connected robot is refused.
        """
        state = self._state
        check_name(name, "name", state.max_name_length)
        capability = check_comm_type(comm_type)
        record = state.robots.get(name)
        if record is not None and name in state.connected:
            raise NameInUseError(name)
        resumed = record is not None
        if record is None:
            if state.max_robots is not None and len(state.robots) >= state.max_robots:
                raise CapacityError(f"the server holds {state.max_robots} robots already")
            preset = state.presets.pop(name, None)  # parameters set before it connected
            record = state.robots[name] = preset or RobotRecord(name, capability)
            state.geometry.registered(name)
        self.change_capabilities(record, capability)
        state.connected.add(name)
        return resumed

    def disconnect(self, name: str) -> None:
        """Mark a robot's connection gone; its record and queue stay for a resume."""
        self._state.record(name)
        self._state.connected.discard(name)

    def is_connected(self, name: str) -> bool:
        """True while a registered robot's connection is live: the one place this is kept."""
        return name in self._state.connected

    def is_robot_exist(self, name: str) -> bool:
        """True when a robot of this name is registered (the seed's isRobotExist)."""
        return name in self._state.robots

    def list_robots(self) -> list[str]:
        """The names of every registered robot, sorted."""
        return sorted(self._state.robots)

    def get_robot(self, name: str) -> dict[str, object]:
        """One robot's full record; for a name not registered yet but given parameters,
        its preset (``registered`` false, ``comm_type`` 0 until its hello)."""
        state = self._state
        preset = state.presets.get(name)
        if preset is not None and name not in state.robots:
            return preset.snapshot(False, registered=False)
        return state.record(name).snapshot(name in state.connected)

    def remove(self, name: str) -> None:
        """Forget a robot: copies it holds or sent that are in flight go, as ``removed``.

        Its sent copies go too, so that a new robot registered under the same name
        never inherits copies its capabilities would forbid (OCL *Ability1, sendAbility).
        A name's preset (and pair settings) go the same way.
        """
        state = self._state
        if name not in state.robots and state.presets.pop(name, None) is not None:
            state.forget_pairs(name)
            return
        record = state.record(name)
        self._ledger.purge(lambda c: name in (c.sender, c.receiver), Reason.REMOVED)
        for group in list(record.groups):
            self._groups.leave(record, group)
        for names in state.unable.values():
            names.discard(name)
        state.connected.discard(name)
        state.forget_pairs(name)
        state.geometry.forget(name)  # where a forgotten robot was is forgotten too
        del state.robots[name]

    def reset(self) -> None:
        """Every record as registered: queue empty (uncounted), links up, no range, no
        group, message numbers from 0; presets gone."""
        state = self._state
        state.presets.clear()
        for record in state.robots.values():
            record.queue.remove_if(lambda _copy: True)
            record.send_link = record.receive_link = True
            record.range, record.next_seq, record.sent, record.received = None, 0, 0, 0
            record.groups.clear()
            state.refresh_unable(record)

    # --- a robot's links and capabilities (SRS 3.2.2, 3.2.17) --------------------
    def startup_send_link(self, name: str) -> None:
        """Enable a robot's send link (T-011)."""
        self._settable(name).send_link = True

    def shutdown_send_link(self, name: str) -> None:
        """Disable a robot's send link; its copies in flight go (T-012, OCL sendAbility)."""
        self._settable(name).send_link = False
        self._ledger.purge(lambda c: c.sender == name, Reason.SEND_LINK_DOWN)

    def startup_receive_link(self, name: str) -> None:
        """Enable a robot's receive link (T-013)."""
        record = self._settable(name)
        record.receive_link = True
        self._state.refresh_unable(record)

    def shutdown_receive_link(self, name: str) -> None:
        """Disable a robot's receive link; its queue empties (T-014, OCL receiveAbility)."""
        record = self._settable(name)
        record.receive_link = False
        self._state.refresh_unable(record)
        self._ledger.purge_queue(record, Reason.RECEIVE_LINK_DOWN)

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
        record = self._state.record(name)
        bit = kind.capability
        self.change_capabilities(
            record, record.comm_type | bit if enabled else record.comm_type & ~bit
        )

    def change_capabilities(self, record: RobotRecord, comm_type: int) -> None:
        """Set a robot's capabilities; copies of a kind it lost, sent or held, go.

        Neither sending nor receiving a kind survives losing it (OCL BroadcastAbility1/2,
        P2PAbility1/2, and their multicast twins).
        """
        lost = [
            kind for kind in Kind if record.can(kind.capability) and not comm_type & kind.capability
        ]
        record.comm_type = comm_type
        self._state.refresh_unable(record)
        if lost:
            name = record.name
            self._ledger.purge(
                lambda c: c.kind in lost and name in (c.sender, c.receiver), Reason.NO_CAPABILITY
            )

    def set_robot_range(self, name: str, range: float | None) -> None:
        """Set a robot's own range, None for not set (SRS 3.2.19, T-019; ranges add up)."""
        self._settable(name).range = check_range(range)

    def _settable(self, name: str) -> RobotRecord:
        """The record a robot parameter is set on: the registered robot's, or for a name
        not registered yet a preset that its registration takes over (so a scenario can
        be set up before the robots connect)."""
        state = self._state
        record = state.robots.get(name) or state.presets.get(name)
        if record is not None:
            return record
        check_name(name, "name", state.max_name_length)
        if state.max_robots is not None and len(state.presets) >= state.max_robots:
            raise CapacityError(f"the server holds {state.max_robots} presets already")
        record = state.presets[name] = RobotRecord(name, 0)
        return record
