"""``scripts/bench.py --ip-mode`` prints its rows and leaves no namespace behind (the
figures themselves are the benchmark's, not asserted here)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from tests.bridge.conftest import netns_unavailable

BENCH = Path(__file__).resolve().parents[2] / "scripts" / "bench.py"


def test_the_ip_mode_rows() -> None:
    if reason := netns_unavailable():
        pytest.skip(reason)
    done = subprocess.run(
        [sys.executable, str(BENCH), "--ip-mode", "--quick"],
        capture_output=True,
        text=True,
        timeout=110,
    )
    assert done.returncode == 0, done.stderr
    assert re.search(r"ping round trip avg \(ms\) +[\d.]+ +[\d.]+", done.stdout), done.stdout
    assert re.search(r"added latency per packet \(ms\) +-?[\d.]+", done.stdout), done.stdout
    assert re.search(r"UDP datagrams/s while received +\d+ +\d+", done.stdout), done.stdout
    listed = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    assert "csb-" not in listed
    assert "csbv-" not in listed
