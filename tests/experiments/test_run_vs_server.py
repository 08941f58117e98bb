"""scripts/run_vs_server.py in its quick mode: the batch run and ``serve --scenario`` over
TCP deliver the same number of copies of the performance scenario."""

from __future__ import annotations

import runpy
from pathlib import Path

import pytest

SCRIPT = Path(__file__).parents[2] / "scripts" / "run_vs_server.py"


def test_quick_mode_delivers_the_same_copies_both_ways(capsys: pytest.CaptureFixture[str]) -> None:
    main = runpy.run_path(str(SCRIPT))["main"]
    assert main(["--robots", "60", "--ticks", "4"]) == 0
    out = capsys.readouterr().out
    assert "(the same)" in out
    assert "x faster in batch" in out
