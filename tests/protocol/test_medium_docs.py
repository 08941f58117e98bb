"""protocol/control.md's medium section is generated from the tables and is current."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from commserver.protocol.ops import OPS

ROOT = Path(__file__).resolve().parents[2]


def test_the_medium_section_of_control_md_is_current() -> None:
    check = [sys.executable, str(ROOT / "scripts" / "gen_medium_docs.py"), "--check"]
    assert subprocess.run(check, check=False).returncode == 0, (
        "protocol/control.md is stale: run scripts/gen_medium_docs.py"
    )


def test_every_medium_op_is_in_the_medium_section() -> None:
    from commserver.core.medium import MODELS

    text = (ROOT / "protocol" / "control.md").read_text()
    section = text.split("<!-- medium-ops:start -->")[1]
    medium = [op for op in OPS if op == "get_tx_queue" or any(op.endswith(m) for m in MODELS)]
    assert len(medium) == 17  # 4 models x (set, get) x (system, robot) + get_tx_queue
    for op in medium:
        assert f'"op": "{op}"' in section, op
