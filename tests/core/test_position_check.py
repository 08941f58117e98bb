"""The core's check of a tick's positions: its C-level passes over the whole map
agree with the per-position check on every input, accepted or refused.

The passes (``Positions._all_plain``) only decide that everything is plain; anything
else goes to the per-position loop, which names the first fault.  The reference here
is that loop alone, on a fresh model in the same state.
"""

from __future__ import annotations

import math
from typing import Any

from hypothesis import given
from hypothesis import strategies as st

from commserver.core import CommSystem
from commserver.core.positions import Positions
from commserver.exceptions import InvalidArgumentError

coordinates = st.one_of(
    st.floats(-1e6, 1e6),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([1e12, -1e12, 1e12 + 1e-3, 1e11, 5, True, "1"]),
)
points = st.one_of(
    st.lists(coordinates, min_size=2, max_size=3),
    st.lists(coordinates, min_size=2, max_size=3).map(tuple),
    st.lists(st.floats(-1e3, 1e3), min_size=0, max_size=4),
    st.sampled_from([None, "here", {"x": 1.0}]),
)
names = st.one_of(st.sampled_from(["a", "b", "held", "robot", "bad name", "broadcast", ""]),
                  st.from_regex(r"[a-z]{1,4}", fullmatch=True), st.integers(0, 3))  # fmt: skip
position_maps = st.dictionaries(names, points, max_size=6)


def model() -> Positions:
    """The positions part of a model that holds a robot and a placed name."""
    system = CommSystem(seed=1)
    system.register("robot", 7)
    system.update_geometry(positions={"held": [1.0, 2.0]})
    return system._positions


def outcome(check: Any, positions: dict[Any, Any]) -> Any:
    try:
        return dict(check(positions))
    except InvalidArgumentError as exc:
        return ("refused", exc.message)


@given(position_maps)
def test_the_fast_check_agrees_with_the_per_position_check(positions: dict[Any, Any]) -> None:
    assert outcome(model()._check_positions, positions) == outcome(model()._check_each, positions)


def test_a_fleet_far_out_within_the_bound_is_accepted() -> None:
    # Their hypot exceeds the bound while each coordinate is within it.
    far = {f"f{i}": [9e11, -9e11] for i in range(100)}
    checked = model()._check_positions(far)
    assert set(checked.values()) == {(9e11, -9e11, 0.0)}


def test_one_nan_among_many_is_named() -> None:
    positions: dict[str, list[float]] = {f"p{i}": [float(i), 0.0] for i in range(1000)}
    positions["p500"] = [1.0, math.nan]
    assert outcome(model()._check_positions, positions) == (
        "refused",
        "positions.p500: must be finite, not nan",
    )
