"""Huge geometry and ranges (issue 18, findings 1 and 4): refused at the door or bounded.

Finding 1: with >= 64 robots (the grid index threshold), a sender at 1.8e308 or a range
sum of 2e308 made the grid search box infinite and ``int(nan)`` raised inside a send.
Finding 4: positions and distances of names that are not robots were kept without bound.
"""

from __future__ import annotations

import math
import re

import pytest

from commserver.core import BROADCAST_ADDRESS, CommSystem, Kind
from commserver.core.geometry import Geometry
from commserver.core.validate import MAX_MAGNITUDE
from commserver.exceptions import InvalidArgumentError

FLEET = 70  # above the index threshold (64), so range-limited broadcasts use the grid


def fleet() -> CommSystem:
    system = CommSystem(seed=1)
    for i in range(FLEET):
        system.register(f"r{i}", 7)
    system.update_geometry(positions={f"r{i}": [float(i), 0.0] for i in range(FLEET)})
    return system


@pytest.mark.parametrize(
    "position", [[1.7976931348623157e308, 0.0], [0.0, -1e13], [2**70, 0], [0.0, 0.0, 1e300]]
)
def test_a_position_past_the_bound_is_refused_naming_it(position: list[float]) -> None:
    system = fleet()
    with pytest.raises(InvalidArgumentError, match=r"positions\.s: .*within \+-1e\+12"):
        system.update_geometry(positions={"s": position})
    assert system.geometry.position("s") is None


def test_a_broadcast_from_the_edge_of_the_bound_is_served() -> None:
    system = fleet()
    system.register("s", 7)
    system.update_geometry(positions={"s": [MAX_MAGNITUDE, -MAX_MAGNITUDE]})
    system.set_range(1)
    result = system.send("s", Kind.BROADCAST, BROADCAST_ADDRESS, "x")
    assert result.due_now == []  # everyone is far out of range


@pytest.mark.parametrize(
    ("value", "problem"),
    [(1e308, "0 to 1e+12"), (MAX_MAGNITUDE * 2, "0 to 1e+12"), (math.inf, "finite")],
)
def test_a_range_past_the_bound_is_refused(value: float, problem: str) -> None:
    system = fleet()
    with pytest.raises(InvalidArgumentError, match=rf"range: must be {re.escape(problem)}"):
        system.set_range(value)
    with pytest.raises(InvalidArgumentError, match=rf"range: must be {re.escape(problem)}"):
        system.set_robot_range("r0", value)


def test_the_largest_ranges_sum_to_a_finite_reach_that_reaches_everyone() -> None:
    system = fleet()
    system.set_range(MAX_MAGNITUDE)
    system.set_robot_range("r0", MAX_MAGNITUDE)
    result = system.send("r0", Kind.BROADCAST, BROADCAST_ADDRESS, "x")
    assert sorted(result.due_now) == sorted(f"r{i}" for i in range(1, FLEET))


def test_a_distance_past_the_bound_is_refused() -> None:
    system = fleet()
    with pytest.raises(InvalidArgumentError, match=r"distances\[r0, r1\]: must be 0 to 1e\+12"):
        system.update_geometry(distances=[["r0", "r1", 1e300]])


def test_the_index_treats_an_infinite_radius_as_no_limit() -> None:
    geometry = Geometry()
    geometry.set_positions([(f"n{i}", (float(i), 0.0)) for i in range(100)])
    geometry.set_positions([("far", (1e300, -1e300))])
    assert len(geometry.within("n0", math.inf)) == 100
    assert geometry.within("far", 1e300) == []  # math.dist is inf beyond that


# --- finding 4: names that are not robots ----------------------------------------
def test_unregistered_names_are_held_up_to_the_bound_then_dropped_and_counted() -> None:
    geometry = Geometry(max_unregistered=3)
    geometry.set_positions([(f"u{i}", (0.0, 0.0)) for i in range(5)], registered={"u4"})
    geometry.set_distance("x", "y", 1.0)
    assert [geometry.position(f"u{i}") is not None for i in range(5)] == [
        True,
        True,
        True,
        False,
        True,  # a registered robot is always held
    ]
    assert (geometry.unregistered, geometry.dropped) == (3, 2)  # u3, then x (y was not tried)
    assert geometry.distance("x", "y") is None


def test_a_name_that_registers_or_is_cleared_frees_its_room() -> None:
    geometry = Geometry(max_unregistered=1)
    geometry.set_distance("a", "b", 2.0, registered={"b"})
    geometry.registered("a")
    geometry.set_distance("c", "d", 1.0, registered={"d"})
    geometry.set_distance("c", "d", None)
    geometry.set_positions([("e", (1.0, 1.0))])
    assert (geometry.distance("a", "b"), geometry.position("e"), geometry.dropped) == (
        2.0,
        (1.0, 1.0, 0.0),
        0,
    )


def test_the_model_bounds_geometry_of_unknown_names_and_counts_it() -> None:
    system = CommSystem(seed=1)
    system.geometry.max_unregistered = 10
    system.update_geometry(positions={f"ghost{i}": [0.0, 0.0] for i in range(25)})
    system.register("ghost3", 7)  # a robot placed before it connected keeps its place
    stats = system.snapshot_stats()["geometry"]
    assert stats == {"unregistered_names": 9, "dropped_unregistered": 15}
    assert system.geometry.position("ghost3") == (0.0, 0.0, 0.0)


def test_removing_a_robot_forgets_where_it_was() -> None:
    system = fleet()
    system.update_geometry(distances=[["r0", "r1", 3.0]])
    system.remove_robot("r0")
    assert (system.geometry.position("r0"), system.geometry.distance("r0", "r1")) == (None, None)
    assert system.snapshot_stats()["geometry"] == {
        "unregistered_names": 0,
        "dropped_unregistered": 0,
    }
