"""commserver run's batch loop: positions from a trajectories file, traffic, the summary."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import pytest

from commserver.cli import main
from commserver.experiments.batch import run_scenario
from commserver.experiments.metrics import percentile
from commserver.experiments.model import Motion
from commserver.experiments.motion import RandomWaypoint
from commserver.experiments.scenario import load

WALK = "tick,robot,x,y\n1,a,0,0\n1,b,5,0\n1,c,50,0\n2,c,8,0\n"
SCENARIO = """
[system]
range = 10.0
[motion]
model = "trajectories"
file = "walk.csv"
[[traffic]]
pattern = "broadcast"
senders = ["a"]
every = 1
size = 4
"""


def test_trajectories_move_robots_and_the_summary_counts_every_copy(tmp_path: Path) -> None:
    (tmp_path / "walk.csv").write_text(WALK)
    (tmp_path / "s.toml").write_text(SCENARIO)
    summary = run_scenario(load(tmp_path / "s.toml"), ticks=3)
    # a broadcasts at 1, 2, 3: b (5 m) hears all three; c (50 m, then 8 m from tick 2) two
    expected = {"messages": 3, "copies": 6, "delivered": 5, "pending": 0}
    assert {k: summary[k] for k in expected} == expected
    assert summary["dropped"] == {"out_of_range": 1}
    assert (summary["delivery_ratio"], summary["in_range_delivery_ratio"]) == (5 / 6, 1.0)
    assert (summary["latency_p50"], summary["latency_max"]) == (0.0, 0.0)


def test_random_waypoint_stays_in_its_box_at_its_speed_and_repeats_by_seed() -> None:
    motion = Motion(box=[20.0, 10.0], speed=[0.5, 1.0], pause=2)
    walk = RandomWaypoint(["a", "b", "c"], motion, seed=4)
    again = RandomWaypoint(["a", "b", "c"], motion, seed=4)
    previous = walk.positions(1)
    for tick in range(2, 200):
        here = walk.positions(tick)
        assert here == again.positions(tick)
        for name, (x, y) in here.items():
            assert 0 <= x <= 20
            assert 0 <= y <= 10
            step = ((x - previous[name][0]) ** 2 + (y - previous[name][1]) ** 2) ** 0.5
            assert step <= 1.0 + 1e-9
        previous = here
    other_seed = RandomWaypoint(["a", "b", "c"], motion, seed=5)
    assert other_seed.positions(1) != RandomWaypoint(["a", "b", "c"], motion, seed=4).positions(1)


def test_percentiles_are_nearest_rank() -> None:
    histogram = Counter({0: 50, 1: 40, 5: 10})
    assert [percentile(histogram, q) for q in (50, 90, 91, 100)] == [0.0, 1.0, 5.0, 5.0]
    assert percentile(Counter(), 50) is None


@pytest.mark.parametrize("flags", [["--ticks", "0"], ["--seeds", "0"], ["--jobs", "-1"]])
def test_bad_counts_are_usage_errors(flags: list[str]) -> None:
    with pytest.raises(SystemExit) as caught:
        main(["run", "x.toml", *flags])
    assert caught.value.code == 2
