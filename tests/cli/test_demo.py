"""``commserver demo`` as a user runs it: piped, bounded, and with its argument checked."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from commserver.cli import main

PYTHON = [sys.executable, "-m", "commserver"]
WAIT = 60  # seconds for a 1 s demo on a loaded 2-core machine


def test_demo_piped_into_head_ends_without_a_traceback() -> None:
    # Item 9.11: `commserver demo | head -1` ended in a BrokenPipeError traceback.
    process = subprocess.Popen(
        [*PYTHON, "demo"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},  # the first line comes at once
    )
    assert process.stdout is not None
    assert process.stderr is not None
    first = process.stdout.readline()
    process.stdout.close()  # what head does after its line; the demo goes on printing
    _out, err = process.communicate(timeout=WAIT)
    assert first.startswith(b"commserver demo"), first
    assert b"Traceback" not in err, err.decode()
    assert b"BrokenPipe" not in err, err.decode()
    assert process.returncode == 0


@pytest.mark.parametrize("ticks", ["0", "-2", "two"])
def test_demo_refuses_a_tick_count_below_one(
    ticks: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exited:
        main(["demo", "--ticks", ticks])
    assert exited.value.code == 2
    assert "--ticks" in capsys.readouterr().err


def test_demo_runs_exactly_the_ticks_asked_for() -> None:
    result = subprocess.run(
        [*PYTHON, "demo", "--ticks", "2"], capture_output=True, text=True, timeout=WAIT, check=True
    )
    headings = [line.split()[2] for line in result.stdout.splitlines() if line.startswith("== ")]
    assert headings == ["1", "2"]
