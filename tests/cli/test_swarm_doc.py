"""docs/swarm.md's commands run as written (the swarm and its figure, in their
quick mode) or name only flags the benchmark has (the valgrind ones, minutes long)."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "swarm.md"


def commands() -> list[list[str]]:
    """Every command of the page's sh blocks, comments dropped."""
    blocks = re.findall(r"^```sh\n(.*?)^```", DOC.read_text(), re.MULTILINE | re.DOTALL)
    lines = [line.split("  #")[0].strip() for block in blocks for line in block.splitlines()]
    return [shlex.split(line) for line in lines if line and not line.startswith("#")]


def test_every_command_is_a_script_of_the_repository() -> None:
    found = commands()
    assert found, "the page has no commands"
    for words in found:
        assert words[0] == "python", words
        assert (ROOT / words[1]).is_file(), words


def test_the_benchmark_knows_every_flag_the_page_uses() -> None:
    help_text = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "bench.py"), "--help"],
        capture_output=True, text=True, timeout=120, check=True,
    ).stdout  # fmt: skip
    for words in commands():
        if words[1] == "scripts/bench.py":
            for flag in (w for w in words[2:] if w.startswith("--")):
                assert flag in help_text, (flag, words)


@pytest.mark.timeout(300)
def test_the_swarm_and_its_figure_run_as_written(tmp_path: Path) -> None:
    # The page's swarm command, then its plot from that run; --quick keeps it short.
    swarm = next(w for w in commands() if "--swarm" in w)
    plot = next(w for w in commands() if w[1] == "scripts/plot_swarm.py")
    for words in (swarm, plot):
        args = [sys.executable, str(ROOT / words[1]), *words[2:]]
        if words is swarm:
            args.append("--quick")
        else:
            args += ["--out", str(tmp_path / "swarm.png")]
        result = subprocess.run(
            args, cwd=tmp_path, capture_output=True, text=True, timeout=240, check=False
        )
        assert result.returncode == 0, result.stderr
    assert (tmp_path / "swarm.png").read_bytes()[:4] == b"\x89PNG"
