"""The coverage grid (core/coverage.py) against the closed forms it maps."""

from __future__ import annotations

import math

import pytest

from commserver.core.coverage import Area, check_area, coverage
from commserver.core.radio import TABLE
from commserver.exceptions import InvalidArgumentError

VALUES = {key: p.default for key, p in TABLE.items()}


def test_log_distance_power_and_logistic_probability_at_three_cells() -> None:
    values = {
        **VALUES,
        "path_loss.kind": "log_distance",
        "path_loss.tx_power_dbm": 10.0,
        "path_loss.ref_loss_db": 40.0,
        "path_loss.exponent": 3.0,
        "reception.kind": "logistic",
        "reception.midpoint_dbm": -70.0,
        "reception.width_db": 4.0,
    }
    area = Area(0.0, 0.0, 100.0, 50.0, 10, 5)  # 10 x 10 cells, centres at 5, 15, ...
    grid = coverage(values, (0.0, 0.0), area)
    for col, row in ((0, 0), (3, 2), (9, 4)):
        x, y = 10 * col + 5, 10 * row + 5
        d = math.hypot(x, y)
        power = 10.0 - (40.0 + 30.0 * math.log10(d / 1.0))
        assert grid["rx_power_dbm"][row][col] == pytest.approx(power, abs=1e-3)  # type: ignore[index]
        p = 1 / (1 + math.exp(-(power + 70.0) / 4.0))
        assert grid["delivery_prob"][row][col] == pytest.approx(p, abs=1e-6)  # type: ignore[index]


def test_threshold_is_a_step_at_the_sensitivity() -> None:
    values = {**VALUES, "path_loss.kind": "log_distance", "reception.sensitivity_dbm": -60.0}
    grid = coverage(values, (0.0, 0.0), Area(0.0, 0.0, 200.0, 1.0, 200, 1))
    power, prob = grid["rx_power_dbm"][0], grid["delivery_prob"][0]  # type: ignore[index]
    assert all((p >= -60.0) == (q == 1.0) for p, q in zip(power, prob, strict=True))
    assert 0 < sum(prob) < 200  # both sides of the step are on the grid


def test_path_loss_off_and_bad_areas_are_clear_errors() -> None:
    with pytest.raises(InvalidArgumentError, match=r"path_loss\.kind is off"):
        coverage(VALUES, (0.0, 0.0), Area(0.0, 0.0, 1.0, 1.0, 1, 1))
    with pytest.raises(InvalidArgumentError, match="x1 > x0"):
        check_area(1.0, 0.0, 1.0, 1.0, 2, 2)
    with pytest.raises(InvalidArgumentError, match="cols: must be 1 to 200"):
        check_area(0.0, 0.0, 1.0, 1.0, 201, 2)
    with pytest.raises(InvalidArgumentError, match="y0: must be a finite"):
        check_area(0.0, math.nan, 1.0, 1.0, 2, 2)
