"""protocol/control.md's radio section is generated from the tables and is current."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from commserver.protocol.ops import OPS

ROOT = Path(__file__).resolve().parents[2]


def test_the_radio_section_of_control_md_is_current() -> None:
    check = [sys.executable, str(ROOT / "scripts" / "gen_radio_docs.py"), "--check"]
    assert subprocess.run(check, check=False).returncode == 0, (
        "protocol/control.md is stale: run scripts/gen_radio_docs.py"
    )


def test_every_radio_op_has_an_example_in_control_md() -> None:
    text = (ROOT / "protocol" / "control.md").read_text()
    radio = [op for op in OPS if "_" in op and op not in text.split("<!-- radio-ops:start")[0]]
    assert radio  # the radio ops are documented in the generated section only
    for op in radio:
        assert f'"op": "{op}"' in text, op
