"""The model's state: what every part of ``CommSystem`` reads, and nothing it does.

One object, handed to each part when it is built: the limits, the tick, the thesis's
system and pair parameters, the robot records, who is connected, groups, presets and
the global counters.  Everything here but the tick and ``stats`` is changed in place,
never replaced, so a part may hold on to it; ``stats`` is replaced by a reset (the
event hub tells a reset by the new object), so parts read it from here each time.
"""

from __future__ import annotations

from commserver.core.draws import seed_key
from commserver.core.geometry import Geometry
from commserver.core.records import PairParams, RobotRecord, SystemParams
from commserver.core.stats import Stats
from commserver.core.types import Kind
from commserver.core.validate import DEFAULT_MAX_NAME_LENGTH
from commserver.exceptions import UnknownRobotError

DEFAULT_QUEUE_LIMIT = 10_000
DEFAULT_MAX_GROUPS_PER_ROBOT = 64


class ModelState:
    """Everything the model knows; no I/O, no clock but the tick it is told."""

    __slots__ = (
        "connected",
        "geometry",
        "groups",
        "key",
        "max_groups_per_robot",
        "max_name_length",
        "max_robots",
        "pairs",
        "presets",
        "queue_limit",
        "robots",
        "seed",
        "stats",
        "system",
        "tick",
        "unable",
    )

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
        self.key = seed_key(seed)
        self.robots: dict[str, RobotRecord] = {}
        self.pairs: dict[tuple[str, str], PairParams] = {}
        self.groups: dict[str, set[str]] = {}
        self.connected: set[str] = set()
        self.presets: dict[str, RobotRecord] = {}  # parameters of names not registered yet
        # Robots that cannot receive a kind (receive link down or capability off): the
        # range-indexed broadcast examines these one by one so reasons match a full scan.
        self.unable: dict[Kind, set[str]] = {kind: set() for kind in Kind}

    def record(self, name: str) -> RobotRecord:
        """The record of a registered robot, or UnknownRobotError naming it."""
        record = self.robots.get(name)
        if record is None:
            raise UnknownRobotError(name)
        return record

    def refresh_unable(self, record: RobotRecord) -> None:
        """Recompute which kinds this robot cannot receive (presets wait for register)."""
        if record.name not in self.robots:
            return
        for kind, names in self.unable.items():
            if record.receive_link and record.can(kind.capability):
                names.discard(record.name)
            else:
                names.add(record.name)

    def forget_pairs(self, name: str) -> None:
        """Drop every pair parameter naming a robot (the others keep their order)."""
        for key in [key for key in self.pairs if name in key]:
            del self.pairs[key]

    def config(self) -> dict[str, object]:
        """The model's own settings: the seed of every draw and its limits."""
        return {
            "seed": self.seed,
            "queue_limit": self.queue_limit,
            "max_robots": self.max_robots,
            "max_groups_per_robot": self.max_groups_per_robot,
            "max_name_length": self.max_name_length,
        }

    def snapshot_stats(self) -> dict[str, object]:
        """The stats operation: tick, robot counts, messages and copies counters."""
        return {
            "tick": self.tick,
            "robots": len(self.robots),
            "connected": len(self.connected),
            "messages": self.stats.messages_snapshot(),
            "copies": self.stats.copies_snapshot(),
            "geometry": {
                "unregistered_names": self.geometry.unregistered,
                "dropped_unregistered": self.geometry.dropped,
            },
        }
