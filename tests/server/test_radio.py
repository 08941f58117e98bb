"""Radio v2 over TCP: a profile file, control ops, obstruction from the environment,
opt-in delivery metadata, link statistics; every wait is on an ack or a delivery."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from commserver.client import RobotClient
from commserver.exceptions import ServerReplyError
from tests.server.harness import running

PROFILE = """\
[radio]
link_stats = true

[radio.path_loss]
kind = "log_distance"
exponent = 2.0
shadowing_sigma_db = 0.0

[radio.reception]
kind = "threshold"
sensitivity_dbm = -80.0
"""


async def test_a_profile_file_sets_the_radio_and_metadata_says_what_it_did(
    tmp_path: Path,
) -> None:
    profile = tmp_path / "radio.toml"
    profile.write_text(PROFILE)
    async with running(radio=str(profile)) as sim:
        near = await sim.robot("near", radio_metadata=True)
        await sim.robot("src")
        far = await sim.robot("far")
        sim.env = env = await sim.environment()
        positions = {"src": [0.0, 0.0], "near": [10.0, 0.0], "far": [1000.0, 10.0]}
        await env.update(positions=positions)
        await sim.robots["src"].broadcast("hi")
        # tx 20 dBm, PL = 40 + 20 log10(d): near (10) gets -40 dBm, far (~1000) -100
        got = await sim.step()
        assert [d.content for d in got["far"]] == []
        (delivered,) = got["near"]
        assert delivered.radio is not None
        assert delivered.radio["rx_power_dbm"] == pytest.approx(20 - 40 - 20)
        assert delivered.radio["distance"] == pytest.approx(10.0)
        assert delivered.radio["delay"] == {"base": 0, "propagation": 0, "jitter": 0}
        assert delivered.radio["duplicate"] is False
        panel = await sim.control()
        stats = await panel.request("link_stats", query={"robot": "far"})
        assert {
            "sender": "src",
            "receiver": "far",
            "attempts": 1,
            "delivered": 0,
            "dropped": {"below_sensitivity": 1},
        } in stats["links"]
        assert far.radio_metadata is False
        assert near.radio_metadata is True


async def test_a_robot_without_metadata_gets_none_of_it() -> None:
    async with running() as sim:
        await sim.robot("a")
        await sim.robot("b")
        await sim.robots["a"].send("b", 1)
        (delivered,) = (await sim.step())["b"]
        assert delivered.radio is None


async def test_the_environment_blocks_a_link_and_a_panel_reads_it() -> None:
    async with running() as sim:
        await sim.robot("a")
        await sim.robot("b")
        panel = await sim.control()
        await panel.request("set_link_stats", enabled=True)
        sim.env = env = await sim.environment()
        await env.update(obstructions=[{"a": "a", "b": "b", "blocked": True}])
        await sim.robots["a"].send("b", "through the wall")
        got = await sim.step()
        assert got["b"] == []
        stats = await panel.request("link_stats", query={"sender": "a", "receiver": "b"})
        assert stats["links"][0]["dropped"] == {"blocked": 1}
        await env.update(obstructions=[{"a": "a", "b": "b"}])
        await sim.robots["a"].send("b", "open again")
        got = await sim.step()
        assert [d.content for d in got["b"]] == ["open again"]


async def test_control_ops_set_a_model_and_refuse_bad_values_by_name() -> None:
    async with running() as sim:
        await sim.robot("a")
        await sim.robot("b")
        panel = await sim.control()
        answer = await panel.request(
            "set_link_duplication", sender="a", receiver="b", params={"prob": 1}
        )
        assert answer == {"prob": 1.0}
        await sim.robots["a"].send("b", "twice")
        got = await sim.step()
        assert [d.content for d in got["b"]] == ["twice", "twice"]
        with pytest.raises(ServerReplyError) as info:
            await panel.request("set_burst_loss", params={"p": 2})
        assert info.value.code == "invalid_args"
        assert "params.p" in info.value.server_message


async def test_a_bad_obstruction_row_is_refused_by_name_and_moves_nothing() -> None:
    async with running() as sim:
        sim.env = env = await sim.environment()
        with pytest.raises(ServerReplyError) as info:
            await env.update(obstructions=[{"a": "x", "b": "y", "extra_loss_db": -3}])
        assert "obstructions[0].extra_loss_db" in info.value.server_message
        assert sim.server.core.radio.obstructions.links == {}


class BadHello(RobotClient):
    def hello(self) -> dict[str, Any]:
        return {**super().hello(), "radio_metadata": "yes"}


async def test_a_hello_with_a_bad_radio_metadata_flag_is_refused_by_name() -> None:
    async with running() as sim:
        robot = BadHello("r", 7, port=sim.server.ports["robot"])
        with pytest.raises(ServerReplyError) as info:
            await robot.connect()
        assert "radio_metadata" in info.value.server_message
        await robot.close()
