"""The one loop both bridges run: every robot's two directions until stopped or a
connection ends, then each robot's ``bye``."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable, Sequence
from typing import Protocol

from commserver.client import RobotClient
from commserver.exceptions import ServerReplyError


class Side(Protocol):
    """One robot's bridge: its connection and the two directions it pumps."""

    client: RobotClient

    async def outbound(self) -> None: ...

    async def inbound(self) -> None: ...


async def run(sides: Sequence[Side], stop: asyncio.Event, closing: Callable[[], None]) -> str:
    """Pump until ``stop`` is set or a connection ends; what ended it.  ``closing`` runs
    once every direction has stopped, before the robots say bye (the UDP bridge closes
    its sockets there)."""
    tasks = [asyncio.create_task(s.outbound()) for s in sides]
    tasks += [asyncio.create_task(s.inbound()) for s in sides]
    stopped = asyncio.create_task(stop.wait())
    done, _ = await asyncio.wait([*tasks, stopped], return_when=asyncio.FIRST_COMPLETED)
    for task in [*tasks, stopped]:
        task.cancel()
    await asyncio.gather(*tasks, stopped, return_exceptions=True)
    closing()
    for side in sides:
        with contextlib.suppress(ServerReplyError, OSError):
            await side.client.bye()
    return "stopped" if stopped in done else "the server closed a robot's connection"
