"""The radio page's (docs/radio.md) profiles are valid profiles; its figure is there."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from commserver.config import load_radio_profile

ROOT = Path(__file__).resolve().parents[2]


def radio_section() -> str:
    return (ROOT / "docs" / "radio.md").read_text()


def test_every_toml_block_of_the_radio_section_is_a_valid_profile(tmp_path: Path) -> None:
    blocks = re.findall(r"```toml\n(.*?)```", radio_section(), re.S)
    assert len(blocks) == 1  # scoped entries (the recipes' profiles: tests/test_recipes.py)
    for index, block in enumerate(blocks):
        path = tmp_path / f"profile{index}.toml"
        path.write_text(block)
        assert load_radio_profile(path)


def test_the_figure_is_there() -> None:
    (image,) = re.findall(r"!\[[^]]*\]\(([^)]+)\)", radio_section())
    assert (ROOT / "docs" / image).read_bytes()[:4] == b"\x89PNG"


def test_every_ctl_line_of_the_radio_section_runs_against_a_live_server(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from commserver.cli import main
    from tests.reliability.live import ServerThread, robot

    (block,) = re.findall(r"```sh\n(.*?)```", radio_section(), re.S)
    lines = [
        shlex.split(line.split("  #")[0])[1:]
        for line in block.splitlines()
        if line.startswith("commserver ctl ")
    ]
    assert len(lines) >= 5
    with ServerThread() as live, robot(live.port("robot"), "r1"), robot(live.port("robot"), "r2"):
        port = str(live.port("control"))
        for args in lines:
            assert main([*args, "--port", port]) == 0, (args, capsys.readouterr().err)
