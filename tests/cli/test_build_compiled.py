"""scripts/build-compiled names real modules, and none that must stay interpreted.

The compiled build itself is exercised by scripts/test-compiled (the whole suite again,
too long for every run); this keeps its module list from rotting when files move.
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "build-compiled"
# CommSystem and its parts (subclassed by the trace recorder and the tests' mutants),
# the value types, and the modules that see a peer's arguments before they are checked.
INTERPRETED = {
    "commserver/core/types.py",
    "commserver/core/system.py",
    "commserver/core/state.py",
    "commserver/core/ledger.py",
    "commserver/core/rules.py",
    "commserver/core/robots.py",
    "commserver/core/groups.py",
    "commserver/core/thesis_params.py",
    "commserver/core/radio_path.py",
    "commserver/core/radio_ops.py",
    "commserver/core/slot.py",
    "commserver/core/medium_path.py",
    "commserver/core/medium_ops.py",
    "commserver/core/traffic.py",
    "commserver/core/clock.py",
    "commserver/core/positions.py",
    "commserver/core/params.py",
    "commserver/core/validate.py",
    "commserver/core/geometry.py",
}


def modules() -> list[str]:
    block = re.search(r"MODULES=\((.*?)\)", SCRIPT.read_text(), re.DOTALL)
    assert block is not None
    return block.group(1).split()


def test_every_listed_module_exists() -> None:
    listed = modules()
    assert listed, "the compiled build lists no module"
    assert [m for m in listed if not (ROOT / "src" / m).is_file()] == []


def test_no_module_that_must_stay_interpreted_is_compiled() -> None:
    assert sorted(INTERPRETED & set(modules())) == []
