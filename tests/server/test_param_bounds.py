"""Issue 23 items 1, 3, 17 and 18 over a live server: every hostile value the reviews
found is refused with ``invalid_args`` naming the parameter and its bounds, the same
over control TCP and HTTP; a refused op changes nothing; and sends afterwards are
delivered with copies.created == delivered + pending + dropped."""

from __future__ import annotations

import json
from collections.abc import AsyncIterator
from typing import Any

import aiohttp
import pytest

from commserver.client import ControlClient
from commserver.exceptions import ServerReplyError
from tests.server.harness import Sim, running

BIG = 2**64 - 1  # the largest int msgpack carries: TCP can send it, so both paths do
HUGE = 2**64  # past msgpack: only HTTP's JSON can carry it (item 18)

# (op, args, the argument the error must name, a word of the bounds it must quote)
HOSTILE: list[tuple[str, dict[str, Any], str, str]] = [
    ("set_propagation", {"params": {"speed": 5e-324}}, "params.speed", "1e-06"),
    ("set_propagation", {"params": {"speed": 1e-300}}, "params.speed", "1e-06"),
    ("set_jitter", {"params": {"amount": 9e307, "kind": "uniform"}}, "params.amount", "1e+12"),
    ("set_jitter", {"params": {"amount": 1.7e308, "kind": "normal"}}, "params.amount", "1e+12"),
    ("set_delay", {"delay": BIG}, "delay", "1000000000000"),
    ("set_robot_delay", {"robot1": "a", "robot2": "b", "delay": BIG}, "delay", "10000000"),
    ("set_path_loss", {"params": {"exponent": 1e300}}, "params.exponent", "0 to 20"),
    ("set_path_loss", {"params": {"frequency_hz": 5e-324}}, "params.frequency_hz", "1 to"),
    ("set_path_loss", {"params": {"tx_power_dbm": 4000.0}}, "params.tx_power_dbm", "1000"),
    ("set_path_loss", {"params": {"ref_loss_db": -4000.0}}, "params.ref_loss_db", "-300"),
    ("set_reception", {"params": {"noise_floor_dbm": -4000.0}}, "params.noise_floor", "-1000"),
    (
        "set_path_loss",
        {"params": {"kind": "three_log", "breakpoints": [500, 200]}},
        "path_loss.breakpoints",
        "ref_distance < breakpoints[0] < breakpoints[1]",
    ),
    (
        "set_path_loss",
        {"params": {"kind": "three_log", "ref_distance": 300.0}},
        "path_loss.breakpoints",
        "ref_distance < breakpoints[0]",
    ),
    (
        "set_ramp",
        {"params": {"full_range": 30.0, "zero_range": 10.0}},
        "ramp.full_range",
        "at most ramp.zero_range",
    ),
    ("set_reorder", {"params": {"gap": BIG}}, "params.gap", "1 to 1000000000"),
    ("set_bandwidth", {"params": {"tx_bits_per_tick": BIG}}, "params.tx_bits", "0 to"),
    ("set_expiry", {"params": {"ttl_ticks": BIG}}, "params.ttl_ticks", "'none' or"),
    ("set_path_loss", {"params": {"coherence_ticks": BIG}}, "params.coherence", "0 to"),
]
HTTP_ONLY: list[tuple[str, dict[str, Any], str, str]] = [
    ("set_delay", {"delay": HUGE}, "delay", "0 to"),
    ("set_robot_delay", {"robot1": "a", "robot2": "b", "delay": HUGE}, "delay", "0 to"),
    ("set_reorder", {"params": {"gap": HUGE}}, "params.gap", "1 to"),
    ("set_bandwidth", {"params": {"tx_bits_per_tick": HUGE}}, "params.tx_bits", "0 to"),
    ("set_expiry", {"params": {"ttl_ticks": HUGE}}, "params.ttl_ticks", "0 to"),
    ("set_path_loss", {"params": {"coherence_ticks": HUGE}}, "params.coherence", "0 to"),
    ("create_world", {"name": "w", "seed": 10**30}, "seed", "-9223372036854775808 to"),
]


