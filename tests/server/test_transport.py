"""The transport's own concerns over a live socket: time and I/O.

The protocol rules are unit tests of ``Connection`` (tests/protocol/); what is left
for a socket is time and I/O: an op whose answer never comes is answered by
``request_timeout`` and the connection goes on (before the transport bounded its
requests, such a panel waited forever), and a kick ends a read that waits for bytes.
"""

from __future__ import annotations

import asyncio
from typing import Any

import pytest

from commserver.exceptions import ServerReplyError
from commserver.protocol.codec import pack, unpack
from commserver.protocol.framing import FrameDecoder, encode_frame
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


async def test_a_kick_wakes_an_idle_read_and_the_server_closes() -> None:
    # The robot sends nothing after hello: the server's read waits with no deadline.
    # The kick moves that read's deadline to now, so the server closes at once (a
    # transport that kept reading would hold the socket open until the peer spoke).
    async with running() as sim:
        reader, writer = await asyncio.open_connection("127.0.0.1", sim.server.ports["robot"])
        try:
            writer.write(encode_frame(pack({"type": "hello", "name": "idle", "comm_type": 7})))
            decoder = FrameDecoder()
            panel = await sim.control()
            frames = []
            removed = False
            while True:
                data = await asyncio.wait_for(reader.read(65536), WAIT)
                if not data:
                    break  # the server closed its side: the read was woken
                decoder.receive_data(data)
                frames += [unpack(p) for p in decoder.frames_received()]
                if not removed and frames and frames[0]["type"] == "welcome":
                    removed = True
                    await asyncio.wait_for(panel.request("remove_robot", name="idle"), WAIT)
            assert [f["type"] for f in frames] == ["welcome", "error"]
            assert frames[1]["code"] == "removed"
        finally:
            writer.close()
