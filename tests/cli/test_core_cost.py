"""scripts/core_cost.py's workloads make the copies they count (the suite's tiny run).

The script's figure is instructions over copies; these runs, without valgrind, check
that each workload makes and hands out the copies it claims, so the figure never rots.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "core_cost.py"


def load() -> ModuleType:
    spec = importlib.util.spec_from_file_location("core_cost", SCRIPT)
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_each_workload_makes_the_copies_it_counts() -> None:
    core_cost = load()
    made = {
        "p2p": core_cost.p2p(30),
        "broadcast 1->100": core_cost.broadcast(2),
        "radio, 100 robots": core_cost.radio(1),
    }
    # one row per reception kind: 20 unicasts over its 10 pairs, one copy each
    rows = [name for name in core_cost.WORKLOADS if name.startswith("rx ")]
    made.update({name: core_cost.WORKLOADS[name][0](20) for name in rows})
    # p2p: one copy per message; broadcast: 100 receivers each; radio: 100 x 99 copies.
    assert made == {
        "p2p": 30,
        "broadcast 1->100": 200,
        "radio, 100 robots": 9900,
        **dict.fromkeys(rows, 20),
    }
    assert len(rows) == len(core_cost.RECEPTION)
    # swarm: an area sized for about 20 neighbours each, so one round of 1,000
    # broadcasts makes some 20,000 in-range copies (seeded: the count never varies).
    made["swarm, 1000 robots"] = core_cost.swarm(1)
    assert 10_000 <= made["swarm, 1000 robots"] <= 30_000
    assert sorted(made) == sorted(core_cost.WORKLOADS)
