"""Replies pair with their requests (issue 23 item 6), and the clients' queues are bounded
with a count of what they dropped (item 16)."""

from __future__ import annotations

import asyncio

import pytest

from commserver.client import ControlClient, RobotClient, ServerReplyError
from commserver.client import base as client_base
from commserver.client import control_client as client_control
from commserver.protocol import robot as frames
from tests.client.fake import scripted_server
from tests.server.harness import WAIT, running

WELCOME = {"type": "welcome", "name": "r1", "comm_type": 7, "tick": 0, "resumed": False}


async def test_an_earlier_sends_error_is_not_taken_as_a_requests_answer() -> None:
    # A rate of 0.001/s with a burst of 1: the first send is taken, the second refused
    # with the non-fatal rate_limited, whatever the timing.  That error arrived while
    # join awaited its reply and was taken as join's answer; from then on every reply
    # was one request late (tx_queue got Joined, ping got TxQueue).
    async with running(rate_limit=0.001, rate_burst=1) as sim:
        robot = await sim.robot("a", step_markers=False)
        await robot.send("broadcast", 1)
        await robot.send("broadcast", 2)  # rate_limited
        await asyncio.wait_for(robot.join("g"), WAIT)
        queue = await asyncio.wait_for(robot.tx_queue(), WAIT)
        assert isinstance(queue, frames.TxQueue)
        await asyncio.wait_for(robot.ping(), WAIT)
        await asyncio.wait_for(robot.leave("g"), WAIT)
        with pytest.raises(ServerReplyError) as info:
            await asyncio.wait_for(robot.receive(), WAIT)  # the send's error, for the sender
        assert info.value.code == "rate_limited"
        panel = await sim.control()
        assert await panel.list_groups() == {}  # join and leave both took effect, in order


async def test_a_requests_own_error_is_still_its_answer() -> None:
    # The barrier must not swallow the request's own refusal: an invalid group name is
    # refused with invalid_args as join's answer, after an earlier (accepted) send.
    async with running() as sim:
        robot = await sim.robot("a", step_markers=False)
        await robot.send("broadcast", 1)
        with pytest.raises(ServerReplyError) as info:
            await asyncio.wait_for(robot.join("bad name!"), WAIT)
        assert info.value.code == "invalid_args"
        await asyncio.wait_for(robot.join("good"), WAIT)  # the next request pairs rightly


async def test_a_cancelled_requests_late_answer_is_dropped_and_counted() -> None:
    # The first ping is cancelled before its pong; the server answers it late, just
    # before the second ping's own pong.  The second ping must not take the first's.
    pings: list[object] = []

    def answer(frame: dict[str, object]) -> list[dict[str, object]]:
        if frame["type"] != "ping":
            return []
        pings.append(frame.get("id"))
        if len(pings) == 1:
            return []  # late: it comes with the next answer
        return [{"type": "pong", "id": pings[-2]}, {"type": "pong", "id": pings[-1]}]

    server = scripted_server(answer, WELCOME)
    async with server as port, RobotClient("r1", port=port) as robot:
        with pytest.raises(TimeoutError):
            await asyncio.wait_for(robot.ping(), 0.05)  # never answered in time: cancelled
        await asyncio.wait_for(robot.ping(), WAIT)
        assert robot.replies_dropped == 1  # the first ping's pong, nobody's answer now
        assert robot._replies.qsize() == 0  # nothing left over for the next request
    assert len(pings) == 2
    assert pings[0] != pings[1]


async def test_the_reply_queue_is_bounded_and_counts_what_it_dropped(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(client_base, "MAX_REPLIES", 4)
    async with running() as sim:
        robot = RobotClient("a", port=sim.server.ports["robot"])
        await robot.connect()
        for _ in range(10):  # replies nobody awaits (raw frames, no request)
            await robot.send_frame({"type": "join", "group": "g"})
        await asyncio.wait_for(robot.ping(), WAIT)  # its pong comes after all ten
        assert robot.replies_dropped == 10  # six over the bound, then four not its own
        assert robot._replies.qsize() == 0
        await robot.close()


async def test_control_events_are_bounded_and_count_what_they_dropped(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(client_control, "MAX_EVENTS", 3)
    async with running() as sim:
        panel = await sim.control()
        await panel.subscribe()
        env = await sim.environment()
        for tick in range(1, 9):
            await env.tick(tick)
        await panel.get_system()  # every tick event was sent before this answer
        assert panel.events.qsize() == 3
        assert panel.events_dropped >= 5
        newest = [await panel.next_event() for _ in range(3)]
        assert [e["tick"] for e in newest if e["kind"] == "tick"][-1] == 8
        assert isinstance(panel, ControlClient)
