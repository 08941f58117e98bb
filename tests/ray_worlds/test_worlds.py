"""One server, many worlds: the world host's body, without a Ray process."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import pytest

pytest.importorskip("ray", reason="the 'ray' extra is not installed")

from commserver.client import ControlClient, RobotClient
from commserver.config import FIELDS, ConfigError
from commserver.exceptions import InvalidArgumentError, ModelError, ServerReplyError
from commserver.ray import (
    Endpoints,
    UnknownWorldError,
    WorldExistsError,
    WorldLostError,
    Worlds,
)
from commserver.ray.worlds import host_config
from commserver.server import worlds as server_worlds
from tests.ray_worlds.drive import WAIT, drive


def test_the_world_errors_are_the_servers_own() -> None:
    # Whatever module they are defined in, the host raises the classes the server raises.
    assert (UnknownWorldError, WorldExistsError) == (
        server_worlds.UnknownWorldError,
        server_worlds.WorldExistsError,
    )
    assert issubclass(WorldLostError, server_worlds.UnknownWorldError)
    assert (WorldLostError.code, UnknownWorldError.code) == ("world_lost", "unknown_world")


async def test_same_seed_same_deliveries_alone_or_beside_busy_worlds() -> None:
    worlds = Worlds()
    try:
        alone = await worlds.create_world("alone", seed=42)
        got_alone = await drive(alone)
        twin = await worlds.create_world("twin", seed=42)
        other = await worlds.create_world("other", seed=43)
        busy = [await worlds.create_world(f"busy{i}", seed=i) for i in range(3)]
        every = (alone, twin, other, *busy)
        # One server: every world is reached on the host's one set of ports, by its name.
        assert {(e.robot, e.environment, e.control) for e in every} == {
            (
                worlds.server.ports["robot"],
                worlds.server.ports["environment"],
                worlds.server.ports["control"],
            )
        }
        assert [e.world for e in every] == ["alone", "twin", "other", "busy0", "busy1", "busy2"]
        # The twin runs while four other worlds are driven through the same ports at once.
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


async def test_a_world_takes_its_radio_and_the_host_its_server_settings() -> None:
    worlds = Worlds(config={"max_robots": 3})
    try:
        radio = {"path_loss": {"kind": "log_distance", "exponent": 3.0}}
        ends = await worlds.create_world("q", seed=1, radio=radio)
        world = worlds.server.worlds.get("q")
        assert (world.seed, world.config.max_robots, world.core.profile) == (1, 3, radio)
        assert worlds.list_worlds() == {
            "q": {"state": "running", **ends.as_dict(), "tick": 0, "robots": 0, "connections": 0}
        }
        assert worlds.specs["q"] == {"seed": 1, "radio": radio}
    finally:
        await worlds.close()


def test_a_hosts_settings_are_checked_by_name() -> None:
    with pytest.raises(ConfigError, match="'robot_port' is set by the world host itself"):
        Worlds(config={"robot_port": 7100})
    with pytest.raises(ConfigError, match="'seed' is set by the world host itself"):
        Worlds(config={"seed": 3})
    with pytest.raises(ConfigError, match="unknown setting 'colour'"):
        Worlds(config={"colour": "red"})
    with pytest.raises(ConfigError, match="did you mean 'queue_limit'"):
        Worlds(config={"queue_limt": 5})
    with pytest.raises(ConfigError, match="max_robots: must be at least 1"):
        Worlds(config={"max_robots": 0})


async def test_bad_worlds_are_refused_by_the_servers_registry() -> None:
    worlds = Worlds()
    try:
        await worlds.create_world("q")
        with pytest.raises(WorldExistsError, match="'q' already exists"):
            await worlds.create_world("q")
        with pytest.raises(InvalidArgumentError, match="'default' is every host's own world"):
            await worlds.create_world("default")
        with pytest.raises(InvalidArgumentError, match="name: may contain only letters"):
            await worlds.create_world("a b")
        with pytest.raises(InvalidArgumentError, match="seed: must be an integer"):
            await worlds.create_world("p", seed="7")  # type: ignore[arg-type]
        with pytest.raises(ModelError, match=r"radio\.path_loss"):
            await worlds.create_world("p", radio={"path_loss": {"kind": "no-such-kind"}})
        assert list(worlds.list_worlds()) == ["q"]  # no failed attempt left anything behind
        assert [w.name for w in worlds.server.worlds] == ["default", "q"]
    finally:
        await worlds.close()


async def test_remove_world_closes_its_connections_with_world_removed() -> None:
    worlds = Worlds()
    try:
        gone = await worlds.create_world("gone", seed=0)
        kept = await worlds.create_world("kept", seed=0)
        async with (
            RobotClient("a", host=gone.host, port=gone.robot, world="gone") as a,
            RobotClient("a", host=kept.host, port=kept.robot, world="kept") as b,
        ):
            assert await worlds.remove_world("gone") == {"removed": "gone", "connections_closed": 1}
            with pytest.raises(ServerReplyError) as info:
                await asyncio.wait_for(a.until_tick(10**9), WAIT)
            assert info.value.code == "world_removed"
            await asyncio.wait_for(b.ping(), WAIT)  # the other world's robot still answers
        assert list(worlds.list_worlds()) == ["kept"]
        with pytest.raises(UnknownWorldError, match="no world named 'gone'"):
            worlds.get("gone")
        with pytest.raises(UnknownWorldError):
            await worlds.remove_world("gone")
        with pytest.raises(ServerReplyError) as refused:  # its name is refused at hello
            await drive(gone, ticks=1, robots=1)
        assert refused.value.code == "unknown_world"
    finally:
        await worlds.close()


async def test_after_a_restart_the_worlds_it_held_are_reported_lost(tmp_path: Path) -> None:
    spec = tmp_path / "host.json"
    before = Worlds()
    before.recover(spec, restarted=False)
    radio = {"path_loss": {"kind": "friis"}}
    await before.create_world("kept", seed=5, radio=radio)
    await before.create_world("dropped", seed=6)
    await before.remove_world("dropped")
    saved = json.loads(spec.read_text())  # as a killed host leaves it: no orderly close
    assert saved == {"running": {"kept": {"seed": 5, "radio": radio}}, "lost": {}}
    await before.close()
    spec.write_text(json.dumps(saved))
    after = Worlds()
    after.recover(spec, restarted=True)
    lost = {"state": "lost", "world": "kept", "seed": 5, "radio": radio}
    assert after.list_worlds() == {"kept": lost}
    with pytest.raises(WorldLostError, match="'kept' was lost when its host restarted"):
        after.get("kept")
    await after.start()  # a client still holding the old endpoints is told, not "unknown"
    with pytest.raises(ServerReplyError) as refused:
        await RobotClient("r", port=after.server.ports["robot"], world="kept").connect()
    assert refused.value.code == "world_lost"
    assert "world 'kept' was lost when its host restarted; create it again" in str(refused.value)
    await after.close()
    again = Worlds()
    again.recover(spec, restarted=True)  # a second restart still remembers the loss
    assert again.list_worlds() == {"kept": lost}
    await again.create_world("kept", seed=5)  # created again: running, no longer lost
    try:
        assert again.list_worlds()["kept"]["state"] == "running"
    finally:
        await again.close()


def test_every_listener_of_a_host_gets_a_port_the_os_picks() -> None:
    config = host_config("127.0.0.1", {"queue_limit": 5})
    ports = {name: getattr(config, name) for name in FIELDS if name.endswith("_port")}
    assert set(ports) >= {"robot_port", "environment_port", "control_port"}
    # 0 (ephemeral) for listeners on by default, None for those off: never a fixed port.
    assert set(ports.values()) <= {0, None}
    assert (config.queue_limit, config.host) == (5, "127.0.0.1")


def test_endpoints_keep_other_listeners_apart() -> None:
    ports = {"robot": 1, "environment": 2, "control": 3, "http": 4}
    ends = Endpoints.of("w", 9, "127.0.0.1", ports, "host-a")
    assert (ends.robot, ends.environment, ends.control, ends.extra) == (1, 2, 3, {"http": 4})
    assert Endpoints(**ends.as_dict()) == ends
    listing = {"state": "running", **ends.as_dict(), "tick": 3, "robots": 2, "connections": 2}
    assert Endpoints.from_listing(listing) == ends


async def test_world_ops_on_the_hosts_own_control_port_keep_its_records(tmp_path: Path) -> None:
    spec = tmp_path / "host.json"
    worlds = Worlds()
    worlds.recover(spec, restarted=False)
    try:
        await worlds.create_world("by-actor", seed=1)
        port = worlds.server.ports["control"]
        async with ControlClient(port=port) as panel:
            await panel.request("create_world", name="by-ctl", seed=2)
            await panel.request("remove_world", name="by-actor")
            with pytest.raises(ServerReplyError, match="default world cannot be removed"):
                await panel.request("remove_world", name="default")
        assert list(worlds.list_worlds()) == ["by-ctl"]  # no stale entry for by-actor
        assert worlds.get("by-ctl").seed == 2
        saved = json.loads(spec.read_text())  # a restart would report by-ctl lost
        assert saved["running"] == {"by-ctl": {"seed": 2, "radio": None}}
    finally:
        await worlds.close()
