"""The grid index gives exactly the outcomes of a linear scan (property test)."""

from __future__ import annotations

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from commserver.core import BROADCAST_ADDRESS, CommSystem, Kind
from commserver.core import fanout as system_module

COORD = st.floats(-60, 60, allow_nan=False)
ROBOT = st.tuples(COORD, COORD, st.integers(1, 7), st.booleans())


def outcome(
    robots: list[tuple[float, float, int, bool]],
    rng: float,
    cell: float,
    threshold: int,
    monkey: pytest.MonkeyPatch,
) -> dict[str, list[str]]:
    monkey.setattr(system_module, "INDEX_THRESHOLD", threshold)
    system = CommSystem(seed=3, grid_cell_size=cell)
    for index, (x, y, comm_type, receive) in enumerate(robots):
        name = f"r{index}"
        system.register(name, comm_type | 1 if index == 0 else comm_type)
        system.update_geometry(positions={name: [x, y]})
        if not receive:
            system.shutdown_receive_link(name)
    system.update_geometry(distances=[["r0", "r1", rng / 2], ["r0", "r2", rng * 2]])
    system.set_range(rng)
    system.set_delivery_prob(80)
    result = system.send("r0", Kind.BROADCAST, BROADCAST_ADDRESS, "x")
    return {
        "queued": sorted(result.queued),
        "dropped": sorted(f"{r}={n}" for r, n in result.dropped.items()),
    }


@settings(max_examples=500, deadline=None)
# Found by this test: a robot a hair outside the grid's search box, at a computed
# distance exactly equal to the range (math.dist rounds), was missed by the index.
@example(
    robots=[
        (0.25, 0.0, 1, False),
        (0.0, 0.0, 1, False),
        (0.0, 0.0, 1, False),
        (-8.822918393112638e-219, 0.0, 1, True),
    ],
    rng=0.25,
    cell=1.0,
)
@given(
    robots=st.lists(ROBOT, min_size=3, max_size=40),
    rng=st.floats(0, 50),
    cell=st.sampled_from([1.0, 7.5, 25.0]),
)
def test_indexed_broadcast_equals_linear_scan(robots, rng, cell) -> None:  # type: ignore[no-untyped-def]
    import pytest

    with pytest.MonkeyPatch.context() as monkey:
        linear = outcome(robots, rng, cell, threshold=10**9, monkey=monkey)
        indexed = outcome(robots, rng, cell, threshold=0, monkey=monkey)
    assert linear == indexed
