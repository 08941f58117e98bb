"""scripts/plot_radio.py draws the README's figure from a real run of each loss model."""

from __future__ import annotations

import math
from pathlib import Path

from tests.cli.plot_script import plot_module, run_quick


def test_quick_plot_writes_a_png(tmp_path: Path) -> None:
    out = tmp_path / "radio.png"
    result = run_quick("plot_radio", out)
    assert result.returncode == 0, result.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_curves_are_the_models_own() -> None:
    plot = plot_module("plot_radio")
    n = 2000
    thesis = plot.MODELS["thesis: range 500, probability 80"]
    share = plot.delivered_share(thesis, 100.0, n)
    assert abs(share - 0.8) <= 4 * math.sqrt(0.8 * 0.2 / n)  # 4 standard errors
    assert plot.delivered_share(thesis, 600.0, 50) == 0.0
    threshold = plot.MODELS["log-distance, threshold -90 dBm"]
    # 20 - (40 + 25 log10 d) >= -90  <=>  d <= 10 ** 2.8 (about 631)
    assert plot.delivered_share(threshold, 620.0, 50) == 1.0
    assert plot.delivered_share(threshold, 640.0, 50) == 0.0
