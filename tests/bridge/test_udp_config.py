"""The UDP bridge's config: what it accepts, and a clear line for what it refuses."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from commserver.bridge.plan import PlanError
from commserver.bridge.udp import load_config, parse_config
from commserver.cli import main

TWO = {"robots": {"a": {"app": "127.0.0.1:9001"}, "b": {"app": "[::1]:9002"}}}


def test_a_config_gives_each_robot_its_application_address() -> None:
    config = parse_config(TWO)
    assert config.apps == {"a": ("127.0.0.1", 9001), "b": ("::1", 9002)}
    assert config.base_port == 0


@pytest.mark.parametrize(
    ("raw", "why"),
    [
        ({"robots": {"a": {"app": "127.0.0.1:1"}}}, "two robots at least"),
        ({**TWO, "extra": 1}, "unknown key"),
        ({"robots": {**TWO["robots"], "c": {"app": "10.0.0.5:9"}}}, "loopback address"),
        ({"robots": {**TWO["robots"], "c": {"app": "localhost"}}}, "HOST:PORT"),
        ({"robots": {**TWO["robots"], "c": {"app": "127.0.0.1:70000"}}}, "port 1-65535"),
        ({"robots": {**TWO["robots"], "broadcast": {"app": "127.0.0.1:9"}}}, "robot name"),
        ({**TWO, "base_port": 80}, "base_port 80"),
        ({**TWO, "base_port": True}, "base_port True"),
    ],
)
def test_a_bad_config_is_refused_naming_what_is_wrong(raw: dict[str, Any], why: str) -> None:
    with pytest.raises(PlanError, match=why):
        parse_config(raw)


def test_the_command_refuses_a_bad_file_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "bridge.toml"
    path.write_text("robots = [")
    with pytest.raises(PlanError):
        load_config(path)
    assert main(["bridge", "udp", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"commserver bridge udp: {path}: ")
    assert err.count("\n") == 1
