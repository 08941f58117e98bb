"""A bare relay: the benchmark's baseline, with commserver's framing and nothing else.

Robots say hello with a name; each ``send`` frame is decoded only to find ``to`` and
is forwarded, bytes unchanged, to that robot (or to every other robot for
``broadcast``).  No model, no accounting, no validation: the cost of plain message
passing over the same sockets.  ``ping`` is answered with ``pong`` as a barrier.
"""

from __future__ import annotations

import asyncio
import sys

import msgpack

from commserver.protocol.codec import pack
from commserver.protocol.framing import FrameDecoder, encode_frame

WELCOME = encode_frame(pack({"type": "welcome"}))
PONG = encode_frame(pack({"type": "pong", "id": None}))


class Relay:
    """Forward frames by receiver name."""

    def __init__(self) -> None:
        self.peers: dict[str, asyncio.StreamWriter] = {}

    async def handle(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        """One connection: hello, then forward every frame."""
        decoder = FrameDecoder()
        name: str | None = None
        try:
            while data := await reader.read(65536):
                decoder.receive_data(data)
                for payload in decoder.frames_received():
                    name = self._frame(name, payload, writer)
                await writer.drain()
        except (ConnectionError, OSError):
            pass
        finally:
            if name is not None:
                self.peers.pop(name, None)
            writer.close()

    def _frame(self, name: str | None, payload: bytes, writer: asyncio.StreamWriter) -> str | None:
        frame = msgpack.unpackb(payload)
        kind = frame.get("type")
        if kind == "hello":
            self.peers[frame["name"]] = writer
            writer.write(WELCOME)
            return str(frame["name"])
        if kind == "ping":
            writer.write(PONG)
        elif kind == "send":
            data = encode_frame(payload)
            to = frame.get("to")
            if to == "broadcast":
                for other, peer in self.peers.items():
                    if other != name:
                        peer.write(data)
            elif to in self.peers:
                self.peers[to].write(data)
        return name


async def serve(port: int) -> None:
    """Run the relay on 127.0.0.1:port until killed."""
    relay = Relay()
    server = await asyncio.start_server(relay.handle, "127.0.0.1", port)
    print("ready", flush=True)
    async with server:
        await server.serve_forever()


if __name__ == "__main__":
    port, loop = int(sys.argv[1]), sys.argv[2] if len(sys.argv) > 2 else "asyncio"
    if loop == "uvloop":
        import uvloop  # type: ignore[import-not-found,unused-ignore]

        uvloop.run(serve(port))
    else:
        asyncio.run(serve(port))
