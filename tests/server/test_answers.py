"""What the server answers to malformed frames: the spec's code, a response for every
request, and one sentence naming the field (items 9.7 and 9.8)."""

from __future__ import annotations

import asyncio
from typing import Any

import pytest

from commserver.protocol.codec import pack, unpack
from commserver.protocol.framing import FrameDecoder, encode_frame
from tests.server.harness import WAIT, Sim

HELLO = {"type": "hello"}


async def exchange(port: int, *sent: dict[str, Any], answers: int) -> list[dict[str, Any]]:
    """Send frames in one write; read ``answers`` frames back (or until the server closes)."""
    reader, writer = await asyncio.open_connection("127.0.0.1", port)
    writer.write(b"".join(encode_frame(pack(frame)) for frame in sent))
    decoder, out = FrameDecoder(), list[dict[str, Any]]()
    while len(out) < answers and (chunk := await asyncio.wait_for(reader.read(65536), WAIT)):
        decoder.receive_data(chunk)
        out += [unpack(p) for p in decoder.frames_received()]
    writer.close()
    return out


@pytest.mark.parametrize("endpoint", ["robot", "environment", "control"])
async def test_a_first_frame_without_a_type_is_hello_required(sim: Sim, endpoint: str) -> None:
    # It used to get invalid_message (documented as non-fatal) and then the close.
    (answer,) = await exchange(sim.server.ports[endpoint], {"name": "r1"}, answers=2)
    assert answer["code"] == "hello_required"


REQUESTS = [
    ({"op": "get_system"}, None, "a request needs an 'id'"),
    ({"id": 1.5, "op": "get_system"}, None, "'id' must be an integer or a string"),
    ({"id": "x" * 300, "op": "get_system"}, None, "not a string of 300 characters"),
    ({"id": True, "op": "get_system"}, None, "not a boolean"),
    ({"id": 7, "op": "get_system", "args": []}, 7, "'args' must be a map"),
    ({"id": "q", "args": {}}, "q", "a request needs an 'op'"),
    ({"id": 8, "op": 3}, 8, "'op' must be the name of an operation"),
]


@pytest.mark.parametrize(("request_", "echoed", "message"), REQUESTS)
async def test_every_request_is_answered_by_a_response(
    sim: Sim, request_: dict[str, Any], echoed: int | str | None, message: str
) -> None:
    # It used to be a top-level error frame: a client waiting on the id hung.
    request = {"type": "request", **request_}
    port = sim.server.ports["control"]
    _welcome, answer = await exchange(port, HELLO, request, answers=2)
    assert (answer["type"], answer["id"], answer["ok"], answer["error"]["code"]) == (
        "response",
        echoed,
        False,
        "invalid_message",
    )
    assert message in answer["error"]["message"]


async def test_the_session_goes_on_after_a_bad_request(sim: Sim) -> None:
    port = sim.server.ports["control"]
    bad = {"type": "request", "op": "get_system"}
    good = {"type": "request", "id": 2, "op": "get_system"}
    _welcome, _bad, answer = await exchange(port, HELLO, bad, good, answers=3)
    assert (answer["id"], answer["ok"]) == (2, True)


@pytest.mark.parametrize(
    ("endpoint", "frame", "message"),
    [
        (
            "robot",
            {"type": "hello", "name": "r1", "comm_type": 1.0},
            "'comm_type' in the 'hello' frame must be an integer, not a float",
        ),
        ("robot", {"type": "hello", "comm_type": 1}, "the 'hello' frame needs the field 'name'"),
        (
            "environment",
            {"type": "hello", "token": 5},
            "'token' in the 'hello' frame must be a string, not an integer",
        ),
    ],
)
async def test_a_bad_hello_names_its_field_in_plain_words(
    sim: Sim, endpoint: str, frame: dict[str, Any], message: str
) -> None:
    (answer,) = await exchange(sim.server.ports[endpoint], frame, answers=2)
    assert (answer["code"], answer["message"]) == ("bad_hello", message)


@pytest.mark.parametrize(
    ("frame", "message"),
    [
        (
            {"type": "tick", "tick": "3"},
            "'tick' in the 'tick' frame must be an integer, not a string",
        ),
        (
            {"type": "tick", "tick": 3, "positions": {"a": [1.0]}},
            "'positions.a' in the 'tick' frame must be an array of at least 2 items, not 1 items",
        ),
        (
            {"type": "update", "distances": [["a", "b", "far"]]},
            "'distances[0][2]' in the 'update' frame must be a number, not a string",
        ),
    ],
)
async def test_a_bad_environment_frame_names_its_field(
    sim: Sim, frame: dict[str, Any], message: str
) -> None:
    _welcome, answer = await exchange(sim.server.ports["environment"], HELLO, frame, answers=2)
    assert (answer["code"], answer["message"]) == ("invalid_message", message)
