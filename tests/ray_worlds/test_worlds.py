"""Many worlds on one event loop (the world host's body, without a Ray process)."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import pytest

pytest.importorskip("ray", reason="the 'ray' extra is not installed")

from commserver.config import FIELDS, ConfigError
from commserver.exceptions import ModelError
from commserver.ray import (
    Endpoints,
    UnknownWorldError,
    WorldExistsError,
    WorldLostError,
    Worlds,
)
from commserver.ray.worlds import world_config
from tests.ray_worlds.drive import drive


async def test_same_seed_same_deliveries_alone_or_beside_busy_worlds() -> None:
    worlds = Worlds()
    try:
        alone = await worlds.create_world("alone", seed=42)
        got_alone = await drive(alone)
        twin = await worlds.create_world("twin", seed=42)
        other = await worlds.create_world("other", seed=43)
        busy = [await worlds.create_world(f"busy{i}", seed=i) for i in range(3)]
        ports = {e.robot for e in (alone, twin, other, *busy)} | {alone.control, twin.control}
        assert len(ports) == 8  # each world listens on its own ports
        # The twin runs while four other worlds are driven on the same loop at once.
        got_twin, got_other, *_ = await asyncio.gather(
            drive(twin), drive(other), *(drive(b, ticks=8, robots=6) for b in busy)
        )
    finally:
        await worlds.close()
    # 5 ticks x 4 robots x 3 receivers = 60 copies at 50 %: equal by chance with p = 2**-60.
    assert got_twin == got_alone
    assert got_other != got_alone
    delivered = sum(len(v) for v in got_alone.values())
    assert 0 < delivered < 60


async def test_a_world_gets_its_config_and_the_host_keeps_the_ports() -> None:
    worlds = Worlds()
    try:
        ends = await worlds.create_world("q", seed=1, config={"max_robots": 3})
        assert worlds.servers["q"].config.max_robots == 3
        assert worlds.servers["q"].config.seed == 1
        assert worlds.list_worlds() == {"q": {"state": "running", **ends.as_dict()}}
        with pytest.raises(ConfigError, match="'robot_port' is set by the world host"):
            await worlds.create_world("p", config={"robot_port": 7100})
        with pytest.raises(ConfigError, match="unknown setting 'colour'"):
            await worlds.create_world("p", config={"colour": "red"})
        with pytest.raises(ConfigError, match="did you mean 'queue_limit'"):
            await worlds.create_world("p", config={"queue_limt": 5})
        with pytest.raises(ConfigError, match="max_robots: must be at least 1"):
            await worlds.create_world("p", config={"max_robots": 0})
        with pytest.raises(WorldExistsError, match="'q' already exists"):
            await worlds.create_world("q")
        with pytest.raises(ModelError, match="non-empty printable string"):
            await worlds.create_world("")
        with pytest.raises(ModelError, match="seed: expected an integer"):
            await worlds.create_world("p", seed="7")  # type: ignore[arg-type]
        assert list(worlds.list_worlds()) == ["q"]  # no failed attempt left anything behind
    finally:
        await worlds.close()


async def test_remove_world_closes_it_and_forgets_it() -> None:
    worlds = Worlds()
    ends = await worlds.create_world("gone", seed=0)
    await worlds.remove_world("gone")
    assert worlds.list_worlds() == {}
    with pytest.raises(UnknownWorldError, match="no world named 'gone'"):
        worlds.get("gone")
    with pytest.raises(UnknownWorldError):
        await worlds.remove_world("gone")
    with pytest.raises(OSError):  # nothing listens on its robot port any more
        await drive(ends)


async def test_after_a_restart_the_worlds_it_held_are_reported_lost(tmp_path: Path) -> None:
    spec = tmp_path / "host.json"
    before = Worlds()
    before.recover(spec, restarted=False)
    await before.create_world("kept", seed=5, config={"queue_limit": 9})
    await before.create_world("dropped", seed=6)
    await before.remove_world("dropped")
    await before.close()
    spec.write_text(
        json.dumps({"running": {"kept": {"seed": 5, "config": {"queue_limit": 9}}}, "lost": {}})
    )  # as a killed host leaves it: no orderly close
    after = Worlds()
    after.recover(spec, restarted=True)
    lost = {"state": "lost", "world": "kept", "seed": 5, "config": {"queue_limit": 9}}
    assert after.list_worlds() == {"kept": lost}
    with pytest.raises(WorldLostError, match="'kept' was lost when its host restarted"):
        after.get("kept")
    again = Worlds()
    again.recover(spec, restarted=True)  # a second restart still remembers the loss
    assert again.list_worlds() == {"kept": lost}
    await again.create_world("kept", seed=5)  # created again: running, no longer lost
    try:
        assert again.list_worlds()["kept"]["state"] == "running"
    finally:
        await again.close()


def test_every_listener_of_a_world_gets_a_port_the_os_picks() -> None:
    config = world_config(3, "127.0.0.1", {"queue_limit": 5})
    ports = {name: getattr(config, name) for name in FIELDS if name.endswith("_port")}
    assert set(ports) >= {"robot_port", "environment_port", "control_port"}
    # 0 (ephemeral) for listeners on by default, None for those off: never a fixed port.
    assert set(ports.values()) <= {0, None}
    assert (config.seed, config.queue_limit, config.host) == (3, 5, "127.0.0.1")


def test_endpoints_keep_other_listeners_apart() -> None:
    ports = {"robot": 1, "environment": 2, "control": 3, "http": 4}
    ends = Endpoints.of("w", 9, "127.0.0.1", ports, "host-a")
    assert (ends.robot, ends.environment, ends.control, ends.extra) == (1, 2, 3, {"http": 4})
    assert Endpoints(**ends.as_dict()) == ends
