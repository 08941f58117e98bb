"""scripts/plot_medium.py draws the README's medium figure from real runs."""

from __future__ import annotations

import math
from pathlib import Path

from tests.cli.plot_script import plot_module, run_quick


def test_quick_plot_writes_a_png(tmp_path: Path) -> None:
    out = tmp_path / "medium.png"
    result = run_quick("plot_medium", out)
    assert result.returncode == 0, result.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_points_are_the_models_own() -> None:
    plot = plot_module("plot_medium")
    assert plot.throughput(4, 50) == 4 * plot.BITS  # under R: all of it, every tick
    assert plot.throughput(30, 50) == plot.RATE  # over R: exactly R once saturated
    n, q, ticks = 10, 0.1, 2000
    p = n * q * (1 - q) ** (n - 1)
    assert abs(plot.aloha(n, q, ticks) - p) <= 4 * math.sqrt(p * (1 - p) / ticks)  # 4 s.e.
