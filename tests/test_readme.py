"""The README's and the docs pages' code runs as written: every python block against a
live server, twice (docs/scaling.md's needs Ray: tests/ray_worlds; the recipes' blocks:
tests/test_recipes.py)."""

from __future__ import annotations

import asyncio
import os
import re
import shlex
import sys
from pathlib import Path

import pytest

from commserver.cli import main
from commserver.config import FIELDS, env_name
from tests.reliability.live import ServerThread, robot
from tests.server.harness import running

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
# Pages whose python blocks run elsewhere, against what they need, and where: the
# recipes' in tests/test_recipes.py.
ELSEWHERE = {
    "docs/scaling.md": "tests/ray_worlds/test_cluster.py",  # a local Ray
    "docs/security.md": "tests/server/test_security_doc.py",  # tokens, TLS
    "docs/ip-mode.md": "tests/bridge/test_docs.py",  # root, network namespaces
}
PAGES = [README] + [
    page
    for page in sorted((ROOT / "docs").rglob("*.md"))
    if str(page.relative_to(ROOT)) not in ELSEWHERE and "recipes" not in page.parts
]
BLOCKS = {
    f"{page.relative_to(ROOT)}:{index}": code
    for page in PAGES
    for index, code in enumerate(
        re.findall(r"^```python\n(.*?)^```", page.read_text(), re.MULTILINE | re.DOTALL)
    )
}
WAIT = 60.0  # seconds for a snippet's interpreter to start and finish on a loaded machine


def test_a_page_whose_blocks_run_elsewhere_names_a_test_that_exists() -> None:
    for page, test in ELSEWHERE.items():
        if (ROOT / page).exists():
            assert (ROOT / test).read_text().count(Path(page).name), (page, test)


def test_the_readme_and_the_docs_have_python_blocks() -> None:
    assert sum(1 for where in BLOCKS if where.startswith("README.md:")) >= 3
    assert sum(1 for where in BLOCKS if where.startswith("docs/")) >= 2


@pytest.mark.parametrize("where", sorted(BLOCKS))
async def test_a_documented_python_block_runs_twice_against_a_live_server(where: str) -> None:
    code = BLOCKS[where]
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


CHEAT_SHEET = next(
    block
    for block in re.findall(r"^```sh\n(.*?)^```", README.read_text(), re.MULTILINE | re.DOTALL)
    if "commserver ctl list_ops" in block
)
CTL_LINES = [
    shlex.split(line.split("  #")[0])[1:]
    for line in CHEAT_SHEET.splitlines()
    if line.startswith("commserver ctl ")
]


def test_every_cheat_sheet_line_runs_against_a_live_server(
    capsys: pytest.CaptureFixture[str],
) -> None:
    # With robots r1 and r2 connected, as the README says; each line exits 0.
    with ServerThread() as live, robot(live.port("robot"), "r1"), robot(live.port("robot"), "r2"):
        port = str(live.port("control"))
        for args in CTL_LINES:
            assert main([*args, "--port", port]) == 0, (args, capsys.readouterr().err)
    assert len(CTL_LINES) >= 20


def test_the_configuration_table_has_a_row_for_every_field() -> None:
    # The table is prose, so it is checked against the one field table, not copied from it.
    rows = re.findall(
        r"^\| `--([a-z-]+)` \| `(COMMSERVER_[A-Z_]+)` \| `([a-z_]+)` \|",
        (ROOT / "docs" / "configuration.md").read_text(),
        re.MULTILINE,
    )
    assert sorted(rows) == sorted((name.replace("_", "-"), env_name(name), name) for name in FIELDS)
