"""commserver.ray sits above the server and imports the real ``ray``, never itself."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

pytest.importorskip("ray", reason="the 'ray' extra is not installed")

import commserver.ray.cluster
import commserver.ray.host

SRC = Path(__file__).resolve().parents[2] / "src" / "commserver"


def imports(path: Path) -> set[str]:
    """Absolute module names imported; relative ones as ``.name``."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            names.add("." * node.level + (node.module or ""))
    return names


def test_the_package_uses_the_real_ray() -> None:
    assert vars(commserver.ray.host)["ray"] is sys.modules["ray"]
    assert vars(commserver.ray.cluster)["ray"] is sys.modules["ray"]
    assert Path(sys.modules["ray"].__file__ or "").parent.name == "ray"
    assert "site-packages" in (sys.modules["ray"].__file__ or "")


@pytest.mark.parametrize("path", sorted((SRC / "ray").glob("*.py")), ids=lambda p: p.name)
def test_only_absolute_imports_in_the_ray_package(path: Path) -> None:
    assert {n for n in imports(path) if n.startswith(".")} == set()


@pytest.mark.parametrize("tier", ["core", "protocol", "server", "client"])
def test_lower_tiers_never_import_ray(tier: str) -> None:
    for path in (SRC / tier).rglob("*.py"):
        found = {n for n in imports(path) if n == "ray" or n.startswith(("ray.", "commserver.ray"))}
        assert found == set(), path
