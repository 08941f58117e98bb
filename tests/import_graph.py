"""The module import graph of a package, read from its own ``import`` statements with ``ast``.

Every import counts, wherever it is written: at module level, under ``if TYPE_CHECKING:``
and inside a function (a lazy import still ties the two modules together). A package's
``__init__`` is its own node, named after the package. Relative imports are resolved, and
``from pkg import name`` is an edge to ``pkg.name`` when that is a module, else to ``pkg``.
Only edges between the package's own modules are kept. ``import a.b.c`` is an edge to
``a.b.c`` alone: its parents' ``__init__`` run too, but counting them would put every
package that re-exports its submodules in a cycle with them.

The sources come from a directory (:func:`files_in_tree`) or from a git revision
(:func:`files_at_rev`), so scripts/module-graph can draw any commit.
"""

from __future__ import annotations

import ast
import subprocess
from collections import deque
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

Edges = dict[str, set[str]]


@dataclass(frozen=True)
class Graph:
    """Modules and who imports whom: ``edges[a]`` holds the modules ``a`` imports."""

    modules: frozenset[str]
    edges: Mapping[str, frozenset[str]] = field(default_factory=dict)

    def pairs(self) -> list[tuple[str, str]]:
        """Every edge as (importer, imported), sorted."""
        return sorted((a, b) for a in self.edges for b in self.edges[a])

    def loaded(self, starts: Iterable[str]) -> dict[str, str | None]:
        """The modules Python runs to import ``starts``: what they import, transitively,
        and every module's parent packages (importing ``a.b`` runs ``a/__init__`` first).
        Each maps to the module that loads it first (breadth first; None for a start)."""
        by: dict[str, str | None] = dict.fromkeys(starts)
        queue = deque(by)
        while queue:
            module = queue.popleft()
            parents = [p for p in _parents(module) if p in self.modules]
            for target in [*parents, *sorted(self.edges.get(module, ()))]:
                if target not in by:
                    by[target] = module
                    queue.append(target)
        return by

    def load_chain(self, starts: Iterable[str], goal: str) -> list[str]:
        """How importing ``starts`` comes to run ``goal``: [a start, ..., goal], or []."""
        by = self.loaded(starts)
        chain: list[str] = []
        step: str | None = goal if goal in by else None
        while step is not None:
            chain.append(step)
            step = by[step]
        return chain[::-1]


def _parents(module: str) -> list[str]:
    """``a.b.c`` -> [``a``, ``a.b``]."""
    parts = module.split(".")
    return [".".join(parts[:n]) for n in range(1, len(parts))]


def files_in_tree(root: Path) -> dict[str, str]:
    """The ``.py`` files under ``root`` (a package's parent, e.g. ``src``), by POSIX path,
    and the ``.pyi`` stub of each extension module (a stub with no ``.py`` beside it)."""
    paths = sorted(root.rglob("*.py")) + sorted(root.rglob("*.pyi"))
    return {
        path.relative_to(root).as_posix(): path.read_text(encoding="utf-8")
        for path in paths
        if path.suffix == ".py" or not path.with_suffix(".py").exists()
    }


def files_at_rev(repo: Path, rev: str, root: str) -> dict[str, str]:
    """The ``.py`` files under ``root`` (repo-relative, e.g. ``src``) at git revision ``rev``."""
    listing = _git(repo, "ls-tree", "-r", "--name-only", rev, "--", root).splitlines()
    prefix, present = PurePosixPath(root), set(listing)
    return {
        PurePosixPath(name).relative_to(prefix).as_posix(): _git(repo, "show", f"{rev}:{name}")
        for name in listing
        if name.endswith(".py") or (name.endswith(".pyi") and name[:-1] not in present)
    }


def _git(repo: Path, *args: str) -> str:
    return subprocess.run(
        ["git", "-C", str(repo), *args], capture_output=True, text=True, check=True
    ).stdout


def module_name(path: str) -> tuple[str, bool]:
    """``a/b/c.py`` (or a stub, ``c.pyi``) -> (``a.b.c``, False); ``a/b/__init__.py`` ->
    (``a.b``, True)."""
    parts = list(PurePosixPath(path).with_suffix("").parts)
    is_package = parts[-1] == "__init__"
    return ".".join(parts[:-1] if is_package else parts), is_package


