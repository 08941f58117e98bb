"""The tracing page's commands (docs/tracing.md) run as written, on a real trace."""

from __future__ import annotations

import re
import shlex
import shutil
from pathlib import Path

import pytest

from commserver.cli import main
from tests.trace.runs import traced_run

README = Path(__file__).resolve().parents[2] / "docs" / "tracing.md"


def trace_lines() -> list[list[str]]:
    section = README.read_text()
    block = re.search(r"```sh\n(.*?)```", section, re.S)
    assert block is not None
    lines = [shlex.split(line, comments=True) for line in block.group(1).splitlines()]
    return [words[1:] for words in lines if words[:2] == ["commserver", "trace"]]


async def test_every_trace_command_of_the_readme_runs(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    await traced_run(tmp_path / "made.trace")
    shutil.copyfile(tmp_path / "made.trace", tmp_path / "run.trace")
    monkeypatch.chdir(tmp_path)
    lines = trace_lines()
    assert len(lines) == 6
    for words in lines:
        assert main(words) == 0, words
    assert (tmp_path / "what-if.trace").exists()
    assert (tmp_path / "report" / "index.html").exists()
    assert (tmp_path / "tables" / "copies.csv").exists()
