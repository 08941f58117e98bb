"""The tiers: the core and the protocol do no I/O, keep no clock and draw no global random."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "commserver"
FORBIDDEN = {"asyncio", "socket", "selectors", "time", "random", "threading", "datetime"}


def imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


@pytest.mark.parametrize(
    "path",
    sorted((SRC / "core").rglob("*.py")) + sorted((SRC / "protocol").rglob("*.py")),
    ids=lambda p: f"{p.parent.name}/{p.name}",
)
def test_sans_io_tiers_import_no_io(path: Path) -> None:
    assert imported_modules(path) & FORBIDDEN == set()


def test_core_does_not_depend_on_the_protocol_or_server() -> None:
    for path in (SRC / "core").rglob("*.py"):
        text = path.read_text()
        assert "commserver.protocol" not in text, path
        assert "commserver.server" not in text, path


def test_the_cli_and_the_demo_do_not_import_each_other() -> None:
    # Rendering lives in commserver.render, which both use.
    assert "commserver.demo" not in imported_names(SRC / "cli.py", top_level_only=True)
    assert "commserver.cli" not in imported_names(SRC / "demo.py", top_level_only=False)


def imported_names(path: Path, *, top_level_only: bool) -> set[str]:
    """Full module names imported by a file (at module level only, if asked: the CLI
    imports its subcommands lazily, inside functions)."""
    tree = ast.parse(path.read_text())
    nodes = tree.body if top_level_only else list(ast.walk(tree))
    names: set[str] = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


@pytest.mark.parametrize(
    "path",
    [p for p in sorted((SRC / "trace").glob("*.py")) if p.name != "cli.py"],
    ids=lambda p: f"trace/{p.name}",
)
def test_the_trace_records_and_replay_do_no_io(path: Path) -> None:
    # The trace's recorder, replay and readers are sans I/O (files are opened by the
    # CLI); the file writer, with its thread, is at the server's edge.
    assert imported_modules(path) & FORBIDDEN == set()


def test_no_class_in_the_core_has_more_than_two_bases() -> None:
    # The core is composed of parts held as attributes (core/system.py), not a tower of
    # mixins sharing private state (a class may still add, say, a Generic or Protocol).
    towers = [
        f"{path.relative_to(SRC)}:{node.lineno} {node.name}({len(node.bases)} bases)"
        for path in sorted((SRC / "core").rglob("*.py"))
        for node in ast.walk(ast.parse(path.read_text()))
        if isinstance(node, ast.ClassDef) and len(node.bases) > 2
    ]
    assert towers == []
