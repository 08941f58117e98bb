"""Where robots are: explicit pair distances, positions, and a uniform-grid index.

distance(A, B) is the explicit pair distance if one is set, else the Euclidean
distance of both positions if both are known, else unknown (None).  Names need not
be registered robots (an environment may place a fleet before it connects), but at
most ``max_unregistered`` such names are held at once: beyond that, an entry for a
further unregistered name is dropped and counted in ``dropped``, so a peer cannot
grow the model without bound.  The grid lets a range-limited broadcast look only at
nearby cells; ``_grid_near`` returns a superset that ``within`` filters by distance.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Container, Iterable, Mapping, Set
from itertools import product

Position = tuple[float, ...]


class Positions3D(dict[str, Position]):
    """Positions already held in 3-D, from the model's check: stored as they are."""


_Cell = tuple[int, int]
DEFAULT_MAX_UNREGISTERED = 10_000  # names held that are not registered robots, at most
REBUILD_SHARE = 8  # an update moving more than 1/8 of the held robots rebuilds the grid


class Geometry:
    """Pair distances and positions, with a 2-D grid over the x, y of the positions."""

    def __init__(
        self, cell_size: float = 10.0, max_unregistered: int = DEFAULT_MAX_UNREGISTERED
    ) -> None:
        self.cell_size = cell_size
        self.max_unregistered = max_unregistered
        self.dropped = 0  # entries refused for unregistered names past the bound
        self._strangers: set[str] = set()  # held names that are not registered robots
        self._pair: dict[str, dict[str, float]] = {}
        self._position: dict[str, Position] = {}
        self._cell_of: dict[str, _Cell] = {}
        self._cells: dict[_Cell, set[str]] = defaultdict(set)
        self._stale = False  # positions moved since the cells were built (see _grid)
        # The last ``within``'s distances: a fan-out that just asked reads them here.
        self.last_near: dict[str, float] = {}

    @property
    def unregistered(self) -> int:
        """How many names are held that are not registered robots."""
        return len(self._strangers)

    def set_distance(
        self, a: str, b: str, distance: float | None, registered: Container[str] = ()
    ) -> None:
        """Set (or, with None, clear) the symmetric distance between a and b."""
        if distance is None:
            self._unpair(a, b)
            self._unpair(b, a)
        elif self._admit(a, registered) and self._admit(b, registered):
            self._pair.setdefault(a, {})[b] = distance
            self._pair.setdefault(b, {})[a] = distance

    def _unpair(self, a: str, b: str) -> None:
        pairs = self._pair.get(a)
        if pairs is not None:
            pairs.pop(b, None)
            if not pairs:  # an empty entry would be held forever
                del self._pair[a]
                self._release(a)

    def _admit(self, name: str, registered: Container[str]) -> bool:
        # Registered robots and names already held always; others while there is room.
        if name in registered or name in self._position or name in self._pair:
            return True
        if len(self._strangers) >= self.max_unregistered:
            self.dropped += 1
            return False
        self._strangers.add(name)
        return True

    def _release(self, name: str) -> None:
        if name not in self._position and name not in self._pair:
            self._strangers.discard(name)

    def registered(self, name: str) -> None:
        """``name`` became a registered robot: it no longer counts against the bound."""
        self._strangers.discard(name)

    def forget(self, name: str) -> None:
        """Drop every entry of ``name`` (its robot was removed)."""
        for other in list(self._pair.get(name, ())):
            self._unpair(other, name)
        self._pair.pop(name, None)
        self._position.pop(name, None)
        cell = self._cell_of.pop(name, None)
        if cell is not None:
            self._leave_cell(name, cell)
        self._strangers.discard(name)

    def set_positions(
        self,
        positions: Mapping[str, Position] | Iterable[tuple[str, Position]],
        registered: Container[str] = (),
    ) -> None:
        """Place many robots (a tick may carry 10,000 positions).

        An update that moves more than 1/``REBUILD_SHARE`` of the held robots (a tick
        of the whole fleet) only stores the positions and marks the grid stale; the
        next range query rebuilds it in one pass, which costs less than moving each
        robot between cells, and no tick waits for it.  A small update (unless the
        grid is stale anyway) moves its robots within the grid.
        """
        if not isinstance(positions, dict):
            positions = dict(positions)
        if self._stale or len(positions) * REBUILD_SHARE > len(self._position):
            self._store(positions, registered)
            self._stale = True
            return
        self._move(positions, registered)

    def _store(self, positions: dict[str, Position], registered: Container[str]) -> None:
        # Set operations and dict.update run in C: per position, no Python-level step
        # unless it is new (the unregistered bound) or 2-D (held in 3-D).
        where = self._position
        if not positions.keys() <= where.keys():
            new = positions.keys() - where.keys()
            refused = {n for n in positions if n in new and not self._admit(n, registered)}
            if refused:  # counted in dropped
                positions = {n: p for n, p in positions.items() if n not in refused}
        if not self._all_3d(positions):
            positions = {n: p if len(p) == 3 else (*p[:2], 0.0) for n, p in positions.items()}
        where.update(positions)

    @staticmethod
    def _all_3d(positions: dict[str, Position]) -> bool:
        # The model's own check hands over 3-D tuples only (WorldOps._check_positions).
        return type(positions) is Positions3D or set(map(len, positions.values())) == {3}

    def _move(self, positions: dict[str, Position], registered: Container[str]) -> None:
        where, admit = self._position, self._admit
        size, cell_of, cells = self.cell_size, self._cell_of, self._cells
        for name, position in positions.items():
            if len(position) == 2:
                position = (position[0], position[1], 0.0)
            old = cell_of.get(name)
            if old is None and not admit(name, registered):
                continue  # counted in dropped
            where[name] = position
            cell = (int(position[0] // size), int(position[1] // size))
            if old != cell:
                if old is not None:
                    self._leave_cell(name, old)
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

    def _leave_cell(self, name: str, cell: _Cell) -> None:
        members = self._cells[cell]
        members.discard(name)
        if not members:
            del self._cells[cell]

    def held(self) -> Set[str]:
        """The names a position is held for (a live view)."""
        return self._position.keys()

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
        found = self.last_near = self.near(name, radius)
        return list(found)

    def near(self, name: str, radius: float) -> dict[str, float]:
        """``within`` with each name's distance, in the same order: explicit pair
        distances first, then the grid's, each the very float ``distance`` gives (a
        fan-out that needs the distances reads them here instead of computing again)."""
        explicit = self._pair.get(name, {})
        found = {other: d for other, d in explicit.items() if d <= radius and other != name}
        here = self._position.get(name)
        if here is not None:
            where, dist = self._position, math.dist
            found.update(
                {
                    other: d
                    for members in self._grid_near(here, radius)
                    for other in members
                    if other != name
                    and other not in explicit
                    and (d := dist(here, where[other])) <= radius
                }
            )
        return found

    def distances(self, name: str, others: Iterable[str]) -> list[float | None]:
        """``distance(name, other)`` for each of ``others``, in one pass (the same rule:
        the explicit pair distance, else the Euclidean one, else None)."""
        explicit = self._pair.get(name, {})
        where, dist = self._position, math.dist
        here = where.get(name)
        return [
            explicit[other]
            if other in explicit
            else (
                None if here is None or (there := where.get(other)) is None else dist(here, there)
            )
            for other in others
        ]

    def _grid_near(self, position: Position, radius: float) -> list[set[str]]:
        """The members of each cell near ``position`` (x outer, y inner), a superset of
        those within ``radius``: one comprehension over them filters by distance."""
        # Pad the box: a point just outside it can still be at a *computed* distance
        # <= radius (math.dist rounds), and the filter after this uses that distance.
        x, y = position[0], position[1]
        reach = radius + (radius + abs(x) + abs(y)) * 1e-9
        cells = self._grid()
        if not math.isfinite(abs(x) + reach + abs(y)):
            # An infinite radius (or a box past the float range) has no cells: everyone.
            return list(cells.values())
        low_x, low_y = self._cell((x - reach, y - reach))
        high_x, high_y = self._cell((x + reach, y + reach))
        if (high_x - low_x + 1) * (high_y - low_y + 1) > len(cells):
            return list(cells.values())
        # product builds the cell keys (x outer, y inner: the order of two nested loops),
        # map gets each cell and filter drops the empty ones, all in C: most of a range's
        # cells are empty, and a Python step per cell cost more than the rest of a query.
        keys = product(range(low_x, high_x + 1), range(low_y, high_y + 1))
        return list(filter(None, map(cells.get, keys)))

    def _cell(self, position: Position) -> _Cell:
        size = self.cell_size
        return (int(position[0] // size), int(position[1] // size))
