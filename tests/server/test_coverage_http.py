"""GET /api/coverage over a live server: the grid of a placed robot, and its errors."""

from __future__ import annotations

import math

import aiohttp
import pytest

from tests.server.harness import Sim
from tests.server.test_http import call, web

__all__ = ["web"]  # the fixture, shared with test_http


async def test_the_grid_matches_the_closed_form_at_three_cells(
    web: tuple[Sim, aiohttp.ClientSession],
) -> None:
    sim, session = web
    await sim.robot("tx")
    await sim.robot("rx")
    await sim.step(positions={"tx": [10.0, 20.0], "rx": [60.0, 20.0]})
    panel = await sim.control()
    await panel.request(
        "set_path_loss", params={"kind": "log_distance", "exponent": 2.0, "ref_loss_db": 30.0}
    )
    await panel.request("set_robot_path_loss", name="tx", params={"tx_power_dbm": 5.0})
    status, grid = await call(
        session, "GET", "/api/coverage?robot=tx&x0=0&y0=0&x1=100&y1=40&cols=20&rows=8"
    )
    assert status == 200
    for col, row in ((0, 0), (7, 3), (19, 7)):
        x, y = 5 * col + 2.5, 5 * row + 2.5
        power = 5.0 - (30.0 + 20.0 * math.log10(max(math.hypot(x - 10, y - 20), 1.0)))
        assert grid["rx_power_dbm"][row][col] == pytest.approx(power, abs=1e-3)
        assert grid["delivery_prob"][row][col] == (1.0 if power >= -90.0 else 0.0)
    assert (grid["origin"], grid["robot"], grid["obstructions"]) == ([10.0, 20.0], "tx", [])


async def test_coverage_errors_name_what_was_wrong(
    web: tuple[Sim, aiohttp.ClientSession],
) -> None:
    sim, session = web
    await sim.robot("tx")
    await sim.robot("nowhere")
    await sim.step(positions={"tx": [0.0, 0.0]})
    cases = {
        "/api/coverage": ("invalid_args", "?robot=NAME"),
        "/api/coverage?robot=ghost": ("unknown_robot", "ghost"),
        "/api/coverage?robot=nowhere": ("invalid_args", "no position"),
        "/api/coverage?robot=tx": ("invalid_args", "path_loss.kind is off"),
        "/api/coverage?robot=tx&cols=0": ("invalid_args", "cols: must be 1 to 200"),
        "/api/coverage?robot=tx&cols=x": ("invalid_args", "cols: must be an integer"),
        "/api/coverage?robot=tx&x0=1": ("invalid_args", "x0, y0, x1, y1"),
        "/api/coverage?robot=tx&x0=0&y0=0&x1=inf&y1=1": ("invalid_args", "finite"),
        "/api/coverage?robot=tx&world=nope": ("unknown_world", "nope"),
    }
    for path, (code, words) in cases.items():
        status, body = await call(session, "GET", path)
        assert (status >= 400, body["error"]["code"]) == (True, code), path
        assert words in body["error"]["message"], path
