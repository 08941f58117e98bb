"""No Docker engine runs here, so the Dockerfile is checked as text against the project."""

from __future__ import annotations

import json
import re
import tomllib
from pathlib import Path

from commserver.config import ServerConfig

ROOT = Path(__file__).resolve().parents[2]
DOCKERFILE = (ROOT / "Dockerfile").read_text()


def instruction(name: str) -> list[str]:
    return [
        line.split(None, 1)[1] for line in DOCKERFILE.splitlines() if line.startswith(name + " ")
    ]


def test_entrypoint_runs_the_real_console_script_on_all_interfaces() -> None:
    entrypoint = json.loads(instruction("ENTRYPOINT")[0])
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    assert (entrypoint[0] in scripts, entrypoint[1:]) == (True, ["serve", "--host", "0.0.0.0"])


def test_exposed_ports_are_the_defaults() -> None:
    exposed = sorted(int(p) for p in re.findall(r"\d+", instruction("EXPOSE")[0]))
    assert exposed == sorted(ServerConfig().endpoint_ports().values())


def test_runs_as_a_non_root_user() -> None:
    assert instruction("USER") == ["commserver"]
