"""scripts/bench_panel.py runs (--quick) with every scenario watched as it says; no timing
is asserted (speed belongs in the benchmark's own figures)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_quick_panel_bench_watches_every_scenario() -> None:
    result = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "bench_panel.py"), "--quick", "--json"],
        capture_output=True,
        text=True,
        timeout=240,  # four server processes on a loaded 2-core machine
        check=False,
    )
    assert result.returncode == 0, result.stderr
    rows = {row["scenario"]: row for row in json.loads(result.stdout.splitlines()[-1])}
    assert list(rows) == ["off", "panel", "metrics", "metrics+summary"]
    assert rows["off"]["watcher"] == {}
    # 3 warm-up, 10 paced and 10 flat-out ticks: the panel's socket saw them (the
    # first may come before its subscribe), and polled at least once.
    assert rows["panel"]["watcher"]["tick_events"] >= 20
    assert rows["panel"]["watcher"]["polls"] >= 1
    assert rows["metrics"]["watcher"]["scrapes"] >= 1
    assert rows["metrics+summary"]["watcher"]["tick_events"] >= 20
    for row in rows.values():
        assert row["deliveries_per_s"] > 0
        assert 0 < row["paced_ticks_per_s"] <= 10.5  # paced at 10 ticks/s, never faster
    assert "| panel |" in result.stdout
