"""The shared medium over TCP: a profile file, a robot reading its own transmit queue,
control ops, and delivery at the tick boundary; every wait is on an ack or a delivery."""

from __future__ import annotations

from pathlib import Path

import pytest

from commserver.config import ConfigError, load_radio_profile
from commserver.core.radio.reception import content_bytes
from commserver.exceptions import ServerReplyError
from tests.server.harness import running

SIZE = content_bytes("m") + 4  # each message: content + 4 bytes of overhead
PROFILE = f"""\
[radio.bandwidth]
tx_bits_per_tick = {8 * SIZE}
overhead_bytes = 4
queue_messages = 3

[radio.contention]
model = "collision"
"""


async def test_a_profile_queues_messages_and_the_robot_reads_its_own_queue(
    tmp_path: Path,
) -> None:
    profile = tmp_path / "radio.toml"
    profile.write_text(PROFILE)
    async with running(radio=str(profile)) as sim:
        a = await sim.robot("a")
        await sim.robot("b")
        for _ in range(4):  # one message leaves per tick; the queue holds 3
            await a.send("b", "m")
        queue = await a.tx_queue()  # answered after the four sends were handled
        assert (queue.messages, queue.bytes) == (3, 3 * SIZE)
        assert (queue.tx_bits_per_tick, queue.queue_messages, queue.tick) == (8 * SIZE, 3, 0)
        got = [await sim.step() for _ in range(4)]  # ticks 1..4
        assert [[(d.sent_tick, d.received_tick) for d in g["b"]] for g in got] == [
            [(0, 1)],
            [(0, 2)],
            [(0, 3)],
            [],
        ]
        assert (await a.tx_queue()).messages == 0
        panel = await sim.control()
        record = await panel.get_robot("a")
        assert record["medium"] == {
            "tx_queue": {"messages": 0, "bytes": 0},
            "transmitted": 3,
            "dropped": {"tx_queue_full": 1},
            "lost": {},
        }
        stats = await panel.request("stats")
        assert stats["messages"]["rejected"] == {"tx_queue_full": 1}
        assert stats["messages"]["transmitting"] == 0


async def test_control_ops_turn_contention_on_and_refuse_bad_values_by_name() -> None:
    async with running() as sim:
        for name in ("a", "b", "c"):
            await sim.robot(name)
        panel = await sim.control()
        answer = await panel.request("set_contention", params={"model": "collision"})
        assert answer == {"model": "collision"}
        await sim.robots["a"].send("b", "from a")
        await sim.robots["c"].send("b", "from c")
        got = await sim.step()
        assert got["b"] == []  # heard together: both lost
        queue = await panel.request("get_tx_queue", name="a")
        assert queue["messages"] == 0
        with pytest.raises(ServerReplyError) as info:
            await panel.request("set_robot_bandwidth", name="a", params={"tx_bits_per_tick": -8})
        assert info.value.code == "invalid_args"
        assert "params.tx_bits_per_tick" in info.value.server_message
        record = await panel.get_robot("b")
        assert record["medium"]["lost"] == {"collision": 2}


async def test_a_bad_medium_entry_in_a_profile_is_refused_by_name(tmp_path: Path) -> None:
    profile = tmp_path / "radio.toml"
    profile.write_text('[radio.bandwidth]\noverflow = "spill"\n')
    with pytest.raises(ConfigError, match=r"radio\.bandwidth\.overflow: must be one of"):
        load_radio_profile(profile)


# --- issue 23 item 4: a message rejected at the tick boundary never went on the air ---
async def test_a_message_rejected_at_the_boundary_collides_with_nothing() -> None:
    # Observed before the fix: c got [], {'send_link_down': 1}, {'collision': 1}.
    async with running() as sim:
        for name in ("a", "b", "c"):
            await sim.robot(name)
        panel = await sim.control()
        await panel.request("set_contention", params={"model": "collision"})
        await sim.robots["a"].send("c", "from a")
        await sim.robots["b"].send("c", "from b")
        await panel.shutdown_send_link("a")  # while both messages wait for the boundary
        got = await sim.step()
        stats = await panel.stats()
        record = await panel.get_robot("c")
    assert [d.content for d in got["c"]] == ["from b"]
    assert stats["messages"]["rejected"] == {"send_link_down": 1}
    assert record["medium"]["lost"] == {}


async def test_a_message_rejected_at_the_boundary_leaves_its_sender_hearing() -> None:
    async with running() as sim:
        for name in ("a", "b"):
            await sim.robot(name)
        panel = await sim.control()
        await panel.request("set_contention", params={"half_duplex": True})
        await sim.robots["a"].send("b", "from a")
        await sim.robots["b"].send("a", "from b")
        await panel.shutdown_send_link("a")  # a never transmits, so it is not deaf
        got = await sim.step()
        record = await panel.get_robot("a")
    assert [d.content for d in got["a"]] == ["from b"]
    assert record["medium"]["lost"] == {}


async def test_a_message_rejected_at_the_boundary_uses_no_air_time() -> None:
    # Each message takes 2 ticks on the air.  x is removed while a's message to it
    # waits: it is rejected (unknown_receiver) when it would leave, at tick 2, and the
    # message to y, no longer behind it, leaves at tick 2 too instead of tick 4.
    async with running() as sim:
        for name in ("a", "x", "y"):
            await sim.robot(name)
        panel = await sim.control()
        await panel.request("set_bandwidth", params={"tx_bits_per_tick": 4 * SIZE})
        await panel.request("set_bandwidth", params={"overhead_bytes": 4})
        await sim.robots["a"].send("x", "m")
        await sim.robots["a"].send("y", "m")
        await sim.disconnected("x")
        await panel.remove_robot("x")
        got = [await sim.step() for _ in range(2)]  # ticks 1 and 2
        stats = await panel.stats()
    assert [[(d.sent_tick, d.received_tick) for d in g["y"]] for g in got] == [[], [(0, 2)]]
    assert stats["messages"]["rejected"] == {"unknown_receiver": 1}
