"""Sweeps: every (setting, seed) row, the same CSV from one worker or a pool, and plots."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import pytest

from commserver.experiments.plot import band, plot_sweep
from commserver.experiments.scenario import ScenarioError
from commserver.experiments.sweep import parse_axis, plan, run_jobs, tidy_rows, write_csv

DATA = {
    "scenario": {"ticks": 15},
    "system": {"range": 25.0, "delay": 0},
    "fleet": {"count": 12},
    "motion": {"box": [60.0, 60.0]},
    "traffic": [{"pattern": "broadcast", "every": 1, "size": 4}],
}


def sweep_csv(workers: int, seeds: list[int]) -> str:
    axes = [parse_axis("delay=0,2"), parse_axis("prob=50,100")]
    settings, jobs = plan(DATA, axes, seeds, "s.toml", Path(), None)
    out = io.StringIO()
    write_csv(tidy_rows(settings, run_jobs(jobs, workers)), out)
    return out.getvalue()


def test_a_sweep_writes_one_row_per_setting_and_seed_the_same_from_a_pool() -> None:
    serial = sweep_csv(1, [3, 4, 5])
    rows = list(csv.DictReader(io.StringIO(serial)))
    assert [(r["delay"], r["prob"], r["seed"]) for r in rows] == [
        (d, p, s) for d in ("0", "2") for p in ("50", "100") for s in ("3", "4", "5")
    ]
    assert "seconds" not in rows[0]  # wall-clock figures would make the CSV differ
    undelayed = [r for r in rows if r["delay"] == "0"]  # with delay 2 the last copies pend
    ratios = {
        p: [float(r["in_range_delivery_ratio"]) for r in undelayed if r["prob"] == p]
        for p in ("50", "100")
    }
    assert all(v == 1.0 for v in ratios["100"])
    # ~1,000 copies in range per run at 50%: 0.3-0.7 is over 10 sigma from 0.5
    assert all(0.3 < v < 0.7 for v in ratios["50"])
    assert sweep_csv(2, [3, 4, 5]) == serial


def test_a_setting_the_model_refuses_is_named_before_any_run() -> None:
    with pytest.raises(ScenarioError, match=r"with delay=-1: .*system.delay: delay: must be"):
        plan(DATA, [parse_axis("delay=1,-1")], [0], "s.toml", Path(), None)
    with pytest.raises(ScenarioError, match="expected name=v1,v2"):
        parse_axis("delay")


def test_a_mistyped_sweep_name_is_refused_with_the_nearest_setting() -> None:
    with pytest.raises(
        ScenarioError, match=r"--sweep rang: no such setting \(did you mean 'range'\?\)"
    ):
        parse_axis("rang=10,20")
    with pytest.raises(ScenarioError, match=r"system.rang: no such key \(did you mean 'range'\?\)"):
        plan(DATA, [parse_axis("system.rang=10")], [0], "s.toml", Path(), None)


def test_sweeps_reach_arrays_by_index() -> None:
    axis = parse_axis("traffic.0.every=1,5")
    settings, jobs = plan(DATA, [axis], [0], "s.toml", Path(), None)
    assert [j.data["traffic"][0]["every"] for j in jobs] == [1, 5]
    assert settings == [{"traffic.0.every": 1}, {"traffic.0.every": 5}]


def test_band_is_the_t_interval_of_the_mean() -> None:
    mean, half = band([1.0, 2.0, 3.0])
    assert (mean, round(half, 3)) == (2.0, 2.484)  # t(0.975, 2) = 4.303, s = 1
    assert band([5.0]) == (5.0, 0.0)


def test_plots_are_written_per_swept_setting(tmp_path: Path) -> None:
    rows = list(csv.DictReader(io.StringIO(sweep_csv(1, [0, 1]))))
    typed = [{k: float(v) if v else None for k, v in r.items()} for r in rows]
    written = plot_sweep(typed, ["delay", "prob"], tmp_path / "fig")
    assert [p.name for p in written] == ["fig-delay.png", "fig-prob.png"]
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in written)
