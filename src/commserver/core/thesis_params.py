"""The thesis's own parameters: system-wide (User Manual table 4) and per robot pair
(table 5), the seed's CommunicationsSystem setters and getters.

Out-of-range values raise InvalidArgumentError and change nothing.  How they combine
into a copy's range, delay and probability is ``rules.py``.
"""

from __future__ import annotations

from dataclasses import fields, replace

from commserver.core.ledger import Ledger
from commserver.core.records import PairParams, SystemParams, pair_key
from commserver.core.state import ModelState
from commserver.core.types import Reason
from commserver.core.validate import check_delay, check_name, check_probability, check_range
from commserver.exceptions import InvalidArgumentError

UNSET_PAIR = PairParams()  # never mutated: setters store a replaced copy


class ThesisParams:
    """System link, range, delay and probability; pair delay and probability."""

    __slots__ = ("_ledger", "_state")

    def __init__(self, state: ModelState, ledger: Ledger) -> None:
        self._state = state
        self._ledger = ledger

    # --- system parameters (User Manual table 4) ---------------------------------
    def startup_all_links(self) -> None:
        """Enable the system link (SRS 3.2.17, T-006)."""
        self._state.system.link_enabled = True

    def shutdown_all_links(self) -> None:
        """Disable the system link; pending copies go (SRS 3.2.17, OCL allLinkShutdown)."""
        self._state.system.link_enabled = False
        self._ledger.purge(lambda _copy: True, Reason.SYSTEM_LINK_DOWN)

    def set_range(self, range: float | None) -> None:
        """Set the system range, None for not set (SRS 3.2.19, T-008; ranges add up)."""
        self._state.system.range = check_range(range)

    def set_delay(self, delay: int) -> None:
        """Set the system delay in ticks (SRS 3.2.18, T-009)."""
        self._state.system.delay = check_delay(delay)

    def set_delivery_prob(self, prob: float | None) -> None:
        """Set the system delivery probability 0-100, None to unset (SRS 3.2.20, T-010)."""
        self._state.system.delivery_prob = check_probability(prob)

    def get_system(self) -> dict[str, object]:
        """The system parameters and the current tick."""
        s = self._state.system
        return {
            "link_enabled": s.link_enabled,
            "range": s.range,
            "delay": s.delay,
            "delivery_prob": s.delivery_prob,
            "tick": self._state.tick,
        }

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
            for (a, b), p in sorted(self._state.pairs.items())
        ]

    def _pair(self, robot1: str, robot2: str) -> PairParams:
        """A pair's parameters, read only: an unset pair is not stored (so a read
        changes nothing and sends keep their no-pairs fast path).  Either robot may be
        one that has not registered yet."""
        limit = self._state.max_name_length
        check_name(robot1, "robot1", limit)
        check_name(robot2, "robot2", limit)
        if robot1 == robot2:
            raise InvalidArgumentError("robot2", "must name a robot other than robot1")
        return self._state.pairs.get(pair_key(robot1, robot2), UNSET_PAIR)

    def _set_pair(self, robot1: str, robot2: str, pair: PairParams) -> None:
        key = pair_key(robot1, robot2)
        if pair == UNSET_PAIR:
            self._state.pairs.pop(key, None)  # both unset again: as if never set
        else:
            self._state.pairs[key] = pair

    def reset(self) -> None:
        """System parameters back to their defaults, no pair parameter set."""
        system, default = self._state.system, SystemParams()
        for field in fields(SystemParams):  # in place: the parts hold this object
            setattr(system, field.name, getattr(default, field.name))
        self._state.pairs.clear()
