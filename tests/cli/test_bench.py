"""The benchmark harness runs (--quick) and reports sane figures; no timing is asserted."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_quick_bench_completes_with_sane_figures(tmp_path: Path) -> None:
    out = tmp_path / "bench.json"
    result = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "bench.py"), "--quick", "--json", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    rows = json.loads(out.read_text())
    workloads = {row["workload"].split()[0] for row in rows}
    assert workloads == {"1", "2", "3", "4", "5", "6", "7"}
    for row in rows:
        assert math.isfinite(row["commserver"]), row
        assert row["commserver"] >= 0, row
        if row["figure"] == "deliveries/s":
            assert min(row["commserver"], row["relay"]) > 0, row
        if row["relay"]:  # CPU time in a quick run may be below the clock's resolution: 0
            assert row["ratio"] == row["commserver"] / row["relay"], row
    assert "p2p throughput" in result.stdout
    radio = {row["figure"]: row["commserver"] for row in rows if row["workload"].startswith("7")}
    assert 0 < radio["delivered share"] < 1  # the radio models were on, and let some through