@pytest.fixture
async def web() -> AsyncIterator[tuple[Sim, ControlClient, aiohttp.ClientSession]]:
    async with (
        running(http_port=0) as sim,
        aiohttp.ClientSession(f"http://127.0.0.1:{sim.server.ports['http']}") as session,
    ):
        await sim.robot("a")
        await sim.robot("b")
        sim.env = await sim.environment()
        await sim.env.update(distances=[["a", "b", 1.0]])
        yield sim, await sim.control(), session


async def _state(panel: ControlClient) -> str:
    """Everything a refused op could have changed, as one comparable string."""
    ops = ["get_system", "list_pairs", "get_config", "list_worlds", "get_link_radio"]
    args: dict[str, dict[str, str]] = {"get_link_radio": {"sender": "a", "receiver": "b"}}
    return json.dumps([await panel.request(op, **args.get(op, {})) for op in ops])


async def _http(session: aiohttp.ClientSession, op: str, args: dict[str, Any]) -> dict[str, Any]:
    data, headers = json.dumps(args), {"Content-Type": "application/json"}
    async with session.post(f"/api/ops/{op}", data=data, headers=headers) as response:
        body: dict[str, Any] = await response.json()
        assert response.status == 400, (op, response.status, body)
        return body["error"]  # type: ignore[no-any-return]


async def _still_delivers(sim: Sim, panel: ControlClient) -> None:
    await sim.robots["a"].send("b", "after")
    got = await sim.step()
    assert [d.content for d in got["b"]] == ["after"]
    copies = (await panel.request("stats"))["copies"]
    dropped = sum(copies["dropped"].values())
    assert copies["created"] == copies["delivered"] + copies["pending"] + dropped


@pytest.mark.parametrize(("op", "args", "argument", "bound"), HOSTILE)
async def test_a_hostile_value_is_refused_alike_over_tcp_and_http_and_changes_nothing(
    web: tuple[Sim, ControlClient, aiohttp.ClientSession],
    op: str,
    args: dict[str, Any],
    argument: str,
    bound: str,
) -> None:
    sim, panel, session = web
    before = await _state(panel)
    with pytest.raises(ServerReplyError) as refused:
        await panel.request(op, **args)
    assert refused.value.code == "invalid_args"
    assert refused.value.server_message.startswith(argument), refused.value.server_message
    assert bound in refused.value.server_message
    error = await _http(session, op, args)
    assert error == {"code": "invalid_args", "message": refused.value.server_message}
    assert await _state(panel) == before
    await _still_delivers(sim, panel)


@pytest.mark.parametrize(("op", "args", "argument", "bound"), HTTP_ONLY)
async def test_http_integers_past_64_bits_are_refused_and_never_applied(
    web: tuple[Sim, ControlClient, aiohttp.ClientSession],
    op: str,
    args: dict[str, Any],
    argument: str,
    bound: str,
) -> None:
    sim, panel, session = web
    before = await _state(panel)
    error = await _http(session, op, args)
    assert error["code"] == "invalid_args"
    assert error["message"].startswith(argument), error
    assert bound in error["message"], error
    assert await _state(panel) == before  # a fresh panel's reads still work, unchanged
    fresh = await sim.control()
    assert (await fresh.request("get_system"))["delay"] == 0
    await _still_delivers(sim, panel)


async def test_an_environment_tick_past_the_horizon_is_refused_and_the_clock_stays(
    web: tuple[Sim, ControlClient, aiohttp.ClientSession],
) -> None:
    sim, panel, _session = web
    assert sim.env is not None
    with pytest.raises(ServerReplyError) as refused:
        await sim.env.tick(2**62 + 1)
    assert refused.value.code == "invalid_args"
    assert "4611686018427387904" in refused.value.server_message
    assert (await panel.request("get_system"))["tick"] == 0
    # Like any tick the server cannot take, it closes that environment's connection
    # (protocol/environment.md); a new environment carries on from the same clock.
    sim.env = None
    await _still_delivers(sim, panel)


async def test_an_obstruction_loss_past_its_bound_is_refused(
    web: tuple[Sim, ControlClient, aiohttp.ClientSession],
) -> None:
    sim, _panel, _session = web
    assert sim.env is not None
    with pytest.raises(ServerReplyError) as refused:
        await sim.env.update(obstructions=[{"a": "a", "b": "b", "extra_loss_db": 1e300}])
    assert refused.value.server_message.startswith("obstructions[0].extra_loss_db")
    assert "0 to 1000" in refused.value.server_message
