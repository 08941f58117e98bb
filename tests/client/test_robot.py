"""RobotClient against a scripted server."""

from __future__ import annotations

import asyncio
from typing import Any

from commserver.client import RobotClient
from tests.client.fake import scripted_server

WAIT = 5.0  # seconds: a loopback round trip, generous for a loaded machine
WELCOME = {"type": "welcome", "name": "r1", "comm_type": 7, "tick": 2, "resumed": False}


def deliver_then_a_later_marker(frame: dict[str, Any]) -> list[dict[str, Any]]:
    """On ping: tick 3's delivery, then the marker of tick 4 (tick 3's was skipped)."""
    copy = {
        "type": "deliver",
        "kind": "p2p",
        "from": "r2",
        "to": "r1",
        "content": "x",
        "sent_tick": 3,
        "received_tick": 3,
    }
    return [copy, {"type": "tick", "tick": 4}] if frame["type"] == "ping" else []


async def test_until_tick_returns_at_a_later_marker_when_its_own_was_skipped() -> None:
    # Item 9.10: a marker skipped for a full outbox is implied by the next one; until_tick
    # waited for exactly its tick and hung.
    server = scripted_server(deliver_then_a_later_marker, WELCOME)
    async with server as port, RobotClient("r1", port=port, step_markers=True) as robot:
        await robot.send_frame({"type": "ping"})  # the pong never comes: no reply wait
        got = await asyncio.wait_for(robot.until_tick(3), WAIT)
    assert [d.content for d in got] == ["x"]
