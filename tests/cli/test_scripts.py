"""scripts/demo and scripts/serve install only when they must."""

from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
WAIT = 300  # seconds: a first install on a loaded machine may run pip for minutes


def run(script: str, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        ["bash", str(ROOT / "scripts" / script), *args],
        capture_output=True,
        text=True,
        timeout=WAIT,
        check=True,
    )


def test_a_second_run_does_not_reinstall() -> None:
    # It used to upgrade pip and reinstall the package on every run: 6 s for a 1 s demo.
    run("serve", "--help")  # installs if this venv never had the stamp
    again = run("serve", "--help")
    assert "installing" not in again.stderr
    assert "--robot-port" in again.stdout
