"""Content crosses the server as the sender's bytes; the deliver frame fits the client limit."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator, Awaitable, Callable

import msgspec
import pytest

from commserver.exceptions import ServerReplyError
from commserver.protocol import robot as frames
from commserver.protocol.codec import pack
from commserver.protocol.framing import FrameDecoder, encode_frame
from tests.server.harness import WAIT, Sim, running


class RawRobot:
    """A robot speaking raw bytes, to see exactly what the server writes."""

    def __init__(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self.reader, self.writer = reader, writer
        self.decoder = FrameDecoder(2 << 20)
        self.frames: list[bytes] = []

    @classmethod
    async def connect(cls, port: int, name: str) -> RawRobot:
        robot = cls(*await asyncio.open_connection("127.0.0.1", port))
        robot.writer.write(encode_frame(pack({"type": "hello", "name": name, "comm_type": 7})))
        assert msgspec.msgpack.decode(await robot.next())["type"] == "welcome"
        return robot

    async def next(self) -> bytes:
        while not self.frames:
            chunk = await asyncio.wait_for(self.reader.read(1 << 20), WAIT)
            assert chunk, "the server closed the connection"
            self.decoder.receive_data(chunk)
            self.frames += self.decoder.frames_received()
        return self.frames.pop(0)

    def send(self, payload: bytes) -> None:
        self.writer.write(encode_frame(payload))

    async def close(self) -> None:
        self.writer.close()
        with contextlib.suppress(ConnectionError):
            await self.writer.wait_closed()


Connect = Callable[[int, str], Awaitable[RawRobot]]


@pytest.fixture
async def raw() -> AsyncIterator[Connect]:
    """Connect raw robots; every one is closed when the test ends."""
    opened: list[RawRobot] = []

    async def connect(port: int, name: str) -> RawRobot:
        opened.append(await RawRobot.connect(port, name))
        return opened[-1]

    yield connect
    for robot in opened:
        await robot.close()


def send_to(name: bytes, content: bytes) -> bytes:
    """A send frame to ``name`` whose content is exactly these msgpack bytes."""
    to = bytes([0xA0 | len(name)]) + name  # a fixstr
    return b"\x83\xa4type\xa4send\xa2to" + to + b"\xa7content" + content


@pytest.mark.parametrize(
    "content",
    [
        b"\x81\x01\xa1x",  # {1: "x"}: once a fatal not_msgpack that closed the robot
        b"\x81\xa1k\x81\x92\x01\x02\xc0",  # {"k": {[1, 2]: nil}}: an array key, nested
        b"\xca\x3f\xc0\x00\x00",  # float32 stays float32
        b"\xd9\x01a",  # str8 stays str8
    ],
)
async def test_content_reaches_the_receiver_byte_for_byte(
    sim: Sim, raw: Connect, content: bytes
) -> None:
    port = sim.server.ports["robot"]
    a, b = await raw(port, "a"), await raw(port, "b")
    a.send(send_to(b"b", content))
    a.send(pack({"type": "ping", "id": 1}))
    assert msgspec.msgpack.decode(await a.next()) == {"type": "pong", "id": 1}  # still here
    deliver = await b.next()
    assert deliver.endswith(b"\xa7content" + content)
    assert msgspec.msgpack.decode(deliver)["from"] == "a"


async def test_robot_client_sends_and_receives_integer_keys(sim: Sim) -> None:
    a = await sim.robot("a")
    await sim.robot("b")
    await a.send("b", {1: "x", 2: {3: [4]}})
    got = await sim.step()
    assert [d.content for d in got["b"]] == [{1: "x", 2: {3: [4]}}]


async def test_content_too_large_for_a_deliver_frame_is_refused_not_fatal(raw: Connect) -> None:
    # The server accepts 2 MiB frames here, but a deliver must fit the 1 MiB that
    # clients are held to: the largest content that fits passes, one byte more does not.
    async with running(max_frame_bytes=2 << 20) as sim:
        port = sim.server.ports["robot"]
        a, b = await raw(port, "a"), await raw(port, "b")
        cap = frames.max_content_bytes(sim.server.config.max_name_length)
        for size in (cap + 1, cap):
            a.send(send_to(b"b", b"\xc6" + (size - 5).to_bytes(4, "big") + b"x" * (size - 5)))
        error = msgspec.msgpack.decode(await a.next())
        assert (error["code"], error["message"]) == (
            "invalid_message",
            f"'content' is {cap + 1} bytes; at most {cap} fit in a deliver frame",
        )
        deliver = await b.next()
        assert len(deliver) <= frames.MAX_SERVER_FRAME_BYTES
        assert len(msgspec.msgpack.decode(deliver)["content"]) == cap - 5


@pytest.mark.parametrize(
    ("first", "code", "message"),
    [
        ({"no": "type"}, "hello_required", "the first frame must be hello"),
        ({"type": "send", "to": 5}, "hello_required", "the first frame must be hello"),
        (
            {"type": "hello", "name": "a", "comm_type": "7"},
            "bad_hello",
            "'comm_type' in the 'hello' frame must be an integer, not a string",
        ),
    ],
)
async def test_first_frame_errors_say_what_was_wrong(
    sim: Sim, first: dict[str, object], code: str, message: str
) -> None:
    reader, writer = await asyncio.open_connection("127.0.0.1", sim.server.ports["robot"])
    writer.write(encode_frame(pack(first)))
    decoder = FrameDecoder()
    while not (out := decoder.frames_received()):
        chunk = await asyncio.wait_for(reader.read(65536), WAIT)
        assert chunk
        decoder.receive_data(chunk)
    writer.close()
    await writer.wait_closed()
    assert msgspec.msgpack.decode(out[0]) == {"type": "error", "code": code, "message": message}


async def test_bad_frame_after_hello_names_the_field_and_keeps_the_session(sim: Sim) -> None:
    a = await sim.robot("a")
    await a.send_frame({"type": "join", "group": 5})
    with pytest.raises(ServerReplyError) as info:
        await asyncio.wait_for(a.receive(), WAIT)
    assert (info.value.code, info.value.server_message) == (
        "invalid_message",
        "'group' in the 'join' frame must be a string, not an integer",
    )
    await asyncio.wait_for(a.ping(), WAIT)


async def test_content_with_a_string_that_is_not_utf8_is_refused_at_the_door(
    sim: Sim, raw: Connect
) -> None:
    # Found by scripts/fuzz after content became pass-through bytes: "\xff\xfe" as a str
    # reached the receivers, whose decoders (RobotClient's too) then dropped the link.
    port = sim.server.ports["robot"]
    a, b = await raw(port, "a"), await raw(port, "b")
    a.send(send_to(b"b", b"\x91\xa2\xff\xfe"))  # [str "\xff\xfe"]
    error = msgspec.msgpack.decode(await a.next())
    assert (error["type"], error["code"], error["message"]) == (
        "error",
        "not_msgpack",
        "the frame is not valid msgpack: 'content': a string is not valid UTF-8",
    )
    b.send(pack({"type": "ping", "id": 2}))
    assert msgspec.msgpack.decode(await b.next()) == {"type": "pong", "id": 2}  # nothing came
