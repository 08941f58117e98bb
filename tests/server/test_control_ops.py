"""Every control op over the control-panel endpoint."""

from __future__ import annotations

import pytest

from commserver.exceptions import ServerReplyError
from tests.server.harness import Sim


@pytest.fixture
async def panel(sim: Sim):  # type: ignore[no-untyped-def]
    await sim.robot("a", 3)
    await sim.robot("b", 7)
    return await sim.control()


async def test_system_setters_answer_with_the_system(panel) -> None:  # type: ignore[no-untyped-def]
    await panel.shutdown_all_links()
    await panel.set_range(20)
    await panel.set_delay(2)
    result = await panel.set_delivery_prob(80)
    assert result == {
        "link_enabled": False,
        "range": 20,
        "delay": 2,
        "delivery_prob": 80,
        "tick": 0,
    }
    assert (await panel.startup_all_links())["link_enabled"] is True


async def test_range_minus_one_and_null_mean_not_set(panel) -> None:  # type: ignore[no-untyped-def]
    await panel.set_range(20)
    assert (await panel.set_range(-1))["range"] is None
    await panel.set_robot_range("a", 5)
    assert (await panel.set_robot_range("a", None))["range"] is None


@pytest.mark.parametrize(
    ("op", "field", "value"),
    [
        ("shutdown_send_link", "send_link", False),
        ("startup_send_link", "send_link", True),
        ("shutdown_receive_link", "receive_link", False),
        ("startup_receive_link", "receive_link", True),
        ("disable_broadcast", "comm_type", 2),
        ("enable_broadcast", "comm_type", 3),
        ("disable_p2p", "comm_type", 1),
        ("enable_p2p", "comm_type", 3),
        ("enable_multicast", "comm_type", 7),
        ("disable_multicast", "comm_type", 3),
    ],
)
async def test_robot_ops_answer_with_the_record(panel, op: str, field: str, value: object) -> None:  # type: ignore[no-untyped-def]
    assert (await getattr(panel, op)("a"))[field] == value


async def test_get_robot_is_the_full_record(panel) -> None:  # type: ignore[no-untyped-def]
    assert await panel.get_robot("a") == {
        "name": "a",
        "registered": True,
        "comm_type": 3,
        "connected": True,
        "send_link": True,
        "receive_link": True,
        "range": None,
        "groups": [],
        "queued": 0,
        "sent": 0,
        "received": 0,
    }


async def test_robot_listing_and_existence(panel) -> None:  # type: ignore[no-untyped-def]
    assert (
        await panel.list_robots(),
        await panel.is_robot_exist("a"),
        await panel.is_robot_exist("zz"),
    ) == (["a", "b"], True, False)


async def test_pair_parameters_are_symmetric(panel) -> None:  # type: ignore[no-untyped-def]
    await panel.set_robot_delay("a", "b", 3)
    await panel.set_robot_delivery_prob("b", "a", 25)
    assert (
        await panel.get_robot_delay("b", "a"),
        await panel.get_robot_delivery_prob("a", "b"),
    ) == (3, 25)


async def test_groups_by_control_panel(panel) -> None:  # type: ignore[no-untyped-def]
    assert await panel.add_to_group("team", "a") is True
    await panel.add_to_group("team", "b")
    await panel.remove_from_group("team", "a")
    assert await panel.list_groups() == {"team": ["b"]}


async def test_remove_robot_closes_its_connection(sim: Sim, panel) -> None:  # type: ignore[no-untyped-def]
    await panel.remove_robot("a")
    with pytest.raises(ServerReplyError) as info:
        await sim.robots["a"].receive()
    assert (info.value.code, await panel.list_robots()) == ("removed", ["b"])


async def test_stats_has_both_sections(panel) -> None:  # type: ignore[no-untyped-def]
    stats = await panel.stats()
    assert (
        stats["robots"],
        stats["connected"],
        sorted(stats["messages"]),
        sorted(stats["copies"]),
    ) == (
        2,
        2,
        ["accepted", "fanned_out", "rejected"],
        ["created", "delivered", "dropped", "pending"],
    )


@pytest.mark.parametrize(
    ("op", "args", "code", "named"),
    [
        ("teleport", {}, "unknown_op", "teleport"),
        ("set_delay", {"delay": -1}, "invalid_args", "delay"),
        ("set_delay", {}, "invalid_args", "delay"),
        ("set_delivery_prob", {"prob": 101}, "invalid_args", "prob"),
        ("set_robot_delay", {"robot1": "a", "robot2": "z z", "delay": 1}, "invalid_args", "robot2"),
        ("disable_p2p", {"name": "zz"}, "unknown_robot", "zz"),
        ("get_robot", {"name": "ghost"}, "unknown_robot", "ghost"),
    ],
)
async def test_failing_ops_name_what_was_wrong(panel, op, args, code, named) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ServerReplyError) as info:
        await panel.request(op, **args)
    assert (info.value.code, named in info.value.server_message) == (code, True)


async def test_a_failed_op_leaves_the_panel_usable(panel) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ServerReplyError):
        await panel.request("teleport")
    assert (await panel.get_system())["link_enabled"] is True
