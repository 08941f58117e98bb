"""The tiers: the core and the protocol do no I/O, keep no clock and draw no global random;
the import graph has no cycle and no arrow against the layers (docs/architecture.md)."""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tests.import_graph import Graph, arrow, build, cycles, files_in_tree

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


GRAPH = build(files_in_tree(SRC.parent), "commserver")
# The layers, bottom up (docs/architecture.md): exceptions <- core <- protocol <- server,
# client <- the commands and tools. A module imports its own unit and lower tiers only;
# units side by side in a tier do not import each other, but for the top one (the CLI
# runs every command). Each unit is a module or package under commserver/ ("" is its
# __init__); the longest name that prefixes a module is its unit.
TIERS: tuple[tuple[str, ...], ...] = (
    ("", "quoting", "argtypes", "cpus", "logs", "profiles", "panel"),  # import nothing
    ("exceptions",),
    ("core",),  # the model
    ("protocol", "config"),  # the wire; the settings
    ("trace",),  # the decision trace's records and replay, sans I/O
    ("server", "client"),  # asyncio
    (  # the commands, faces and tools
        *("__main__", "cli", "ctl", "watch", "demo", "demo_radio", "render", "relay"),
        *("bench", "adapters", "bridge", "experiments", "ray", "tools", "trace.cli"),
    ),
)
TIER = {unit: level for level, units in enumerate(TIERS) for unit in units}
MODEL = "commserver.core.system"  # CommSystem: the radio model, its state and rules


def unit_of(module: str) -> str | None:
    """The unit of TIERS that ``commserver.x.y`` belongs to, if any."""
    parts = module.split(".")[1:]
    for n in range(len(parts), -1, -1):
        if ".".join(parts[:n]) in TIER and (n or not parts):
            return ".".join(parts[:n])
    return None


def test_the_import_graph_of_src_is_acyclic() -> None:
    # TYPE_CHECKING and function-local imports count: each still ties the two modules
    # together. Each cycle listed is the shortest through one of its edges.
    found = [arrow(cycle, "commserver") for cycle in cycles(GRAPH)]
    assert found == [], f"{len(found)} import cycles:\n" + "\n".join(found)


def test_every_module_has_a_tier() -> None:
    assert sorted(m for m in GRAPH.modules if unit_of(m) is None) == []


def test_nothing_imports_upward_or_sideways() -> None:
    found = layer_violations(GRAPH)
    assert found == [], f"{len(found)} imports against the layers:\n" + "\n".join(found)


def layer_violations(graph: Graph) -> list[str]:
    """Each edge against TIERS, as ``a → b (tier of a → tier of b)``."""
    found = []
    top = len(TIERS) - 1
    for a, b in graph.pairs():
        ua, ub = unit_of(a), unit_of(b)
        if ua is None or ub is None or ua == ub:
            continue
        if TIER[ub] > TIER[ua] or TIER[ub] == TIER[ua] < top:
            found.append(f"{arrow([a, b], 'commserver')} ({ua or '__init__'} → {ub or '__init__'})")
    return found


def test_the_contributors_page_lists_the_tiers_of_this_test() -> None:
    page = (SRC.parents[1] / "docs" / "architecture.md").read_text()
    rows = re.findall(r"^ *\| (\d+) \| (.*) \|$", page, re.MULTILINE)
    listed = tuple(tuple(re.findall(r"`([^`]*)`", units)) for _, units in rows)
    assert listed == tuple(tuple(unit or "__init__" for unit in units) for units in TIERS)


def test_the_layer_check_can_fail() -> None:
    # The same check on a graph with one upward and one sideways import added.
    core, server, client = (
        min(m for m in GRAPH.modules if unit_of(m) == unit) for unit in ("core", "server", "client")
    )
    edges = {m: set(GRAPH.edges.get(m, ())) for m in GRAPH.modules}
    edges[core].add(server)
    edges[client].add(server)
    worse = Graph(GRAPH.modules, {m: frozenset(e) for m, e in edges.items()})
    short = {m: m.removeprefix("commserver.") for m in (core, server, client)}
    assert set(layer_violations(worse)) - set(layer_violations(GRAPH)) == {
        f"{short[core]} → {short[server]} (core → server)",
        f"{short[client]} → {short[server]} (client → server)",
    }


def test_the_client_does_not_load_the_model() -> None:
    # A robot's process needs the wire and its settings, not CommSystem.  Checked by
    # importing every client module in a fresh interpreter: what an import *runs* is the
    # rule, and the static graph counts imports that never run there (config's profile
    # check imports the model inside the function a server calls; core/__init__ names
    # CommSystem for type checkers and loads it on first use).
    clients = sorted(m for m in GRAPH.modules if unit_of(m) == "client")
    probe = (
        "import importlib, sys\n"
        f"for name in {clients!r}: importlib.import_module(name)\n"
        f"print({MODEL!r} in sys.modules)"
    )
    env = {**os.environ, "PYTHONPATH": str(SRC.parent)}
    done = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, env=env, check=True
    )
    assert done.stdout.strip() == "False", done.stdout + done.stderr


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
