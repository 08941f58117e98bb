"""What the environment tells the model: geometry and the clock (Chapter 11 §4.2)."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

from commserver.core.geometry import Position
from commserver.core.state import ModelState
from commserver.core.validate import (
    MAX_MAGNITUDE,
    check_distance,
    check_name,
    check_position,
    check_tick,
)
from commserver.exceptions import InvalidArgumentError, TickNotIncreasingError
from commserver.quoting import quote


class WorldOps(ModelState):
    """Distances, positions and ticks, as the environment's frames bring them."""

    def update_geometry(
        self,
        distances: Iterable[Sequence[object]] = (),
        positions: Mapping[str, object] | None = None,
    ) -> None:
        """Apply pair distances ([a, b, d|None]) and positions; all or nothing."""
        checked_distances = [self._check_distance_row(row) for row in distances]
        checked_positions = self._check_positions(positions or {})
        for a, b, d in checked_distances:
            self.geometry.set_distance(a, b, d, self._robots)
        self.geometry.set_positions(checked_positions, self._robots)

    def _check_positions(self, positions: Mapping[str, object]) -> list[tuple[str, Position]]:
        # One tight loop: a tick may carry 10,000 positions.  Names the model already
        # holds were checked when they arrived; a chained comparison is False for NaN,
        # so it checks the bound and finiteness at once.  Anything else (ints, 3-D, bad
        # values) takes the full check, which names what is wrong.
        known, held, bound = self._robots, self.geometry.knows, MAX_MAGNITUDE
        out: list[tuple[str, Position]] = []
        append = out.append
        for name, p in positions.items():
            if not (isinstance(name, str) and (name in known or held(name))):
                check_name(name, "positions", self.max_name_length)
            if (
                type(p) is list
                and len(p) == 2
                and type(p[0]) is float
                and type(p[1]) is float
                and -bound <= p[0] <= bound
                and -bound <= p[1] <= bound
            ):
                append((name, (p[0], p[1], 0.0)))  # the common case, held in 3-D
            else:
                append((name, check_position(p, f"positions.{name}")))
        return out

    def _check_distance_row(self, row: Sequence[object]) -> tuple[str, str, float | None]:
        if not isinstance(row, list | tuple) or len(row) != 3:
            raise InvalidArgumentError("distances", f"each row must be [a, b, d], not {quote(row)}")
        a = check_name(row[0], "distances", self.max_name_length)
        b = check_name(row[1], "distances", self.max_name_length)
        return a, b, check_distance(row[2], f"distances[{a}, {b}]")

    def advance(self, tick: int) -> list[str]:
        """Move the clock to ``tick`` (strictly increasing); return robots with copies due."""
        check_tick(tick)
        if tick <= self.tick:
            raise TickNotIncreasingError(tick, self.tick)
        self.tick = tick
        return self.due_robots()

    def due_robots(self) -> list[str]:
        """Connected robots with at least one copy due at the current tick."""
        return [n for n in sorted(self._connected) if self._robots[n].queue.has_due(self.tick)]