def build(files: Mapping[str, str], package: str) -> Graph:
    """The import graph of ``package`` (a top-level name) from its files' sources."""
    sources: dict[str, tuple[str, bool]] = {}
    for path, text in files.items():
        name, is_package = module_name(path)
        if name == package or name.startswith(package + "."):
            sources[name] = (text, is_package)
    modules = frozenset(sources)
    edges: dict[str, frozenset[str]] = {}
    for name, (text, is_package) in sources.items():
        here = name if is_package else name.rpartition(".")[0]
        targets = _imports(ast.parse(text, filename=name), here, modules) - {name}
        edges[name] = frozenset(targets)
    return Graph(modules, edges)


def _imports(tree: ast.AST, here: str, modules: frozenset[str]) -> set[str]:
    """The modules of ``modules`` that ``tree`` imports; ``here`` is its package."""
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(_known(alias.name, modules) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = _absolute(node.module, node.level, here)
            for alias in node.names:
                submodule = f"{base}.{alias.name}"
                found.add(submodule if submodule in modules else _known(base, modules))
    found.discard("")
    return found


def _absolute(module: str | None, level: int, here: str) -> str:
    """The absolute name of ``from <level dots><module> import ...`` written in ``here``."""
    if level == 0:
        return module or ""
    parts = here.split(".")
    base = parts[: len(parts) - (level - 1)]
    return ".".join([*base, module] if module else base)


def _known(name: str, modules: frozenset[str]) -> str:
    """``name`` or its nearest ancestor among ``modules`` ("" if none: not ours)."""
    while name and name not in modules:
        name = name.rpartition(".")[0]
    return name


def components(graph: Graph) -> list[list[str]]:
    """The strongly connected components with more than one module, each sorted (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    for root in sorted(graph.modules):
        if root in index:
            continue
        work = [(root, iter(sorted(graph.edges.get(root, ()))))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, targets = work[-1]
            target = next(targets, None)
            if target is None:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    found.append(_pop_component(node, stack, on_stack))
            elif target not in index:
                index[target] = low[target] = len(index)
                stack.append(target)
                on_stack.add(target)
                work.append((target, iter(sorted(graph.edges.get(target, ())))))
            elif target in on_stack:
                low[node] = min(low[node], index[target])
    return sorted(c for c in found if len(c) > 1)


def _pop_component(node: str, stack: list[str], on_stack: set[str]) -> list[str]:
    component: list[str] = []
    while True:
        member = stack.pop()
        on_stack.discard(member)
        component.append(member)
        if member == node:
            return sorted(component)


def cycles(graph: Graph) -> list[list[str]]:
    """Import cycles, each as a path that ends where it starts (``[a, b, a]``).

    Not every elementary cycle (a 9-module circle has thousands): for each edge inside a
    strongly connected component, the shortest cycle through it, without repeats. So every
    edge that lies on some cycle is in a listed one, and breaking every listed cycle
    leaves none.
    """
    found: set[tuple[str, ...]] = set()
    for component in components(graph):
        members = set(component)
        for a in component:
            for b in sorted(graph.edges.get(a, ())):
                if b in members:
                    back = _shortest_path(graph, b, a, members)  # b .. a
                    found.add(_rotated([a, *back[:-1]]))
    return sorted([*cycle, cycle[0]] for cycle in found)


def cycle_edges(graph: Graph) -> set[tuple[str, str]]:
    """The edges that lie on some cycle: those inside a strongly connected component."""
    where = {m: i for i, component in enumerate(components(graph)) for m in component}
    return {(a, b) for a, b in graph.pairs() if a in where and where[a] == where.get(b, -1)}


def _shortest_path(graph: Graph, start: str, goal: str, within: set[str]) -> list[str]:
    """The shortest path ``start`` .. ``goal`` inside ``within`` (breadth first)."""
    came_from: dict[str, str] = {}
    queue = deque([start])
    seen = {start}
    while queue:
        node = queue.popleft()
        if node == goal:
            path = [node]
            while path[-1] != start:
                path.append(came_from[path[-1]])
            return path[::-1]
        for target in sorted(graph.edges.get(node, ())):
            if target in within and target not in seen:
                seen.add(target)
                came_from[target] = node
                queue.append(target)
    raise ValueError(f"no path from {start} to {goal}: not one component")


def _rotated(cycle: list[str]) -> tuple[str, ...]:
    """The cycle started at its smallest name, so one cycle is listed once."""
    first = cycle.index(min(cycle))
    return tuple(cycle[first:] + cycle[:first])


def arrow(cycle: list[str], package: str = "") -> str:
    """``a → b → a``, names shortened by ``package.``."""
    cut = len(package) + 1 if package else 0
    return " → ".join(name[cut:] if name.startswith(package + ".") else name for name in cycle)
