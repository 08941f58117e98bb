"""CommSystem: the seed's CommunicationsSystem as a pure, deterministic model.

Calls in, outcomes out: register robots, send messages, advance the clock, take the
copies that are due.  The rules are the thesis's (SRS 3.2, OCL Chapter 6, User Manual
4.2).  CommSystem is a facade over its parts, each readable alone, built once in
``__init__`` and handed only what it needs (no part imports a module above it):

state.py          ModelState: limits, tick, records, pairs, groups, counters (data only)
ledger.py         Ledger: drops, purges and deliveries counted; link counters, outcomes
rules.py          ThesisRules: the sender checks; effective range, delay, probability
robots.py         Robots: the registry; links, capabilities, presets
groups.py         Groups: multicast groups
thesis_params.py  ThesisParams: system and pair parameters
radio_path.py     RadioPath: the per-copy path through radio v2's stages
radio_ops.py      RadioOps: radio parameters, obstruction, link stats, sinks, metadata
medium_path.py    MediumPath: transmit queues, air time, contention, expiry
medium_ops.py     MediumOps: medium parameters and the whole ``[radio]`` profile
traffic.py        Traffic: ``send`` (sender checks first) and handing out due copies
clock.py          Clock: ``advance`` and who has copies due
positions.py      Positions: the environment's distances, positions, obstruction rows

Each public operation delegates to one part, but ``remove_robot`` and ``reset``, which
every part takes part in.  The per-delivery operations (``send``, ``peek_due``,
``take_due``, ...) are the part's own bound methods on the instance, so delegation
costs the hot path no call; a subclass that overrides one (the trace recorder) keeps
its override.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from commserver.core.clock import Clock
from commserver.core.geometry import Geometry
from commserver.core.groups import Groups
from commserver.core.ledger import Ledger
from commserver.core.linkstats import LinkStats
from commserver.core.medium import Medium
from commserver.core.medium_ops import MediumOps
from commserver.core.medium_path import MediumPath
from commserver.core.outcomes import OutcomeFeed, Sink
from commserver.core.params import Scope, Value
from commserver.core.pipeline import Pipeline
from commserver.core.positions import Positions
from commserver.core.radio.obstruction import Row
from commserver.core.radio_ops import RadioOps
from commserver.core.radio_path import RadioPath
from commserver.core.records import RobotRecord, SystemParams
from commserver.core.robots import Robots
from commserver.core.rules import ThesisRules
from commserver.core.state import ModelState
from commserver.core.stats import Stats
from commserver.core.thesis_params import ThesisParams
from commserver.core.traffic import Traffic
from commserver.core.types import Copy, Kind, Reason, SendResult

# The operations made per delivery, and the part each is bound from (module docstring).
HOT = {
    "send": "_traffic",
    "peek_due": "_traffic",
    "take_due": "_traffic",
    "has_due": "_traffic",
    "is_connected": "_registry",
    "is_robot_exist": "_registry",
}


@dataclass(frozen=True)
class Parts:
    """The classes CommSystem builds its rule-holding parts from (a test swaps one for
    a mutant with one rule broken: ``tests/core/test_mutants.py``)."""

    traffic: type[Traffic] = Traffic
    medium_path: type[MediumPath] = MediumPath
    thesis_params: type[ThesisParams] = ThesisParams


class CommSystem:
    """The whole communication model; see the module docstring."""

    def __init__(self, seed: int = 0, *, parts: Parts | None = None, **limits: Any) -> None:
        parts = parts or Parts()
        state = self._state = ModelState(seed, **limits)
        self.seed, self.queue_limit = state.seed, state.queue_limit
        self.max_robots, self.max_name_length = state.max_robots, state.max_name_length
        self.max_groups_per_robot = state.max_groups_per_robot
        self.geometry: Geometry = state.geometry
        self.medium = Medium()  # part 2: bandwidth, rx capacity, contention, expiry
        ledger = self._ledger = Ledger(state)
        self.outcomes: OutcomeFeed = ledger.outcomes
        rules = self._rules = ThesisRules(state)
        self._groups = Groups(state)
        self._registry = Robots(state, ledger, self._groups)
        self._thesis_params = parts.thesis_params(state, ledger)
        self._radio = RadioPath(state, rules, ledger, self.medium)
        self._radio_ops = RadioOps(state, self._radio, ledger, self.medium)
        self._medium_path = parts.medium_path(state, rules, ledger, self._radio, self.medium)
        self._medium_ops = MediumOps(state, self.medium, self._radio_ops, self._registry)
        self._traffic = parts.traffic(state, rules, ledger, self._radio, self._medium_path)
        self._clock = Clock(state, self._medium_path)
        self._positions = Positions(state, self._radio_ops)
        for name, part in HOT.items():
            if getattr(type(self), name) is getattr(CommSystem, name):  # else the override
                setattr(self, name, getattr(getattr(self, part), name))

    # --- what the parts hold, read (and replaced by a reset) ------------------------
    @property
    def tick(self) -> int:
        """The current tick (the environment moves it: ``advance``)."""
        return self._state.tick

    @property
    def system(self) -> SystemParams:
        """The thesis's system parameters."""
        return self._state.system

    @property
    def stats(self) -> Stats:
        """The global counters (a new object after a reset)."""
        return self._state.stats

    @property
    def radio(self) -> Pipeline:
        """Radio v2's parameters, obstructions and link state."""
        return self._radio.pipeline

    @property
    def link_stats(self) -> LinkStats:
        """The per-link counters (``set_link_stats``)."""
        return self._ledger.link_stats

    @property
    def metadata(self) -> bool:
        """True once a robot asked for delivery metadata (``enable_metadata``)."""
        return self._radio.metadata

    @property
    def profile(self) -> Mapping[str, object] | None:
        """The loaded radio profile (applied anew by a reset)."""
        return self._medium_ops.profile

    # --- registration and connection: Robots -----------------------------------------
    def register(self, name: str, comm_type: int) -> bool:
        """Register a robot, or resume a disconnected one; True when it resumed."""
        return self._registry.register(name, comm_type)

    def disconnect(self, name: str) -> None:
        """Mark a robot's connection gone; its record and queue stay for a resume."""
        self._registry.disconnect(name)

    def is_connected(self, name: str) -> bool:
        """True while a registered robot's connection is live."""
        return self._registry.is_connected(name)

    def is_robot_exist(self, name: str) -> bool:
        """True when a robot of this name is registered (the seed's isRobotExist)."""
        return self._registry.is_robot_exist(name)

    def list_robots(self) -> list[str]:
        """The names of every registered robot, sorted."""
        return self._registry.list_robots()

    def get_robot(self, name: str) -> dict[str, object]:
        """One robot's full record (a preset's too), with its medium part once on."""
        return self._medium_ops.get_robot(name)

    def records(self) -> Iterable[RobotRecord]:
        """Every robot record (read-only use: invariant checks and reports)."""
        return self._state.robots.values()

    def startup_send_link(self, name: str) -> None:
        """Enable a robot's send link (T-011)."""
        self._registry.startup_send_link(name)

    def shutdown_send_link(self, name: str) -> None:
        """Disable a robot's send link; its copies in flight go (T-012)."""
        self._registry.shutdown_send_link(name)

    def startup_receive_link(self, name: str) -> None:
        """Enable a robot's receive link (T-013)."""
        self._registry.startup_receive_link(name)

    def shutdown_receive_link(self, name: str) -> None:
        """Disable a robot's receive link; its queue empties (T-014)."""
        self._registry.shutdown_receive_link(name)

    def enable_broadcast(self, name: str) -> None:
        """Give a robot the broadcast capability (T-015)."""
        self._registry.enable_broadcast(name)

    def disable_broadcast(self, name: str) -> None:
        """Take the broadcast capability away (T-016)."""
        self._registry.disable_broadcast(name)

    def enable_p2p(self, name: str) -> None:
        """Give a robot the point-to-point capability (T-017)."""
        self._registry.enable_p2p(name)

    def disable_p2p(self, name: str) -> None:
        """Take the point-to-point capability away (T-018)."""
        self._registry.disable_p2p(name)

    def enable_multicast(self, name: str) -> None:
        """Give a robot the multicast capability."""
        self._registry.enable_multicast(name)

    def disable_multicast(self, name: str) -> None:
        """Take the multicast capability away."""
        self._registry.disable_multicast(name)

    def set_robot_range(self, name: str, range: float | None) -> None:
        """Set a robot's own range, None for not set (T-019; ranges add up)."""
        self._registry.set_robot_range(name, range)

    # --- the thesis's system and pair parameters: ThesisParams ----------------------
    def startup_all_links(self) -> None:
        """Enable the system link (T-006)."""
        self._thesis_params.startup_all_links()

    def shutdown_all_links(self) -> None:
        """Disable the system link; pending copies go (OCL allLinkShutdown)."""
        self._thesis_params.shutdown_all_links()

    def set_range(self, range: float | None) -> None:
        """Set the system range, None for not set (T-008)."""
        self._thesis_params.set_range(range)

    def set_delay(self, delay: int) -> None:
        """Set the system delay in ticks (T-009)."""
        self._thesis_params.set_delay(delay)

    def set_delivery_prob(self, prob: float | None) -> None:
        """Set the system delivery probability 0-100, None to unset (T-010)."""
        self._thesis_params.set_delivery_prob(prob)

    def get_system(self) -> dict[str, object]:
        """The system parameters and the current tick."""
        return self._thesis_params.get_system()

    def set_robot_delay(self, robot1: str, robot2: str, delay: int | None) -> None:
        """Set the delay of a robot pair, both ways (T-020)."""
        self._thesis_params.set_robot_delay(robot1, robot2, delay)

    def get_robot_delay(self, robot1: str, robot2: str) -> int | None:
        """The delay of a robot pair (None = unset)."""
        return self._thesis_params.get_robot_delay(robot1, robot2)

    def set_robot_delivery_prob(self, robot1: str, robot2: str, prob: float | None) -> None:
        """Set the delivery probability of a robot pair, both ways (T-021)."""
        self._thesis_params.set_robot_delivery_prob(robot1, robot2, prob)

    def get_robot_delivery_prob(self, robot1: str, robot2: str) -> float | None:
        """The delivery probability of a robot pair (None = unset)."""
        return self._thesis_params.get_robot_delivery_prob(robot1, robot2)

    def list_pairs(self) -> list[dict[str, object]]:
        """Every pair with a parameter set, sorted by its two names."""
        return self._thesis_params.list_pairs()

    def get_config(self) -> dict[str, object]:
        """The model's own settings: the seed of every draw and its limits."""
        return self._state.config()

    # --- the thesis's combination rules: ThesisRules ---------------------------------
    def effective_range(self, sender: RobotRecord) -> float | None:
        """System range plus the sender's range, the set ones; None if neither."""
        return self._rules.effective_range(sender)

    def effective_delay(self, sender: str, receiver: str) -> int:
        """System delay plus the pair's delay."""
        return self._rules.effective_delay(sender, receiver)

    def effective_probability(self, sender: str, receiver: str) -> float:
        """Average of the set ones of system and pair probability; 100 when neither."""
        return self._rules.effective_probability(sender, receiver)

    # --- multicast groups: Groups -------------------------------------------------
    def list_groups(self) -> dict[str, list[str]]:
        """Every group with its sorted members."""
        return self._groups.list_groups()

    def add_to_group(self, group: str, name: str) -> bool:
        """Add a robot to a group, creating it; False if it was already a member."""
        return self._groups.add_to_group(group, name)

    def remove_from_group(self, group: str, name: str) -> bool:
        """Remove a robot from a group; False if it was not a member."""
        return self._groups.remove_from_group(group, name)

    # --- sending and delivery: Traffic ---------------------------------------------
    def send(self, sender: str, kind: Kind, to: str, content: object) -> SendResult:
        """Send one message: sender checks, then the medium, radio or v1 fast path."""
        return self._traffic.send(sender, kind, to, content)

    def take_due(self, name: str, limit: int | None = None) -> list[Copy]:
        """Hand out a connected robot's copies with received_tick <= the current tick."""
        return self._traffic.take_due(name, limit)

    def peek_due(self, name: str, limit: int | None = None) -> list[Copy]:
        """The copies ``take_due`` would hand out, without handing them out."""
        return self._traffic.peek_due(name, limit)

    def count_due(self, name: str) -> int:
        """How many of a robot's copies are due now, connected or not."""
        return self._traffic.count_due(name)

    def has_due(self, name: str) -> bool:
        """True when a robot has a copy due at the current tick."""
        return self._traffic.has_due(name)

    def drop_due(self, name: str, reason: Reason) -> int:
        """Drop a robot's copies that are due now (e.g. ``slow_consumer``); how many."""
        return self._traffic.drop_due(name, reason)

    def snapshot_stats(self) -> dict[str, object]:
        """The stats operation: tick, robot counts, messages and copies counters."""
        return self._state.snapshot_stats()

    # --- the environment: Clock and Positions ------------------------------------
    def advance(self, tick: int) -> list[str]:
        """Move the clock (strictly increasing); return robots with copies due."""
        return self._clock.advance(tick)

    def due_robots(self) -> list[str]:
        """Connected robots with at least one copy due at the current tick."""
        return self._clock.due_robots()

    def update_geometry(
        self,
        distances: Iterable[Sequence[object]] = (),
        positions: Mapping[str, object] | None = None,
        obstructions: Iterable[object] | None = None,
    ) -> None:
        """Apply pair distances, positions and obstruction rows; all or nothing."""
        self._positions.update_geometry(distances, positions, obstructions)

    # --- radio v2: RadioOps -----------------------------------------------------------
    def set_radio_params(
        self, model: str, params: Mapping[str, object], scope: Scope = "system", *names: str
    ) -> dict[str, Value]:
        """Set some of a radio model's parameters at one scope; that scope's values."""
        return self._radio_ops.set_radio_params(model, params, scope, *names)

    def get_radio_params(
        self, model: str, scope: Scope = "system", *names: str
    ) -> dict[str, Value]:
        """The parameters of a radio model set at one scope."""
        return self._radio_ops.get_radio_params(model, scope, *names)

    def effective_radio(self, sender: str, receiver: str) -> dict[str, object]:
        """Every radio parameter of a directed link, each with its scope."""
        return self._radio_ops.effective_radio(sender, receiver)

    def check_obstructions(self, rows: Iterable[object]) -> list[Row]:
        """Check every obstruction row (all before any applies)."""
        return self._radio_ops.check_obstructions(rows)

    def set_obstructions(self, rows: Iterable[object]) -> None:
        """Apply obstruction rows ``{a, b, blocked, extra_loss_db, directed}``."""
        self._radio_ops.set_obstructions(rows)

    def set_link_stats(self, enabled: bool) -> None:
        """Count per directed link (this puts every copy on the radio path)."""
        self._radio_ops.set_link_stats(enabled)

    def query_link_stats(self, query: Mapping[str, object]) -> dict[str, object]:
        """``{sender, receiver}``, ``{robot}`` or ``{top}``: rows of link counters."""
        return self._radio_ops.query_link_stats(query)

    def attach_sink(self, sink: Sink) -> None:
        """Send every outcome record to ``sink`` (see ``outcomes.py``)."""
        self._radio_ops.attach_sink(sink)

    def detach_sink(self, sink: Sink) -> None:
        """Stop sending outcome records to ``sink``."""
        self._radio_ops.detach_sink(sink)

    def enable_metadata(self) -> None:
        """Fill in each new copy's radio metadata (a robot asked for it in hello)."""
        self._radio_ops.enable_metadata()

    # --- the shared medium and the whole profile: MediumOps -----------------------
    def set_medium_params(
        self, model: str, params: Mapping[str, object], scope: Scope = "system", *names: str
    ) -> dict[str, Value]:
        """Set some of a medium model's parameters at system or robot scope."""
        return self._medium_ops.set_medium_params(model, params, scope, *names)

    def get_medium_params(
        self, model: str, scope: Scope = "system", *names: str
    ) -> dict[str, Value]:
        """The parameters of a medium model set at one scope."""
        return self._medium_ops.get_medium_params(model, scope, *names)

    def get_tx_queue(self, name: str) -> dict[str, object]:
        """A robot's transmit queue: depth in messages and bytes, and its bounds."""
        return self._medium_ops.get_tx_queue(name)

    def load_radio_profile(self, profile: Mapping[str, object]) -> None:
        """Apply a ``[radio]`` profile, radio and medium models; all or nothing."""
        self._medium_ops.load_radio_profile(profile)

    # --- operations every part takes part in --------------------------------------
    def remove_robot(self, name: str) -> None:
        """Forget a robot: its queued messages and copies in flight go, as ``removed``;
        its groups, pairs, position and radio settings too.

        Its link counters stay: they account for copies that were created, so that the
        links' totals keep equalling the global counters.
        """
        self._medium_path.drop_queue(name)
        self._registry.remove(name)
        self._radio.pipeline.forget(name)
        self.medium.forget(name)

    def reset(self, remove_robots: bool = False) -> list[str]:
        """Parameters, pairs, presets, groups and counters back to their defaults, and
        the radio as it started: every model off again but for the loaded radio profile,
        which applies anew; obstruction, link state and link counters cleared, the
        medium off with empty transmit queues.

        Pending copies go uncounted (the counters restart at zero, so both identities
        hold), and each robot's message numbers restart, so the loss draws after a
        reset are those of a fresh server with the same seed.  Robots keep their
        registration and comm_type, or are all forgotten with ``remove_robots``; the
        tick and the geometry stay (the environment owns them), and so do attached
        sinks and delivery metadata (they belong to the server's faces and its
        robots).  Returns the robots removed.
        """
        removed = list(self._state.robots) if remove_robots else []
        for name in removed:
            self.remove_robot(name)
        self._thesis_params.reset()
        self._groups.reset()
        self._registry.reset()
        self._state.stats = Stats()
        self._radio.reset()
        self._ledger.reset()
        self.medium.clear()  # transmit queues emptied uncounted, as the queues are
        self._radio_ops.refresh_forced()
        if self.profile is not None:
            self.load_radio_profile(self.profile)
        return removed
