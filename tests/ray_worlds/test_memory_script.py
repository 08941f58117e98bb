"""scripts/ray_world_memory.py measures what it says, on the session's local Ray."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("ray", reason="the 'ray' extra is not installed")

import ray

from commserver.ray import hosts

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "ray_world_memory.py"


def load_script() -> Any:
    spec = importlib.util.spec_from_file_location("ray_world_memory", SCRIPT)
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_memory_script_creates_its_worlds_in_one_host_and_cleans_up(cluster: Any) -> None:
    figures = load_script().measure(5)
    assert (figures["worlds"], figures["burst"]) == (5, False)
    # One server per host: robot, environment, control and HTTP ports, however many worlds.
    assert figures["host_ports"] == 4
    # Both are Python processes with Ray loaded (tens of MB); the host imports commserver too.
    assert 10 < figures["bare_actor_mb"] < figures["idle_host_mb"]
    assert figures["host_with_worlds_mb"] >= figures["idle_host_mb"] - 1  # RSS noise: 1 MB
    assert "commserver-host-memory" not in hosts()  # its actors are gone
    assert ray.is_initialized()
