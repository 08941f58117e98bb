"""The thesis's rules for combining parameters (User Manual 4.2), shared by both paths.

range = system + the sender's range (the set ones; unlimited if neither);
delay = system + pair delay (unset = 0); probability = the average of the set ones of
system and pair (100 if neither).
"""

from __future__ import annotations

from collections.abc import Iterable

from commserver.core import fanout
from commserver.core.records import PairParams, RobotRecord, pair_key
from commserver.core.state import ModelState
from commserver.core.types import Kind, Message, Reason, SendResult


class ThesisRules(ModelState):
    """Effective range, delay and probability of a copy, and drop counting."""

    def effective_range(self, sender: RobotRecord) -> float | None:
        """Sum of the set ones of system range and the sender's range; None if neither."""
        system_range, robot_range = self.system.range, sender.range
        if system_range is None:
            return robot_range
        return system_range if robot_range is None else system_range + robot_range

    def effective_delay(self, sender: str, receiver: str) -> int:
        """System delay plus the pair's delay (unset = 0)."""
        return self._delay(self._pairs.get(pair_key(sender, receiver)))

    def _delay(self, pair: PairParams | None) -> int:
        return self.system.delay + (pair.delay or 0 if pair is not None else 0)

    def effective_probability(self, sender: str, receiver: str) -> float:
        """Average of the set ones of system and pair probability; 100 when neither."""
        pair = self._pairs.get(pair_key(sender, receiver))
        return self._probability(pair.delivery_prob if pair is not None else None)

    def _probability(self, pair_prob: float | None) -> float:
        system_prob = self.system.delivery_prob
        if system_prob is None:
            return 100.0 if pair_prob is None else pair_prob
        return system_prob if pair_prob is None else (system_prob + pair_prob) / 2

    def _candidates(
        self, message: Message, range_limit: float | None, *, index: bool = True
    ) -> tuple[Iterable[str], int | None]:
        """Broadcast and multicast receivers to examine (``fanout.candidates``), for the
        v1 fast path and the radio path alike."""
        return fanout.candidates(
            self._robots,
            self._groups,
            self.geometry,
            self._unable[Kind.BROADCAST],
            message,
            range_limit,
            index=index,
        )

    def _count_drop(self, result: SendResult, reason: Reason, count: int = 1) -> None:
        if count:
            self.stats.drop(reason, count)
            result.dropped[reason] = result.dropped.get(reason, 0) + count
