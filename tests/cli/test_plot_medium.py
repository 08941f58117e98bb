"""scripts/plot_medium.py draws the README's medium figure from real runs."""

from __future__ import annotations

import importlib.util
import math
import subprocess
import sys
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[2]


def plot_module() -> ModuleType:
    path = ROOT / "scripts" / "plot_medium.py"
    spec = importlib.util.spec_from_file_location("plot_medium", path)
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_quick_plot_writes_a_png(tmp_path: Path) -> None:
    out = tmp_path / "medium.png"
    script = [
        sys.executable,
        str(ROOT / "scripts" / "plot_medium.py"),
        "--quick",
        "--out",
        str(out),
    ]
    result = subprocess.run(script, capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 0, result.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_points_are_the_models_own() -> None:
    plot = plot_module()
    assert plot.throughput(4, 50) == 4 * plot.BITS  # under R: all of it, every tick
    assert plot.throughput(30, 50) == plot.RATE  # over R: exactly R once saturated
    n, q, ticks = 10, 0.1, 2000
    p = n * q * (1 - q) ** (n - 1)
    assert abs(plot.aloha(n, q, ticks) - p) <= 4 * math.sqrt(p * (1 - p) / ticks)  # 4 s.e.
