"""The experiments package drives the core without I/O: only its edges reach further."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "src" / "commserver" / "experiments"
PURE = ["locate", "model", "scenario", "timeline", "motion", "traffic", "metrics", "batch"]
FORBIDDEN = {"asyncio", "socket", "selectors", "threading", "multiprocessing", "concurrent"}


def imports(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


@pytest.mark.parametrize("module", PURE)
def test_scenario_parsing_and_the_batch_runner_do_no_io(module: str) -> None:
    found = imports(PACKAGE / f"{module}.py")
    assert {name.split(".")[0] for name in found} & FORBIDDEN == set()
    assert not any(name.startswith(("commserver.server", "commserver.client")) for name in found)
