"""The swarm workload (--swarm --quick) and the C relay (--c-relay) run, and their
counts add up; no timing is asserted (figures are the benchmark's, not the suite's)."""

from __future__ import annotations

import functools
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from commserver.bench import c_relay

ROOT = Path(__file__).resolve().parents[2]


def run_bench(*args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "bench.py"), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


def test_quick_swarm_reports_every_size_and_its_counts_add_up(tmp_path: Path) -> None:
    out = tmp_path / "swarm.json"
    result = run_bench("--swarm", "--quick", "--json", str(out))
    assert result.returncode == 0, result.stderr
    document = json.loads(out.read_text())
    sizes = document["sizes"]
    assert [s["robots"] for s in sizes] == [20, 40]
    for s in sizes:
        n, ticks = s["robots"], s["ticks"]
        # Every robot broadcast once per tick, and the server accepted each one.
        assert s["sent"] == s["accepted"] == n * ticks, s
        # A broadcast makes a copy for every other robot (out of range ones included,
        # dropped as out_of_range), and the server's identity holds over the run.
        assert s["created"] == s["accepted"] * (n - 1), s
        assert s["created"] == s["delivered"] + s["pending"] + sum(s["dropped"].values()), s
        assert s["pending"] == 0, s  # the two closing ticks handed everything out
        # The drivers received exactly what the server delivered.
        assert s["received"] == s["delivered"] > 0, s
        # The profile was on: range, shadowed path loss and burst loss each dropped some.
        assert s["dropped"]["out_of_range"] > 0, s
        assert s["dropped"]["burst_loss"] > 0, s
        assert s["in_range"] == s["created"] - s["dropped"]["out_of_range"], s
        assert s["slow_consumer_drops"] == s["dropped"].get("slow_consumer", 0), s
        assert 0 <= s["ticks_held"] <= ticks
        assert s["real_time"] == (s["ticks_held"] == ticks)
        for key in ("server_cpu_us_per_copy", "deliveries_per_s", "tick_ack_ms_p50"):
            assert math.isfinite(s[key]), (key, s)
            assert s[key] > 0, (key, s)
        assert s["tick_ack_ms_p50"] <= s["tick_ack_ms_p99"] <= s["tick_ack_ms_max"], s
    assert "largest swarm held in real time" in result.stdout
    assert "load average" in result.stdout
    from commserver.core import draws  # the suite's interpreter and environment: the bench's

    assert document["draws"] == ("C" if draws.COMPILED else "pure Python")
    assert f"keyed draws: {document['draws']};" in result.stdout


def test_quick_swarm_without_the_radio_drops_by_range_only(tmp_path: Path) -> None:
    """--no-radio: the same robots, range and traffic, the radio profile off; the
    delivery path's own cost, beside the radio-on table."""
    out = tmp_path / "swarm.json"
    result = run_bench("--swarm", "--quick", "--no-radio", "--robots", "20", "--json", str(out))
    assert result.returncode == 0, result.stderr
    document = json.loads(out.read_text())
    assert document["radio"] is False
    [s] = document["sizes"]
    assert set(s["dropped"]) <= {"out_of_range"}, s
    assert s["dropped"]["out_of_range"] > 0, s
    assert s["received"] == s["delivered"] == s["in_range"] > 0, s


def test_swarm_neighbourhood_is_sized_for_twenty() -> None:
    from commserver.bench import swarm

    for n in (250, 2000):
        density = n / swarm.side(n) ** 2
        assert density * math.pi * swarm.RANGE**2 == pytest.approx(swarm.NEIGHBOURS)


def test_c_relay_runs_beside_both_servers(tmp_path: Path) -> None:
    if c_relay.compiler() is None:
        pytest.skip("no C compiler: the benchmark skips the C relay the same way")
    out = tmp_path / "crelay.json"
    result = run_bench("--c-relay", "--quick", "--json", str(out))
    assert result.returncode == 0, result.stderr
    document = json.loads(out.read_text())
    assert document["columns"] == ["commserver", "python relay", "c relay"]
    assert document["skipped"] is None
    for figure in ("1 p2p deliveries/s", "2 broadcast deliveries/s"):
        assert all(v > 0 for v in document["rows"][figure]), figure  # every target delivered
    assert "c relay" in result.stdout


def test_c_relay_is_skipped_with_a_reason_without_a_compiler(tmp_path: Path) -> None:
    # PATH without any compiler: the build names why, and the run goes on without it.
    env = dict(os.environ, PATH=str(tmp_path))
    code = (
        "import sys; from pathlib import Path; from commserver.bench import c_relay;"
        "print(c_relay.build(Path(sys.argv[1])))"
    )
    result = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    )
    assert "no C compiler" in result.stdout
    assert not (tmp_path / "relay").exists()


@pytest.mark.timeout(300)  # valgrind's start-up on a loaded machine (the C relay's is quick)
async def test_c_relay_instruction_count_is_a_plausible_per_delivery_figure(
    tmp_path: Path,
) -> None:
    if c_relay.compiler() is None:
        pytest.skip("no C compiler: the benchmark skips the C relay the same way")
    from commserver.bench import instructions
    from commserver.bench.workloads import QUICK

    instructions.valgrind()
    binary = c_relay.build(tmp_path)
    assert isinstance(binary, Path), binary
    p2p = instructions.workloads(QUICK, 30)[0]
    launch = functools.partial(c_relay.c_target, binary)
    count = await instructions.per_delivery(None, p2p, "asyncio", launch)
    # Parsing a frame's map and one send() in user space: hundreds of instructions;
    # the Python relay needs ~16k, so a count outside 100..10k means the difference
    # of the two runs went wrong.
    assert 100 < count < 10_000, count
