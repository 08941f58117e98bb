"""frame_timeout is a deadline from a frame's first byte, not an idle timeout."""

from __future__ import annotations

import asyncio

from commserver.protocol.codec import pack
from commserver.protocol.framing import encode_frame
from tests.server.harness import WAIT, running

TIMEOUT = 0.3  # seconds: the server's frame timeout in this test
GAP = 0.05  # seconds between trickled bytes: well inside TIMEOUT, so an idle timer never fires


async def test_a_frame_trickled_byte_by_byte_is_cut_at_its_deadline() -> None:
    # Item 9.3: one byte every 0.2 s used to keep a half-sent frame open for as long as
    # the bytes kept coming (3.1 s with a 0.3 s timeout).
    hello = encode_frame(pack({"type": "hello", "name": "slow", "comm_type": 1}))
    slow_frame = encode_frame(pack({"type": "send", "to": "broadcast", "content": "x" * 200}))
    async with running(frame_timeout=TIMEOUT) as sim:
        reader, writer = await asyncio.open_connection("127.0.0.1", sim.server.ports["robot"])
        writer.write(hello)
        closed = asyncio.ensure_future(reader.read())  # everything until the server closes
        sent = 0
        for byte in slow_frame:  # 200+ bytes: 10 s or more at GAP apart
            if closed.done():
                break
            writer.write(bytes([byte]))
            sent += 1
            await asyncio.sleep(GAP)  # the trickle itself, not a wait for a result
        data = await asyncio.wait_for(closed, WAIT)
        writer.close()
    assert b"frame_timeout" in data
    assert sent < len(slow_frame)  # cut mid-frame, not after the last byte arrived
