"""Send-made-due copies go out in one round per receiver per event-loop turn
(``World.deliver_soon``): the reads of one turn share it, a tick, a world's removal or a
receiver's departure in between neither reorders nor loses a copy.

The world is real (its core, its outboxes); the sessions are stand-ins whose outbox
writes into a recording transport, so each write is a round that reached the socket.
"""

from __future__ import annotations

import asyncio
from collections import Counter
from typing import Any

import msgspec
import pytest

from commserver.core import Kind
from commserver.protocol.codec import pack
from commserver.protocol.framing import FrameDecoder, encode_frame
from commserver.server.ops import FACES
from commserver.server.outbox import Outbox
from commserver.server.worlds import World, WorldRegistry
from tests.server.harness import make_config
from tests.server.test_outbox import Writer

CONTENT = msgspec.msgpack.encode("hello")


class Peer:
    """A robot's session as its world sees it (``worlds.RobotPeer``)."""

    endpoint = "robot"

    def __init__(self, name: str, step_markers: bool = False) -> None:
        self.name: str | None = name
        self.step_markers = step_markers
        self.radio_metadata = False
        self.slow_episode = False
        self.slow_timer: asyncio.TimerHandle | None = None
        self.writer = Writer()
        self.outbox = Outbox(self.writer, 64, 1 << 20)  # type: ignore[arg-type]

    def kick(self, code: str, message: str) -> None:
        self.outbox.put(encode_frame(pack({"type": "error", "code": code})), force=True)
        self.outbox.seal()

    @property
    def writes(self) -> list[bytes]:
        """What reached the transport, one item per write."""
        return self.writer.transport.written

    def frames(self) -> list[dict[str, Any]]:
        """Every frame it was given, written or still queued, in order."""
        decoder = FrameDecoder()
        decoder.receive_data(b"".join(self.writes) + b"".join(self.outbox._frames))
        return [msgspec.msgpack.decode(p) for p in decoder.frames_received()]


def world_of(
    names: str, world: World | None = None, **config: Any
) -> tuple[World, dict[str, Peer]]:
    """A world with these robots registered and connected, each with its session."""
    world = world or World("w", make_config(**config), Counter())
    peers = {}
    for name in names:
        world.core.register(name, 7)
        peers[name] = world.robots[name] = Peer(name, step_markers=True)
        world.sessions.add(peers[name])
    return world, peers


def broadcast(world: World, sender: str) -> None:
    """A robot's read holding one broadcast, as the robot endpoint hands it over."""
    result = world.core.send(sender, Kind.BROADCAST, "broadcast", CONTENT)
    world.deliver_soon(result.due_now)


async def one_turn() -> None:
    """Return after the callbacks scheduled so far ran (ordering, not time: the loop
    runs its ready callbacks in the order they were scheduled)."""
    loop = asyncio.get_running_loop()
    turn = loop.create_future()
    loop.call_soon(turn.set_result, None)
    await turn


def senders(peer: Peer) -> list[object]:
    return [f.get("from", f["type"]) for f in peer.frames()]


async def test_the_reads_of_one_turn_share_one_round_per_receiver() -> None:
    world, peers = world_of("abcr")
    for sender in "abc":
        broadcast(world, sender)
    assert all(not p.writes for p in peers.values())  # nothing until the turn's round
    await one_turn()
    # One write per receiver holding every copy of the turn, in send order.
    assert [len(p.writes) for p in peers.values()] == [1, 1, 1, 1]
    assert [senders(p) for p in peers.values()] == [["b", "c"], ["a", "c"], ["a", "b"], list("abc")]
    stats = world.core.snapshot_stats()
    assert (stats["copies"]["delivered"], stats["copies"]["pending"]) == (9, 0)  # type: ignore[index]
    assert world.soon == {}


async def test_a_tick_in_the_same_turn_keeps_each_receivers_order() -> None:
    """The turn's round runs before the clock moves: a's copies (received at tick 0)
    come before tick 1's marker and b's copies, and count latency 0, as when each read
    delivered at once."""
    world, peers = world_of("abr", metrics_port=0)
    broadcast(world, "a")
    delivered, waits = world.begin_tick(1)
    broadcast(world, "b")
    await one_turn()
    for wait in waits:  # the markers' writes (queued: the writer task sends them)
        wait.close()  # type: ignore[attr-defined]
    assert delivered == 0  # the tick found no copy of its own: the sends' round had them
    assert [(f["type"], f.get("from"), f.get("received_tick")) for f in peers["r"].frames()] == [
        ("deliver", "a", 0),
        ("tick", None, None),
        ("deliver", "b", 1),
    ]
    assert world.latency == Counter({0: 4})


@pytest.mark.parametrize("how", ["disconnected", "sealed", "removed"])
async def test_a_receiver_gone_before_the_round_gets_nothing_and_loses_nothing(how: str) -> None:
    world, peers = world_of("ar")
    broadcast(world, "a")
    if how == "disconnected":  # what RobotSession.on_close does
        del world.robots["r"]
        world.core.disconnect("r")
    elif how == "sealed":  # its connection is closing (a kick, the shutdown)
        peers["r"].outbox.seal()
    else:
        world.core.remove_robot("r")
    await one_turn()
    assert peers["r"].frames() == []
    stats: Any = world.core.snapshot_stats()
    if how == "removed":  # counted as the removal's drop, as with any queued copy
        assert stats["copies"]["dropped"]["removed"] == 1
        return
    assert (world.core.count_due("r"), stats["copies"]["pending"]) == (1, 1)
    if how == "disconnected":  # it resumes: the copy is handed out then
        world.core.register("r", 7)
        world.robots["r"] = again = Peer("r")
        assert world.deliver(["r"]) == 1
        assert senders(again) == ["a"]


async def test_removing_the_world_hands_out_the_round_before_the_kicks() -> None:
    registry = WorldRegistry(make_config(), Counter())
    world, peers = world_of("ar", registry.create("w"))
    broadcast(world, "a")
    registry.remove("w")
    await one_turn()  # the cancelled round does not run again
    assert senders(peers["r"]) == ["a", "error"]
    assert [f.get("code") for f in peers["r"].frames()] == [None, "world_removed"]
    assert world.core.snapshot_stats()["copies"]["delivered"] == 1  # type: ignore[index]


@pytest.mark.parametrize("via", sorted(FACES))
async def test_an_op_from_any_face_runs_after_the_turns_round(via: str) -> None:
    """Every face (HTTP and the panel among them, a scenario) runs its ops through
    ``CommServer.run_op``: the op sees the turn's copies handed out."""
    from commserver.server.app import CommServer

    server = CommServer(make_config())
    world, peers = world_of("ab", server.world())
    broadcast(world, "a")
    stats = server.run_op(world, "stats", {}, via)
    assert stats["copies"]["delivered"] == 1  # type: ignore[index]
    assert senders(peers["b"]) == ["a"]
