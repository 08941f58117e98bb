"""``--against REV``: another commit of commserver, built in a temporary venv.

The commit's tree is exported with ``git archive`` (the repository and its worktrees
are left untouched) and installed into a fresh venv; its server then runs beside this
checkout's, driven by the same lean clients in the same run, so "X % less CPU" is a
ratio measured side by side rather than across sessions.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[3]


class Build:
    """A temporary venv holding commserver at one commit; ``close()`` removes it."""

    def __init__(self, rev: str, quick: bool = False) -> None:
        self.rev = rev
        self._tmp = tempfile.TemporaryDirectory(prefix="commserver-against-")
        root = Path(self._tmp.name)
        self.commit = _git("rev-parse", "--verify", f"{rev}^{{commit}}").strip()
        self.label = f"{rev} ({self.commit[:8]})" if not self.commit.startswith(rev) else rev
        source, venv = root / "src", root / "venv"
        source.mkdir()
        archive = subprocess.run(
            ["git", "-C", str(REPO), "archive", self.commit],
            check=True,
            capture_output=True,
        ).stdout
        subprocess.run(["tar", "-x", "-C", str(source)], input=archive, check=True)
        # Quick (the suite's run): the venv gets no pip of its own (this interpreter's
        # installs into it) and no bytecode ahead of time, a third of the CPU.  A full
        # run compiles ahead, so two of its servers started side by side never race to
        # compile the same module (which would skew the difference of their counts).
        lean = quick and importlib.util.find_spec("pip") is not None
        without_pip = ["--without-pip"] if lean else []
        subprocess.run([sys.executable, "-m", "venv", *without_pip, str(venv)], check=True)
        self.python = str(venv / "bin" / "python")
        pip = (
            [sys.executable, "-m", "pip", "--python", self.python]
            if lean
            else [self.python, "-m", "pip"]
        )
        options = ["--quiet", "--disable-pip-version-check", *(["--no-compile"] if lean else [])]
        subprocess.run([*pip, "install", *options, str(source)], check=True)

    def close(self) -> None:
        """Remove the venv and the exported tree."""
        self._tmp.cleanup()


def _git(*args: str) -> str:
    result = subprocess.run(
        ["git", "-C", str(REPO), *args], check=True, capture_output=True, text=True
    )
    return result.stdout
