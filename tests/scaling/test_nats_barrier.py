"""The sharded tick barrier prototype (scripts/nats_barrier.py) runs a few ticks end to end."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "nats_barrier.py"


def run_barrier(*args: str) -> dict[str, object]:
    if shutil.which("nats-server") is None:
        pytest.skip("nats-server is not installed (apt-get install nats-server)")
    # 120 s: the script bounds each step by 30 s itself; this only stops a hung child.
    done = subprocess.run(
        [sys.executable, str(SCRIPT), *args], capture_output=True, text=True, timeout=120
    )
    # The whole stderr in the message: a shard's traceback is the only account of a failure.
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""
    result: dict[str, object] = json.loads(done.stdout)
    return result


def test_two_shards_deliver_exactly_what_one_process_delivers() -> None:
    result = run_barrier("--shards", "2", "--ticks", "20", "--robots", "60", "--seed", "3")
    assert result["same_as_one_shard"] is True
    assert (result["ticks"], result["shards"]) == (20, 2)
    # 60 robots, range 30 on a 1000 m line: the border sees 2 senders each way per tick.
    assert result["border_messages_per_tick"] == 4.0
    assert isinstance(result["delivered"], int)
    assert result["delivered"] > 0


def test_three_shards_agree_too_and_the_barrier_is_timed() -> None:
    result = run_barrier("--shards", "3", "--ticks", "12", "--robots", "45", "--seed", "11")
    assert result["same_as_one_shard"] is True
    barrier = result["barrier_ms_median"]
    assert isinstance(barrier, float)
    assert barrier > 0


def test_a_longer_delay_exchanges_once_per_window_and_still_agrees() -> None:
    args = ("--shards", "2", "--ticks", "13", "--robots", "45", "--delay", "3")
    result = run_barrier(*args)
    assert result["same_as_one_shard"] is True
    # 13 ticks in windows of 3: exchanges after ticks 2, 5, 8, 11 and the last one, 12.
    assert (result["window_ticks"], result["exchanges"]) == (3, 5)


def test_fewer_than_two_shards_is_a_usage_error() -> None:
    done = subprocess.run(
        [sys.executable, str(SCRIPT), "--shards", "1"], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 2
    assert "--shards must be at least 2" in done.stderr
