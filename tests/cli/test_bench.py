"""The benchmark harness runs (--quick) and reports sane figures; no timing is asserted."""

from __future__ import annotations

import json
import math
import os
import re
import select
import signal
import subprocess
import sys
from pathlib import Path

import pytest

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
    assert workloads == {"1", "2", "3", "4", "5", "6", "7", "8", "9"}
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
    medium = {row["figure"]: row["commserver"] for row in rows if row["workload"].startswith("9")}
    assert 0 < medium["in range: delivered"] <= 1  # the medium was on, some got through
    assert 0 <= medium["in range: collided"] < 1  # a quick run has one sender a tick
    assert medium["tick ms to ack (median)"] > 0


def run_bench(*args: str, timeout: float) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "bench.py"), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


@pytest.mark.timeout(900)  # valgrind: a minute alone, several on a loaded machine
def test_quick_instruction_count_is_a_plausible_per_delivery_figure(tmp_path: Path) -> None:
    # A tiny cachegrind run (300 and 900 p2p deliveries, commserver and the relay; 2
    # and 6 ticks of 500 positions) so --instructions never rots; valgrind makes
    # Python ~50x slower, hence the bound.
    out = tmp_path / "instructions.json"
    result = run_bench(
        "--instructions", "--quick", "--only", "1,5", "--json", str(out), timeout=900
    )
    assert result.returncode == 0, result.stderr
    rows = {row["workload"].split()[0]: row for row in json.loads(out.read_text())}
    assert sorted(rows) == ["1", "5"]
    p2p = rows["1"]
    assert p2p["figure"] == "instructions/delivery"
    # Python needs thousands of instructions to move one frame; a count outside
    # 1k..1M per delivery would mean the difference of the two runs went wrong.
    assert 1_000 < p2p["commserver"] < 1_000_000, p2p
    assert 1_000 < p2p["relay"] < p2p["commserver"], p2p  # the relay does less
    tick = rows["5"]
    # 500 positions decoded, checked and stored: tens of instructions each at the
    # least, and under 1M each unless the difference of the runs went wrong.
    assert tick["figure"] == "instructions/tick"
    assert 500 * 10 < tick["commserver"] < 500 * 1_000_000, tick
    assert tick["relay"] is None, tick  # the relay has no environment endpoint
    assert "instructions/delivery" in result.stdout


@pytest.mark.timeout(600)  # builds a venv for the other commit first
def test_against_builds_another_commit_and_runs_it_side_by_side(tmp_path: Path) -> None:
    out = tmp_path / "against.json"
    result = run_bench("--quick", "--only", "6", "--against", "HEAD", "--json", str(out),
                       timeout=600)  # fmt: skip
    assert result.returncode == 0, result.stderr
    (row,) = json.loads(out.read_text())
    assert row["against"] > 0, row  # the other build's own server answered
    assert row["vs_against"] == row["commserver"] / row["against"], row
    assert "against " in result.stdout


def test_trace_cost_runs_three_servers_side_by_side() -> None:
    # The figures of a quick run are noise; this checks the run itself: three servers
    # (trace off, on, on with content), each measured, and the traced ones wrote a file.
    import asyncio

    from commserver.bench import trace_cost
    from commserver.bench.workloads import QUICK

    figures = asyncio.run(trace_cost.measure(QUICK, "asyncio", 1))
    assert list(figures) == ["off", "on", "on+content"]
    assert figures["off"]["trace_mb"] == 0.0
    assert 0 < figures["on"]["trace_mb"] < figures["on+content"]["trace_mb"]
    assert "on+content" in trace_cost.table(figures)


def children_reported(bench: subprocess.Popen[str], count: int) -> list[int]:
    """The pids of the first ``count`` children the bench reports starting (stderr)."""
    assert bench.stderr is not None
    pids = []
    for line in bench.stderr:  # blocks until the bench has started the next child
        if match := re.match(r"bench: started \S+ \(pid (\d+)\)", line):
            pids.append(int(match[1]))
            if len(pids) == count:
                return pids
    raise AssertionError(f"the bench ended after starting {pids}")


def gone_within(pid: int, seconds: float) -> bool:
    """Wait on the process itself (a pidfd becomes readable when it exits)."""
    try:
        fd = os.pidfd_open(pid)
    except ProcessLookupError:
        return True  # already exited and reaped
    try:
        readable, _, _ = select.select([fd], [], [], seconds)
        return bool(readable)
    finally:
        os.close(fd)


@pytest.mark.timeout(300)  # --instructions: valgrind's start-up on a loaded machine
@pytest.mark.parametrize(
    ("args", "children"),
    [
        (("--quick", "--only", "6"), 2),  # commserver and the relay
        (("--instructions", "--quick", "--only", "1"), 2),  # two servers under valgrind
    ],
)
def test_a_terminated_bench_leaves_no_child_running(args: tuple[str, ...], children: int) -> None:
    bench = subprocess.Popen(
        [sys.executable, str(ROOT / "scripts" / "bench.py"), *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        pids = children_reported(bench, children)
        bench.send_signal(signal.SIGTERM)
        _out, err = bench.communicate(timeout=120)  # it stops its children first
    finally:
        bench.kill()
    assert bench.returncode == 128 + signal.SIGTERM, err  # it unwound, not died
    # Generous: a server under valgrind needs a while to act on its SIGTERM when loaded.
    assert [pid for pid in pids if not gone_within(pid, 60)] == []
