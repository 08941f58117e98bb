"""The import-graph walker (tests/import_graph.py) finds each kind of import, on small
packages written to a temporary folder, and agrees with what Python itself loads."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from tests.import_graph import Graph, build, components, cycle_edges, cycles, files_in_tree

SRC = Path(__file__).resolve().parents[1] / "src"


def package(root: Path, files: dict[str, str]) -> Graph:
    """Write ``files`` (path -> source) under ``root`` and read the graph of ``pkg``."""
    for path, text in files.items():
        (root / path).parent.mkdir(parents=True, exist_ok=True)
        (root / path).write_text(textwrap.dedent(text))
    return build(files_in_tree(root), "pkg")


def test_a_cycle_through_a_type_checking_import_is_found(tmp_path: Path) -> None:
    graph = package(
        tmp_path,
        {
            "pkg/__init__.py": "",
            "pkg/a.py": "import pkg.b\n",
            "pkg/b.py": """
                from typing import TYPE_CHECKING
                if TYPE_CHECKING:
                    from pkg.a import Thing
            """,
        },
    )
    assert cycles(graph) == [["pkg.a", "pkg.b", "pkg.a"]]


def test_a_cycle_through_a_function_local_import_is_found(tmp_path: Path) -> None:
    graph = package(
        tmp_path,
        {
            "pkg/__init__.py": "",
            "pkg/a.py": "from pkg.b import g\n",
            "pkg/b.py": """
                def g() -> None:
                    from pkg.a import f
            """,
        },
    )
    assert cycles(graph) == [["pkg.a", "pkg.b", "pkg.a"]]


def test_relative_imports_are_resolved(tmp_path: Path) -> None:
    graph = package(
        tmp_path,
        {
            "pkg/__init__.py": "from .sub import x\n",
            "pkg/top.py": "",
            "pkg/sub/__init__.py": "from . import leaf\nfrom .leaf import y\nx = 1\n",
            "pkg/sub/leaf.py": "from ..top import z\nfrom .. import top\n",
        },
    )
    assert graph.pairs() == [
        ("pkg", "pkg.sub"),
        ("pkg.sub", "pkg.sub.leaf"),
        ("pkg.sub.leaf", "pkg.top"),
    ]


def test_from_a_package_import_a_submodule_is_an_edge_to_the_submodule(tmp_path: Path) -> None:
    graph = package(
        tmp_path,
        {
            "pkg/__init__.py": "NAME = 1\n",
            "pkg/a.py": "from pkg import b, NAME\nimport os, pkg.c\nfrom json import dumps\n",
            "pkg/b.py": "",
            "pkg/c.py": "",
        },
    )
    # b is a module (the edge goes to it), NAME is not (the edge goes to the package,
    # its own node); os and json are not ours.
    assert graph.edges["pkg.a"] == {"pkg", "pkg.b", "pkg.c"}
    assert graph.modules == {"pkg", "pkg.a", "pkg.b", "pkg.c"}


def test_an_extension_module_is_its_stub_a_leaf_not_its_package(tmp_path: Path) -> None:
    """``from pkg._fast import X`` names the extension (its ``.pyi``), not ``pkg``: read as
    the package it made a cycle of every module that imports the package."""
    graph = package(
        tmp_path,
        {
            "pkg/__init__.py": "from pkg.a import A\n",
            "pkg/a.py": "from pkg._fast import Fast\nA = 1\n",
            "pkg/_fast.pyi": "class Fast: ...\n",
            "pkg/b.py": "X = 1\n",
            "pkg/b.pyi": "X: int\n",  # a stub beside its module: the module is the node
        },
    )
    assert graph.edges["pkg.a"] == {"pkg._fast"}
    assert graph.modules == {"pkg", "pkg.a", "pkg._fast", "pkg.b"}
    assert cycles(graph) == []


def test_a_package_and_its_submodule_importing_each_other_is_a_cycle(tmp_path: Path) -> None:
    graph = package(
        tmp_path,
        {"pkg/__init__.py": "from pkg.a import f\n", "pkg/a.py": "from pkg import VERSION\n"},
    )
    assert cycles(graph) == [["pkg", "pkg.a", "pkg"]]


def test_every_edge_on_a_cycle_is_in_a_listed_cycle(tmp_path: Path) -> None:
    # a -> b -> c -> a and b -> a: two cycles sharing the edge a -> b; d hangs off it.
    graph = package(
        tmp_path,
        {
            "pkg/__init__.py": "",
            "pkg/a.py": "import pkg.b, pkg.d\n",
            "pkg/b.py": "import pkg.a, pkg.c\n",
            "pkg/c.py": "import pkg.a\n",
            "pkg/d.py": "",
        },
    )
    assert components(graph) == [["pkg.a", "pkg.b", "pkg.c"]]
    assert cycles(graph) == [["pkg.a", "pkg.b", "pkg.a"], ["pkg.a", "pkg.b", "pkg.c", "pkg.a"]]
    listed = {(c[i], c[i + 1]) for c in cycles(graph) for i in range(len(c) - 1)}
    assert listed == cycle_edges(graph)
    assert ("pkg.a", "pkg.d") not in cycle_edges(graph)


def test_an_acyclic_package_has_no_cycles(tmp_path: Path) -> None:
    graph = package(
        tmp_path,
        {"pkg/__init__.py": "", "pkg/a.py": "import pkg.b\n", "pkg/b.py": "import pkg\n"},
    )
    assert graph.pairs() == [("pkg.a", "pkg.b"), ("pkg.b", "pkg")]
    assert cycles(graph) == []
    assert cycle_edges(graph) == set()


def test_what_a_module_loads_includes_its_parent_packages(tmp_path: Path) -> None:
    graph = package(
        tmp_path,
        {
            "pkg/__init__.py": "import pkg.model\n",
            "pkg/model.py": "",
            "pkg/sub/__init__.py": "",
            "pkg/sub/leaf.py": "",
        },
    )
    assert set(graph.loaded(["pkg.sub.leaf"])) == {"pkg", "pkg.model", "pkg.sub", "pkg.sub.leaf"}
    assert graph.load_chain(["pkg.sub.leaf"], "pkg.model") == ["pkg.sub.leaf", "pkg", "pkg.model"]
    assert graph.load_chain(["pkg.model"], "pkg.sub") == []


@pytest.mark.parametrize("entry", ["commserver.server.app", "commserver.client", "commserver.cli"])
def test_the_walker_sees_every_module_python_loads(entry: str) -> None:
    # What importing the module really loads is inside what the walker says it may load
    # (the walker also counts function-local imports, so it may say more, never less).
    probe = f"import sys, {entry}; print(*sorted(m for m in sys.modules if 'commserver' in m))"
    result = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True, timeout=60
    )
    graph = build(files_in_tree(SRC), "commserver")
    unseen = set(result.stdout.split()) - set(graph.loaded([entry]))
    # A namespace package (a folder without __init__.py: protocol/) runs no code of its own.
    assert {m for m in unseen if not (SRC / m.replace(".", "/")).is_dir()} == set()
