"""scripts/module-graph draws the graph the walker reads (tests/import_graph.py), from the
work tree or a git revision, and docs/architecture.md's commands run as written."""

from __future__ import annotations

import functools
import importlib.machinery
import importlib.util
import re
import shlex
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest

from tests.import_graph import Graph, arrow, build, cycle_edges, cycles, files_at_rev, files_in_tree

pytest.importorskip("matplotlib", reason="the plot extra: pip install -e '.[plot]'")

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "module-graph"
DOC = ROOT / "docs" / "architecture.md"
WAIT = 120  # seconds: matplotlib's import and a drawing on a loaded 2-core machine
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def script() -> ModuleType:
    """scripts/module-graph as a module: the tests call its main() in this process, so
    matplotlib is imported once (one test runs it as a program)."""
    loader = importlib.machinery.SourceFileLoader("module_graph", str(SCRIPT))
    spec = importlib.util.spec_from_loader("module_graph", loader)
    assert spec is not None
    module = importlib.util.module_from_spec(spec)
    loader.exec_module(module)
    return module


def run(script: ModuleType, capsys: pytest.CaptureFixture[str], *args: str | Path) -> list[str]:
    """What ``scripts/module-graph ARGS`` prints (but its "wrote" line); it exits 0."""
    capsys.readouterr()
    code = script.main([str(arg) for arg in args])
    out, err = capsys.readouterr()
    assert code == 0, err
    return [line for line in out.splitlines() if not line.startswith("wrote ")]


def summary(graph: Graph, root: str = "commserver") -> list[str]:
    """What the script prints for ``graph``: its counts, then each cycle."""
    head = (
        f"{len(graph.modules)} nodes, {len(graph.pairs())} edges, {len(cycles(graph))} cycles, "
        f"{len(cycle_edges(graph))} edges on a cycle"
    )
    return [head, *(f"cycle: {arrow(cycle, root)}" for cycle in cycles(graph))]


def seen_as(graph: Graph, root: str, package_level: bool) -> Graph:
    """``graph`` cut to ``root``'s modules, each merged into its package under ``root``
    at the package level (as the script should draw it, computed here on its own)."""
    depth = root.count(".") + 2
    inside = [m for m in graph.modules if f"{m}.".startswith(f"{root}.")]
    own = {"commserver.trace.cli"}  # a tier of its own (test_architecture's TIERS)
    node = {
        m: ".".join(m.split(".")[:depth]) if package_level and m not in own else m for m in inside
    }
    edges: dict[str, set[str]] = {}
    for a, b in graph.pairs():
        if a in node and b in node and node[a] != node[b]:
            edges.setdefault(node[a], set()).add(node[b])
    return Graph(frozenset(node.values()), {a: frozenset(b) for a, b in edges.items()})


def is_git_checkout() -> bool:
    probe = ["git", "-C", str(ROOT), "rev-parse", "--verify", "HEAD"]
    return subprocess.run(probe, capture_output=True, check=False).returncode == 0


@functools.cache
def walked(rev: str | None) -> Graph:
    """The walker's graph of src/commserver, in the work tree or at ``rev``."""
    files = files_at_rev(ROOT, rev, "src") if rev else files_in_tree(ROOT / "src")
    return build(files, "commserver")


