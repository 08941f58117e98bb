"""bench --worlds runs its three configurations and the idle-world figure (--quick)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_worlds_bench_reports_every_configuration() -> None:
    result = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "bench.py"), "--worlds", "4", "--quick"],
        capture_output=True,
        text=True,
        timeout=300,  # six interpreters start on a loaded 2-core machine
        check=False,
    )
    assert result.returncode == 0, result.stderr
    rows = re.findall(r"^\s+(\d+)\s+(\d+)\s+(\d+)\s+([\d.]+)$", result.stdout, re.MULTILINE)
    assert [(w, p) for w, p, _rate, _cpu in rows] == [("1", "1"), ("4", "1"), ("4", "2")]
    assert all(int(rate) > 0 and float(cpu) > 0 for _w, _p, rate, cpu in rows)
    assert re.search(r"idle world: [\d.]+ MB RSS each", result.stdout)
