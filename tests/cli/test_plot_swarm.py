"""scripts/plot_swarm.py draws the swarm's scaling curves from a real run."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from tests.cli.plot_script import SCRIPTS, run_quick

PNG = b"\x89PNG\r\n\x1a\n"


def test_quick_plot_runs_the_swarm_and_writes_a_png(tmp_path: Path) -> None:
    out = tmp_path / "swarm.png"
    result = run_quick("plot_swarm", out)
    assert result.returncode == 0, result.stderr
    assert out.read_bytes()[:8] == PNG


def test_plot_from_a_saved_run(tmp_path: Path) -> None:
    # A saved run's shape (as bench --swarm --json writes it), one size late.
    sizes = [
        {"robots": n, "server_cpu_us_per_copy": c, "server_cpu_us_per_in_range_copy": 2 * c,
         "tick_ack_ms_p50": p, "tick_ack_ms_p99": 2 * p, "real_time": p < 50}
        for n, c, p in ((250, 1.0, 5.0), (500, 1.2, 90.0))
    ]  # fmt: skip
    saved = tmp_path / "swarm.json"
    saved.write_text(json.dumps({"load_before": [1.0, 1.0, 1.0], "sizes": sizes}))
    out = tmp_path / "from.png"
    script = [
        sys.executable,
        str(SCRIPTS / "plot_swarm.py"),
        "--from",
        str(saved),
        "--out",
        str(out),
    ]
    result = subprocess.run(script, capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 0, result.stderr
    assert out.read_bytes()[:8] == PNG
