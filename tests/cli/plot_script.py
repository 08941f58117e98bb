"""What tests/cli/test_plot_radio.py and test_plot_medium.py share: load a plot script
as a module (scripts/ on the import path, as when it runs, for its sibling
``figures``), and run it in --quick mode to a PNG."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path
from types import ModuleType

SCRIPTS = Path(__file__).resolve().parents[2] / "scripts"
WAIT = 120  # seconds: a quick plot on a loaded 2-core machine, matplotlib's import included


def plot_module(name: str) -> ModuleType:
    """scripts/NAME.py, imported (its measuring functions, without drawing)."""
    spec = importlib.util.spec_from_file_location(name, SCRIPTS / f"{name}.py")
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(SCRIPTS))
    try:
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(SCRIPTS))
    return module


def run_quick(name: str, out: Path) -> subprocess.CompletedProcess[str]:
    """``python scripts/NAME.py --quick --out OUT``, its output captured."""
    script = [sys.executable, str(SCRIPTS / f"{name}.py"), "--quick", "--out", str(out)]
    return subprocess.run(script, capture_output=True, text=True, timeout=WAIT, check=False)
