"""The docs site builds with ``mkdocs build --strict`` (a broken link, a missing page or a
page left out of the nav fails it), and the user docs read as docs, not a journal."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
USER_DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
# A commit hash: 7 to 40 hex digits with at least one letter and one digit.
HASH = re.compile(r"\b(?=[0-9a-f]*[a-f])(?=[0-9a-f]*[0-9])[0-9a-f]{7,40}\b")


def test_the_docs_site_builds_strictly(tmp_path: Path) -> None:
    pytest.importorskip("mkdocs", reason="the docs extra: pip install -e '.[docs]'")
    pytest.importorskip("material", reason="the docs extra: pip install -e '.[docs]'")
    result = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
    )
    assert result.returncode == 0, result.stderr
    front = " ".join((tmp_path / "index.html").read_text().split())
    assert "Communication Model for Cooperative Robotics Simulator" in front
    # The protocol pages are the protocol/*.md files, included when the site is built.
    robot = (tmp_path / "protocol" / "robot" / "index.html").read_text()
    assert "radio_metadata" in robot
    # The API reference is generated: the typed radio methods are in it.
    assert "set_path_loss" in (tmp_path / "reference" / "index.html").read_text()


def test_the_readme_is_a_users_page() -> None:
    assert len((ROOT / "README.md").read_text().splitlines()) <= 400


@pytest.mark.parametrize("page", USER_DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_user_docs_hold_no_development_history(page: Path) -> None:
    text = page.read_text()
    assert "load average" not in text.lower()
    assert HASH.findall(text) == []
