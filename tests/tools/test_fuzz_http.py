"""The HTTP endpoint's fuzz inputs and its response reader, sans server."""

from __future__ import annotations

import random
import socket
import threading
import time
from collections.abc import Iterator

import pytest

from commserver.tools.fuzz.generate import Pools
from commserver.tools.fuzz.http_fuzz import ROUTES, HttpGenerator
from commserver.tools.fuzz.http_wire import (
    HttpConn,
    read_response,
    response_frame,
    ws_frame,
    ws_message,
)
from commserver.tools.fuzz.run import problems_of
from commserver.tools.fuzz.wire import Answer


def inputs(count: int, seed: int = 1) -> list[tuple[str, str, bytes]]:
    generator = HttpGenerator("http", random.Random(seed), Pools())
    return [(i.kind, i.label, i.data) for i in (generator.next() for _ in range(count))]


def test_inputs_cover_every_route_every_kind_and_the_websocket() -> None:
    made = inputs(3000)
    assert {kind for kind, _, _ in made} == {"frame", "first", "raw"}
    sent_paths = {label.split()[1] for kind, label, _ in made if kind != "raw"}
    for _method, path in ROUTES:
        assert any(p.startswith(path.replace("{op}", "")) for p in sent_paths), path
    labels = " ".join(label for _, label, _ in made)
    for mutation in ("huge header", "unmasked", "2^63 length", "ws handshake", "bad chunk"):
        assert mutation in labels


def test_kept_alive_requests_are_whole_so_the_connection_stays_usable() -> None:
    for kind, _label, data in inputs(500):
        if kind == "frame" and b"Content-Length: " in data:
            head, _, body = data.partition(b"\r\n\r\n")
            length = int(head.split(b"Content-Length: ")[1].split(b"\r\n")[0])
            assert len(body) == length


def test_the_same_seed_makes_the_same_inputs() -> None:
    strip = [(k, lbl) for k, lbl, _ in inputs(300, seed=5)]  # ws masks are random bytes
    assert strip == [(k, lbl) for k, lbl, _ in inputs(300, seed=5)]


def test_a_client_websocket_frame_has_its_bits_where_rfc_6455_puts_them() -> None:
    frame = ws_frame(1, b"hi", mask=False)
    assert frame == b"\x81\x02hi"
    masked = ws_frame(9, b"x" * 200, fin=False, rsv=4)
    assert (masked[0], masked[1], int.from_bytes(masked[2:4], "big")) == (0x49, 0xFE, 200)
    key, payload = masked[4:8], masked[8:]
    assert bytes(b ^ key[i % 4] for i, b in enumerate(payload)) == b"x" * 200


def test_what_counts_as_an_http_finding() -> None:
    ok = response_frame(200, {}, b'{"result": 1}')
    refused = response_frame(400, {}, b'{"error": {"code": "bad_json", "message": "m"}}')
    failed = response_frame(500, {}, b"500 Internal Server Error")
    closed_ws = ws_message(8, b"\x03\xf0slow")
    assert (ok["type"], refused["code"], failed["code"]) == ("http", "bad_json", "internal_error")
    assert (closed_ws["type"], closed_ws["close_code"]) == ("error", 1008)
    from commserver.tools.fuzz.generate import FuzzInput

    request = FuzzInput("http", "frame", b"GET / HTTP/1.1\r\n\r\n", "GET /")
    assert problems_of(request, Answer(frames=[ok, refused])) == []
    assert problems_of(request, Answer(frames=[failed])) == ["internal_error"]
    assert problems_of(request, Answer(closed=True)) == ["silent_close"]


@pytest.fixture
def peer() -> Iterator[tuple[socket.socket, int]]:
    listener = socket.create_server(("127.0.0.1", 0))
    yield listener, listener.getsockname()[1]
    listener.close()


RESPONSES = {
    "length": (b"HTTP/1.1 200 OK\r\nContent-Length: 2\r\n\r\nok", b"ok"),
    "chunked": (
        b"HTTP/1.1 200 OK\r\nTransfer-Encoding: chunked\r\n\r\n2\r\nok\r\n1\r\n!\r\n0\r\n\r\n",
        b"ok!",
    ),
    "100 continue first": (
        b"HTTP/1.1 100 Continue\r\n\r\nHTTP/1.1 200 OK\r\nContent-Length: 1\r\n\r\nx",
        b"x",
    ),
}


@pytest.mark.parametrize("case", RESPONSES)
def test_responses_are_read_whole_byte_by_byte(peer: tuple[socket.socket, int], case: str) -> None:
    listener, port = peer
    wire, body = RESPONSES[case]

    def serve() -> None:
        sock, _ = listener.accept()
        for i in range(len(wire)):  # one byte a write: the reader must reassemble
            sock.sendall(wire[i : i + 1])
        sock.recv(1)  # until the reader closes
        sock.close()

    thread = threading.Thread(target=serve)
    thread.start()
    conn = HttpConn(port)
    answer = Answer()
    frame = read_response(conn, answer, False, time.monotonic() + 10)
    conn.close()
    thread.join()
    assert frame is not None
    assert (frame["status"], frame["body"]) == (200, body)
    assert answer.frames == [frame]