def test_the_drawing_of_every_module_has_the_walkers_edges_and_cycles(
    script: ModuleType, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    # The page's commands (below) draw the package level, one package and a revision.
    out = tmp_path / "modules.png"
    assert run(script, capsys, "--out", out) == summary(walked(None))
    assert out.read_bytes().startswith(PNG)


def git_repo(root: Path, files: dict[str, str]) -> None:
    """A repository at ``root`` whose one commit holds ``files`` under src/commserver."""
    git = ["git", "-C", str(root), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run([*git, "init", "-q"], check=True)
    for name, text in files.items():
        (root / "src" / "commserver" / name).parent.mkdir(parents=True, exist_ok=True)
        (root / "src" / "commserver" / name).write_text(text)
    subprocess.run([*git, "add", "src"], check=True)
    subprocess.run([*git, "commit", "-q", "-m", "one"], check=True)


def test_a_revision_is_read_from_git_not_from_the_work_tree(
    script: ModuleType, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    cycle = {
        "__init__.py": "",
        "a.py": "import commserver.b\n\nclass A:\n    pass\n",
        "b.py": "def f():\n    from commserver import a\n",
    }
    git_repo(tmp_path, cycle)
    (tmp_path / "src" / "commserver" / "b.py").write_text("")  # the cycle broken, uncommitted
    (tmp_path / "src" / "commserver" / "a.py").write_text("import commserver.b\nclass A: ...\n")
    at_head = run(script, capsys, "--repo", tmp_path, "--rev", "HEAD", "--out", tmp_path / "h.png")
    assert at_head == [
        "3 nodes, 2 edges, 1 cycles, 2 edges on a cycle",
        "cycle: a → b → a",
    ]
    now = run(script, capsys, "--repo", tmp_path, "--out", tmp_path / "now.png")
    assert now == ["3 nodes, 1 edges, 0 cycles, 0 edges on a cycle"]
    lines = run(script, capsys, "--repo", tmp_path, "--rev", "HEAD", "--lines", "A")
    assert lines[0].split() == ["A", "2", "src/commserver/a.py"]
    assert run(script, capsys, "--repo", tmp_path, "--lines", "A")[0].split()[1] == "1"


def test_the_package_level_merges_each_module_into_its_package(
    script: ModuleType, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    files = {
        "__init__.py": "",
        "cli.py": "from commserver.server import app\n",
        "server/__init__.py": "",
        "server/app.py": "from commserver.core import model\nfrom commserver.server import net\n",
        "server/net.py": "def g():\n    import commserver.cli\n",
        "core/__init__.py": "",
        "core/model.py": "",
    }
    git_repo(tmp_path, files)
    packages = run(
        script, capsys, "--repo", tmp_path, "--level", "package", "--out", tmp_path / "p"
    )
    assert packages == [
        "4 nodes, 3 edges, 1 cycles, 2 edges on a cycle",
        "cycle: cli → server → cli",
    ]
    only = run(script, capsys, "--repo", tmp_path, "--only", "server", "--out", tmp_path / "s")
    assert only == ["3 nodes, 1 edges, 0 cycles, 0 edges on a cycle"]


def page_commands() -> list[list[str]]:
    """The commands of docs/architecture.md's sh blocks, comments dropped."""
    blocks = re.findall(r"^```sh\n(.*?)^```", DOC.read_text(), re.MULTILINE | re.DOTALL)
    lines = [line.split("  #")[0].strip() for block in blocks for line in block.splitlines()]
    return [shlex.split(line) for line in lines if line]


def test_the_pages_first_command_runs_as_a_program(tmp_path: Path) -> None:
    words = page_commands()[0][1:]
    command = [sys.executable, str(ROOT / words[0]), *words[1:], "--out", str(tmp_path / "f.png")]
    result = subprocess.run(command, capture_output=True, text=True, timeout=WAIT, check=False)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "f.png").read_bytes().startswith(PNG)
    graph = seen_as(walked(None), "commserver", package_level=True)
    assert result.stdout.splitlines()[:-1] == summary(graph)


def test_the_pages_commands_run_as_written(
    script: ModuleType, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    # Each drawing goes to tmp_path (a later --out wins), so the page's figure is untouched;
    # what it printed is checked against the walker's graph, cut as the command asks.
    commands = page_commands()
    assert len(commands) >= 3
    assert all(words[:2] == ["python", "scripts/module-graph"] for words in commands), commands
    for words in (words[1:] for words in commands[1:]):  # the first runs as a program, above
        options = dict(zip(words[1::2], words[2::2], strict=False))
        rev = options.get("--rev")
        if rev and not is_git_checkout():
            continue
        out = tmp_path / "figure.png"
        printed = run(script, capsys, *words[1:], "--out", out)
        if "--lines" in options:
            assert [line.split()[0] for line in printed] == options["--lines"].split(","), words
            continue
        root = f"commserver.{options['--only']}" if "--only" in options else "commserver"
        graph = seen_as(walked(rev), root, options.get("--level") == "package")
        assert printed == summary(graph, root), words
        assert out.read_bytes().startswith(PNG), words
        out.unlink()


def test_the_pages_figure_is_there() -> None:
    assert "](images/modules.png)" in DOC.read_text()
    assert (ROOT / "docs" / "images" / "modules.png").read_bytes().startswith(PNG)
