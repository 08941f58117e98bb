"""docs/realism.md as written: its code runs, its table is the checked-in ns-3 data and
commserver's model, and its figure is a PNG beside it."""

from __future__ import annotations

import csv
import math
import os
import re
import shlex
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from commserver import profiles
from commserver.core.radio import curves

ROOT = Path(__file__).resolve().parents[2]
DOC = (ROOT / "docs" / "realism.md").read_text()
WAIT = 600.0  # seconds: validate-ns3 --quick compiles two ns-3 programs on a loaded machine
ENV = {**os.environ, "PYTHON": sys.executable, "PYTHONPATH": str(ROOT / "src")}


def blocks(language: str) -> list[str]:
    return re.findall(rf"^```{language}\n(.*?)^```", DOC, re.MULTILINE | re.DOTALL)


def test_the_python_block_prints_the_profiles_curve_at_104_5_m() -> None:
    (code,) = blocks("python")
    done = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=WAIT,
        env=ENV,
        check=True,
    )
    radio = tomllib.loads(profiles.text("wifi-a-6mbps") or "")["radio"]
    radio["reception"]["preamble_detection"] = False
    values = curves.resolved(radio)
    expected = [round(curves.share(values, 104.5, size), 3) for size in (32, 64, 256, 1024)]
    assert done.stdout.strip() == str(expected)


SH_LINES = [line.split("  #")[0] for line in blocks("sh")[0].splitlines()]


@pytest.mark.timeout(WAIT)
@pytest.mark.parametrize("line", SH_LINES)
def test_a_shell_line_runs_as_written(line: str) -> None:
    argv = shlex.split(line)
    if argv[0] == "python":
        argv[0] = sys.executable
    elif argv[0] == "scripts/validate-ns3" and (
        shutil.which("pkg-config") is None
        or subprocess.run(["pkg-config", "--exists", "ns3-wifi"], check=False).returncode
    ):
        pytest.skip("ns-3 is not installed: apt-get install -y libns3-dev libgsl-dev")
    done = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=WAIT, env=ENV)
    assert done.returncode == 0, done.stderr
    assert "| gate | fading |" in done.stdout  # every line prints the comparison


def doc_rows() -> list[list[str]]:
    section = DOC.split("<!-- ns3-table:start -->")[1].split("<!-- ns3-table:end -->")[0]
    return [
        [cell.strip() for cell in line.strip("|").split("|")]
        for line in section.strip().splitlines()[2:]
        if line.startswith("| ")
    ]


def test_the_table_is_the_ns3_data_and_commserver_s_model() -> None:
    with (ROOT / "tests" / "core" / "data" / "ns3_wifi_a_6mbps.csv").open() as f:
        data = list(csv.DictReader(f))
    rows = doc_rows()
    assert len(rows) == len(data)
    for row, cells in zip(data, rows, strict=True):
        gate, fading, payload, distance, ns3, expected, run, _gap = cells
        assert (gate, fading, payload) == (row["gate"], row["fading"], row["payload_bytes"])
        assert float(distance) == float(row["distance_m"])
        assert float(ns3) == pytest.approx(int(row["received"]) / int(row["sent"]), abs=5e-5)
        radio = tomllib.loads(profiles.text("wifi-a-6mbps") or "")["radio"]
        radio["reception"]["preamble_detection"] = gate == "on"
        if fading == "nakagami1":
            radio["path_loss"].update(fading="nakagami", nakagami_m=1.0)
        p = curves.share(curves.resolved(radio), float(distance), int(payload))
        assert float(expected) == pytest.approx(p, abs=5e-5)
        # the run's 4,000 messages: within 4 standard errors of the model (and rounding)
        assert abs(float(run) - p) <= 4 * math.sqrt(p * (1 - p) / 4000) + 5e-5


def test_the_figure_is_beside_the_page() -> None:
    assert "](realism.png)" in DOC
    assert (ROOT / "docs" / "realism.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
