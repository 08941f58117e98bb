"""scripts/trace_figure.py draws the README's trace figure from a real, traced demo run."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_the_demo_is_traced_replayed_and_drawn(tmp_path: Path) -> None:
    out = tmp_path / "matrix.png"
    report = tmp_path / "report"
    script = [sys.executable, str(ROOT / "scripts" / "trace_figure.py"), "--ticks", "4"]
    script += ["--out", str(out), "--report", str(report)]
    result = subprocess.run(script, capture_output=True, text=True, timeout=240, check=False)
    assert result.returncode == 0, result.stderr
    assert "replayed identically" in result.stdout
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (report / "index.html").exists()


def test_the_readme_figure_is_in_the_repository() -> None:
    assert "(trace-link-matrix.png)" in (ROOT / "docs" / "tracing.md").read_text()
    assert (ROOT / "docs" / "trace-link-matrix.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_cost_breakdown_script_runs() -> None:
    script = [sys.executable, str(ROOT / "scripts" / "trace_cost_breakdown.py")]
    script += ["--messages", "200", "--rounds", "1"]
    result = subprocess.run(script, capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 0, result.stderr
    for name in ("core alone", "core + any sink", "traced (loop)", "writer thread"):
        assert name in result.stdout
