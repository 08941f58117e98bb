"""What the environment tells the model of space: pair distances, positions and
obstructions (Chapter 11 §4.2), checked all before any applies.

The checks are built for a tick that carries 10,000 positions: the common case is
decided in a few passes that run in C, anything else is checked one by one so the
first fault is named.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence, Set
from itertools import chain, repeat
from operator import add
from typing import Any

from commserver.core.geometry import Position, Positions3D
from commserver.core.radio_ops import RadioOps
from commserver.core.state import ModelState
from commserver.core.validate import (
    MAX_MAGNITUDE,
    check_distance,
    check_name,
    check_position,
)
from commserver.exceptions import InvalidArgumentError
from commserver.quoting import quote


class Positions:
    """Distances, positions and obstruction rows, as the environment's frames bring them."""

    __slots__ = ("_radio_ops", "_state")

    def __init__(self, state: ModelState, radio_ops: RadioOps) -> None:
        self._state = state
        self._radio_ops = radio_ops  # obstruction rows are the radio's

    def update_geometry(
        self,
        distances: Iterable[Sequence[object]] = (),
        positions: Mapping[str, object] | None = None,
        obstructions: Iterable[object] | None = None,
    ) -> None:
        """Apply pair distances ([a, b, d|None]), positions and obstruction rows; all or
        nothing."""
        checked = self._radio_ops.check_obstructions(obstructions or ())
        checked_distances = [self._check_distance_row(row) for row in distances]
        checked_positions = self._check_positions(positions or {})
        geometry, robots = self._state.geometry, self._state.robots
        for a, b, d in checked_distances:
            geometry.set_distance(a, b, d, robots)
        geometry.set_positions(checked_positions, robots)
        self._radio_ops.apply_obstructions(checked)

    def _check_positions(self, positions: Mapping[str, object]) -> Positions3D:
        """Every position checked and held in 3-D; the first fault raises, naming it."""
        checked = self._all_plain(positions)
        return checked if checked is not None else self._check_each(positions)

    def _all_plain(self, positions: Mapping[str, object]) -> Positions3D | None:
        # The common case in a few passes that run in C (a tick may carry 10,000
        # positions): names already held or valid, [x, y] or [x, y, z] of floats within
        # the bound.  None when anything else is there: _check_each then names it.
        values: list[Any] = list(positions.values())
        types = set(map(type, values))
        if not values or types - {list, tuple}:
            return None
        lengths = set(map(len, values))
        if lengths - {2, 3} or set(map(type, chain.from_iterable(values))) != {float}:
            return None
        if not _within_bound(values):
            return None
        if not self._names_plain(positions.keys()):
            return None
        if lengths == {2}:  # (x, y) + (0.0,): the 3-D tuple, built in C
            tuples = values if types == {tuple} else map(tuple, values)
            points: Iterable[Position] = map(add, tuples, repeat((0.0,)))
        elif lengths == {3} and types == {tuple}:
            points = values  # as held already
        else:
            points = (tuple(p) if len(p) == 3 else (p[0], p[1], 0.0) for p in values)
        return Positions3D(zip(positions.keys(), points, strict=True))

    def _names_plain(self, names: Set[object]) -> bool:
        # Names the model holds were checked when they arrived; only new ones are.
        held = self._state.geometry.held()
        if names <= held:  # every name placed before: one pass of lookups in C
            return True
        new = (names - held) - self._state.robots.keys()
        try:
            for name in new:
                check_name(name, "positions", self._state.max_name_length)
        except InvalidArgumentError:
            return False
        return True

    def _check_each(self, positions: Mapping[str, object]) -> Positions3D:
        known, held = self._state.robots, self._state.geometry.knows
        out = Positions3D()
        for name, p in positions.items():
            if not (isinstance(name, str) and (name in known or held(name))):
                check_name(name, "positions", self._state.max_name_length)
            out[name] = check_position(p, f"positions.{name}")
            if len(out[name]) == 2:
                out[name] = (*out[name], 0.0)  # held in 3-D
        return out

    def _check_distance_row(self, row: Sequence[object]) -> tuple[str, str, float | None]:
        if not isinstance(row, list | tuple) or len(row) != 3:
            raise InvalidArgumentError("distances", f"each row must be [a, b, d], not {quote(row)}")
        limit = self._state.max_name_length
        a = check_name(row[0], "distances", limit)
        b = check_name(row[1], "distances", limit)
        return a, b, check_distance(row[2], f"distances[{a}, {b}]")


def _within_bound(values: list[Any]) -> bool:
    """Every coordinate finite and within +-MAX_MAGNITUDE (values: sequences of floats)."""
    # Each coordinate is at most their hypot in magnitude, which C computes on doubles
    # in one pass: within the bound, all are; NaN or an infinity makes it not finite.
    # A fleet far out may exceed it while each coordinate is within: min and max say.
    total = math.hypot(*chain.from_iterable(values))
    if total <= MAX_MAGNITUDE:
        return True
    flat = list(chain.from_iterable(values))
    return math.isfinite(total) and min(flat) >= -MAX_MAGNITUDE and max(flat) <= MAX_MAGNITUDE
