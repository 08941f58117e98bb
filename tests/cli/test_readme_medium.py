"""The medium page's (docs/medium.md) profiles are valid profiles; its figure is there."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from commserver.config import load_radio_profile
from commserver.core import CommSystem

ROOT = Path(__file__).resolve().parents[2]


def medium_section() -> str:
    return (ROOT / "docs" / "medium.md").read_text().split("<!-- medium-ops:start", 1)[0]


def test_every_toml_block_of_the_medium_section_is_a_valid_profile(tmp_path: Path) -> None:
    blocks = re.findall(r"```toml\n(.*?)```", medium_section(), re.S)
    assert len(blocks) == 2  # SubT-like and Cooja-like
    for index, block in enumerate(blocks):
        path = tmp_path / f"profile{index}.toml"
        path.write_text("[radio]\n" + block)
        system = CommSystem()
        system.load_radio_profile(load_radio_profile(path))
        assert system.medium.boundary  # the profile switched the medium on


def test_the_figure_is_there() -> None:
    (image,) = re.findall(r"!\[[^]]*\]\(([^)]+)\)", medium_section())
    assert (ROOT / "docs" / image).read_bytes()[:4] == b"\x89PNG"


def test_every_ctl_line_of_the_medium_section_runs_against_a_live_server(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from commserver.cli import main
    from tests.reliability.live import ServerThread, robot

    (block,) = re.findall(r"```sh\n(.*?)```", medium_section(), re.S)
    lines = [shlex.split(line)[1:] for line in block.splitlines() if line.startswith("commserver ")]
    assert len(lines) == 6
    with ServerThread() as live, robot(live.port("robot"), "r1"), robot(live.port("robot"), "r2"):
        port = str(live.port("control"))
        for args in lines:
            assert main([*args, "--port", port]) == 0, (args, capsys.readouterr().err)
