"""The clock the environment moves (Chapter 11 §4.2): ticks, strictly increasing.

Moving it first lets the medium resolve every transmission leaving by the new tick,
then drops the copies past their TTL (``medium_path.py``).
"""

from __future__ import annotations

from commserver.core.medium_path import MediumPath
from commserver.core.state import ModelState
from commserver.core.validate import check_tick
from commserver.exceptions import TickNotIncreasingError


class Clock:
    """``advance`` and who has copies due."""

    __slots__ = ("_medium", "_state")

    def __init__(self, state: ModelState, medium: MediumPath) -> None:
        self._state = state
        self._medium = medium

    def advance(self, tick: int) -> list[str]:
        """Move the clock to ``tick`` (strictly increasing); first resolve every
        transmission leaving by it, after it drop copies past their TTL; return the
        robots with copies due."""
        check_tick(tick)
        if tick <= self._state.tick:
            raise TickNotIncreasingError(tick, self._state.tick)
        self._medium.resolve(tick)
        self._state.tick = tick
        self._medium.expire_copies()
        return self.due_robots()

    def due_robots(self) -> list[str]:
        """Connected robots with at least one copy due at the current tick."""
        state = self._state
        tick, robots = state.tick, state.robots
        return [n for n in sorted(state.connected) if robots[n].queue.has_due(tick)]
