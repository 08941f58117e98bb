"""The README's code runs as written: every python block against a live server, twice."""

from __future__ import annotations

import asyncio
import os
import re
import sys
from pathlib import Path

import pytest

from tests.server.harness import running

README = Path(__file__).resolve().parents[1] / "README.md"
BLOCKS = re.findall(r"^```python\n(.*?)^```", README.read_text(), re.MULTILINE | re.DOTALL)
WAIT = 60.0  # seconds for a snippet's interpreter to start and finish on a loaded machine


def test_the_readme_has_python_blocks() -> None:
    assert len(BLOCKS) >= 3


@pytest.mark.parametrize("code", BLOCKS, ids=lambda code: code.split("import ")[2].split()[0])
async def test_a_readme_python_block_runs_twice_against_a_live_server(code: str) -> None:
    # Twice: a snippet that only works on a fresh server (a hard-coded tick) fails.
    async with running() as sim:
        ports = {f"COMMSERVER_{e.upper()}_PORT": str(p) for e, p in sim.server.ports.items()}
        for _run in range(2):
            process = await asyncio.create_subprocess_exec(
                sys.executable,
                "-c",
                code,
                env={**os.environ, **ports},
                stdout=asyncio.subprocess.PIPE,
                stderr=asyncio.subprocess.PIPE,
            )
            out, err = await asyncio.wait_for(process.communicate(), WAIT)
            assert process.returncode == 0, err.decode()
            assert out, "every snippet prints what it shows"
