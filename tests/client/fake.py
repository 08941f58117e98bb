"""A scripted server on an ephemeral port: it answers hello, then writes what a test tells it."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from typing import Any

from commserver.protocol.codec import pack, unpack
from commserver.protocol.framing import FrameDecoder, encode_frame

Script = Callable[[dict[str, Any]], list[dict[str, Any]]]


def frames(*maps: dict[str, Any]) -> bytes:
    """Several frames as the bytes of one write."""
    return b"".join(encode_frame(pack(m)) for m in maps)


CONTROL_WELCOME = {"type": "welcome", "tick": 0}


@asynccontextmanager
async def scripted_server(
    script: Script, welcome: dict[str, Any] = CONTROL_WELCOME
) -> AsyncIterator[int]:
    """A server answering hello with ``welcome`` and each later frame with
    ``script(frame)``, all of one answer written in a single write; yields its port."""

    async def handle(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        decoder = FrameDecoder()
        while data := await reader.read(65536):
            decoder.receive_data(data)
            for payload in decoder.frames_received():
                frame = unpack(payload)
                answer = [welcome] if frame["type"] == "hello" else script(frame)
                writer.write(frames(*answer))
        writer.close()

    server = await asyncio.start_server(handle, "127.0.0.1", 0)
    async with server:
        yield server.sockets[0].getsockname()[1]
