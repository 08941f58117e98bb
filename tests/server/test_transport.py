"""The transport's own concerns over a live socket: a request that never completes.

The protocol rules are unit tests of ``Connection`` (tests/protocol/); what is left
for a socket is time and I/O: here, that an op whose answer never comes is answered
by ``request_timeout`` and the connection goes on (before the transport bounded its
requests, such a panel waited forever).
"""

from __future__ import annotations

import asyncio
from typing import Any

import pytest

from commserver.exceptions import ServerReplyError
from commserver.server import connection
from tests.server.harness import WAIT, running


async def test_a_request_that_never_completes_is_answered_and_the_panel_goes_on(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(connection, "REQUEST_TIMEOUT", 0.2)
    async with running() as sim:
        run_op = sim.server.run_op
        never: asyncio.Future[object] = asyncio.get_running_loop().create_future()

        def wedged(world: Any, op: str, args: dict[str, Any], via: str) -> object:
            return never if op == "list_worlds" else run_op(world, op, args, via)

        monkeypatch.setattr(sim.server, "run_op", wedged)
        panel = await sim.control()
        with pytest.raises(ServerReplyError) as info:
            await asyncio.wait_for(panel.request("list_worlds"), WAIT)
        assert info.value.code == "request_timeout"
        assert "0.2 seconds" in info.value.server_message
        stats = await asyncio.wait_for(panel.request("stats"), WAIT)  # the panel goes on
        assert stats["world"] == "default"
        assert sim.server.counters["errors.request_timeout"] == 1
