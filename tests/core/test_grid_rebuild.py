"""The grid after a whole-fleet update (rebuilt lazily) answers as a brute-force scan."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from commserver.core.geometry import REBUILD_SHARE, Geometry

COORD = st.floats(-60, 60, allow_nan=False)
POINTS = st.lists(st.tuples(COORD, COORD), min_size=1, max_size=40)


def brute_force(points: dict[str, tuple[float, float]], name: str, radius: float) -> list[str]:
    here = (*points[name], 0.0)
    return sorted(
        other
        for other, (x, y) in points.items()
        if other != name and math.dist(here, (x, y, 0.0)) <= radius
    )


@settings(max_examples=200, deadline=None)
@given(first=POINTS, moves=st.lists(st.tuples(COORD, COORD), max_size=40), radius=st.floats(0, 50))
def test_within_after_mass_and_small_updates_equals_brute_force(
    first: list[tuple[float, float]], moves: list[tuple[float, float]], radius: float
) -> None:
    # One update of everyone (the grid goes stale), a query (it is rebuilt), then a
    # few robots moved one at a time (moved within the grid), then another query.
    geometry = Geometry(cell_size=7.5)
    points = {f"r{i}": p for i, p in enumerate(first)}
    geometry.set_positions(list(points.items()))
    assert geometry.grid_stale
    assert sorted(geometry.within("r0", radius)) == brute_force(points, "r0", radius)
    assert not geometry.grid_stale
    for index, p in enumerate(moves):
        name = f"r{index % len(points)}"
        points[name] = p
        geometry.set_positions([(name, p)])
        if len(points) > REBUILD_SHARE:  # a one-robot update is small: the grid is kept
            assert not geometry.grid_stale
    for name in points:
        assert sorted(geometry.within(name, radius)) == brute_force(points, name, radius)
