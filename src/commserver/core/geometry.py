"""Where robots are: explicit pair distances, positions, and a uniform-grid index.

distance(A, B) is the explicit pair distance if one is set, else the Euclidean
distance of both positions if both are known, else unknown (None).  Names need not
be registered robots.  The grid lets a range-limited broadcast look only at nearby
cells; ``near`` returns a superset that the caller filters with ``distance``.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable

Position = tuple[float, ...]
_Cell = tuple[int, int]
REBUILD_SHARE = 8  # an update moving more than 1/8 of the held robots rebuilds the grid


class Geometry:
    """Pair distances and positions, with a 2-D grid over the x, y of the positions."""

    def __init__(self, cell_size: float = 10.0) -> None:
        self.cell_size = cell_size
        self._pair: dict[str, dict[str, float]] = defaultdict(dict)
        self._position: dict[str, Position] = {}
        self._cell_of: dict[str, _Cell] = {}
        self._cells: dict[_Cell, set[str]] = defaultdict(set)
        self._stale = False  # positions moved since the cells were built (see _grid)

    def set_distance(self, a: str, b: str, distance: float | None) -> None:
        """Set (or, with None, clear) the symmetric distance between a and b."""
        if distance is None:
            self._pair[a].pop(b, None)
            self._pair[b].pop(a, None)
        else:
            self._pair[a][b] = distance
            self._pair[b][a] = distance

    def set_positions(self, positions: Iterable[tuple[str, Position]]) -> None:
        """Place many robots.

        An update that moves more than 1/``REBUILD_SHARE`` of the held robots (a tick
        of the whole fleet) only stores the positions and marks the grid stale; the
        next range query rebuilds it in one pass, which costs less than moving each
        robot between cells, and no tick waits for it.  A small update (or one while
        the grid is stale anyway) keeps the grid as it is, moving its robots.
        """
        positions = list(positions)
        where = self._position
        if self._stale or len(positions) * REBUILD_SHARE > len(where):
            for name, position in positions:  # held in 3-D: distances need no conversion
                where[name] = position if len(position) == 3 else (*position[:2], 0.0)
            self._stale = True
            return
        size, cell_of, cells = self.cell_size, self._cell_of, self._cells
        for name, position in positions:
            if len(position) == 2:
                position = (position[0], position[1], 0.0)
            where[name] = position
            cell = (int(position[0] // size), int(position[1] // size))
            old = cell_of.get(name)
            if old != cell:
                if old is not None:
                    members = cells[old]
                    members.discard(name)
                    if not members:
                        del cells[old]
                cells[cell].add(name)
                cell_of[name] = cell

    @property
    def grid_stale(self) -> bool:
        """True while the grid waits to be rebuilt at the next range query."""
        return self._stale

    def _grid(self) -> dict[_Cell, set[str]]:
        """The cells, rebuilt from the positions first if an update left them stale."""
        if self._stale:
            size = self.cell_size
            self._cell_of = {
                name: (int(p[0] // size), int(p[1] // size)) for name, p in self._position.items()
            }
            self._cells = defaultdict(set)
            for name, cell in self._cell_of.items():
                self._cells[cell].add(name)
            self._stale = False
        return self._cells

    def knows(self, name: str) -> bool:
        """True when a position is held for this name."""
        return name in self._position

    def position(self, name: str) -> Position | None:
        """The robot's position as (x, y, z), if known (a 2-D one has z = 0)."""
        return self._position.get(name)

    def distance(self, a: str, b: str) -> float | None:
        """The explicit pair distance, else the Euclidean one, else None."""
        explicit = self._pair.get(a)
        if explicit is not None and b in explicit:
            return explicit[b]
        pa, pb = self._position.get(a), self._position.get(b)
        if pa is None or pb is None:
            return None
        return math.dist(pa, pb)

    def within(self, name: str, radius: float) -> list[str]:
        """Every other name whose ``distance`` to ``name`` is known and at most ``radius``.

        The same rule as ``distance`` (explicit pair distance first), computed in one
        pass over the nearby cells: a range-limited broadcast's hot loop.
        """
        explicit = self._pair.get(name, {})
        found = [other for other, d in explicit.items() if d <= radius and other != name]
        here = self._position.get(name)
        if here is not None:
            where, dist = self._position, math.dist
            found += [
                other
                for other in self._grid_near(here, radius)
                if other != name and other not in explicit and dist(here, where[other]) <= radius
            ]
        return found

    def _grid_near(self, position: Position, radius: float) -> Iterable[str]:
        # Pad the box: a point just outside it can still be at a *computed* distance
        # <= radius (math.dist rounds), and the filter after this uses that distance.
        x, y = position[0], position[1]
        reach = radius + (radius + abs(x) + abs(y)) * 1e-9
        low_x, low_y = self._cell((x - reach, y - reach))
        high_x, high_y = self._cell((x + reach, y + reach))
        cells = self._grid()
        if (high_x - low_x + 1) * (high_y - low_y + 1) > len(cells):
            return [n for members in cells.values() for n in members]
        return [
            n
            for x in range(low_x, high_x + 1)
            for y in range(low_y, high_y + 1)
            if (x, y) in cells
            for n in cells[(x, y)]
        ]

    def _cell(self, position: Position) -> _Cell:
        size = self.cell_size
        return (int(position[0] // size), int(position[1] // size))
