"""The model's state and the helpers every operation shares."""

from __future__ import annotations

from collections.abc import Callable

from commserver.core.draw import seed_key
from commserver.core.geometry import Geometry
from commserver.core.records import PairParams, RobotRecord, SystemParams
from commserver.core.stats import Stats
from commserver.core.types import Copy, Kind, Reason
from commserver.core.validate import DEFAULT_MAX_NAME_LENGTH
from commserver.exceptions import UnknownRobotError

DEFAULT_QUEUE_LIMIT = 10_000
DEFAULT_MAX_GROUPS_PER_ROBOT = 64


class ModelState:
    """Everything the model knows; no I/O, no clock but the tick it is told."""

    def __init__(
        self,
        seed: int = 0,
        *,
        queue_limit: int = DEFAULT_QUEUE_LIMIT,
        max_robots: int | None = None,
        max_groups_per_robot: int = DEFAULT_MAX_GROUPS_PER_ROBOT,
        max_name_length: int = DEFAULT_MAX_NAME_LENGTH,
        grid_cell_size: float = 10.0,
    ) -> None:
        self.seed = seed
        self.queue_limit = queue_limit
        self.max_robots = max_robots
        self.max_groups_per_robot = max_groups_per_robot
        self.max_name_length = max_name_length
        self.tick = 0
        self.system = SystemParams()
        self.stats = Stats()
        self.geometry = Geometry(grid_cell_size)
        self._key = seed_key(seed)
        self._robots: dict[str, RobotRecord] = {}
        self._pairs: dict[tuple[str, str], PairParams] = {}
        self._groups: dict[str, set[str]] = {}
        self._connected: set[str] = set()
        self._presets: dict[str, RobotRecord] = {}  # parameters of names not registered yet
        # Robots that cannot receive a kind (receive link down or capability off): the
        # range-indexed broadcast examines these one by one so reasons match a full scan.
        self._unable: dict[Kind, set[str]] = {kind: set() for kind in Kind}

    def _record(self, name: str) -> RobotRecord:
        """The record of a registered robot, or UnknownRobotError naming it."""
        record = self._robots.get(name)
        if record is None:
            raise UnknownRobotError(name)
        return record

    def _refresh_unable(self, record: RobotRecord) -> None:
        """Recompute which kinds this robot cannot receive (presets wait for register)."""
        if record.name not in self._robots:
            return
        for kind, names in self._unable.items():
            if record.receive_link and record.can(kind.capability):
                names.discard(record.name)
            else:
                names.add(record.name)

    def _change_capabilities(self, record: RobotRecord, comm_type: int) -> None:
        """Set a robot's capabilities; copies of a kind it lost, sent or held, go.

        Neither sending nor receiving a kind survives losing it (OCL BroadcastAbility1/2,
        P2PAbility1/2, and their multicast twins).
        """
        lost = [
            kind for kind in Kind if record.can(kind.capability) and not comm_type & kind.capability
        ]
        record.comm_type = comm_type
        self._refresh_unable(record)
        if lost:
            name = record.name
            self._purge(
                lambda c: c.kind in lost and name in (c.sender, c.receiver), Reason.NO_CAPABILITY
            )

    def _purge(self, predicate: Callable[[Copy], bool], reason: Reason) -> int:
        """Drop every pending copy the predicate selects, counted under ``reason``.

        The thesis re-checks links and capabilities when a copy is handed out; we
        apply that check at the moment a link or capability goes off instead, so the
        OCL invariants (allLinkShutdown, sendAbility, receiveAbility, *Ability1/2)
        hold of the queues at every instant, not only at delivery time.
        """
        removed = sum(record.queue.remove_if(predicate) for record in self._robots.values())
        self.stats.drop(reason, removed, was_pending=True)
        return removed

    def _purge_queue(self, record: RobotRecord, reason: Reason) -> int:
        """Drop every copy waiting for one robot."""
        removed = record.queue.remove_if(lambda _copy: True)
        self.stats.drop(reason, removed, was_pending=True)
        return removed
