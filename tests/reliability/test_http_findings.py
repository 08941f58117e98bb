"""What fuzzing the HTTP endpoint found, each against a fresh server process.

1. A JSON body (or a WebSocket subscribe message) nested past the decoder's depth
   raised ``RecursionError``: ``500 internal_error``.  Now ``400 bad_json``.
2. A peer that left mid-request (a body shorter than its Content-Length, or a
   WebSocket closed before the server's reply) logged ``http_internal_error`` with a
   traceback; a malformed request line or header made aiohttp log its traceback
   too.  Now one log line each, no traceback.
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from commserver.tools.fuzz.http_fuzz import http_health
from commserver.tools.fuzz.http_wire import (
    HttpConn,
    half_close_and_read,
    read_response,
    read_ws_messages,
    upgrade_request,
    ws_frame,
)
from commserver.tools.fuzz.wire import ANSWER_TIMEOUT, Answer, Frame
from commserver.tools.process import ServerProcess, launch


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    process = launch(tmp_path_factory.mktemp("http") / "server.log")
    try:
        yield process
    finally:
        process.stop()


def post(port: int, path: str, body: bytes) -> Frame:
    conn = HttpConn(port)
    try:
        head = (  # a JSON client on loopback: only the body is wrong
            f"POST {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
            f"Content-Length: {len(body)}\r\n\r\n"
        )
        conn.send(head.encode() + body)
        answer = Answer()
        frame = read_response(conn, answer, False, time.monotonic() + ANSWER_TIMEOUT)
        assert frame is not None, answer
        return frame
    finally:
        conn.close()


def test_a_json_body_nested_too_deep_is_bad_json(server: ServerProcess) -> None:
    frame = post(server.ports["http"], "/api/ops/set_delay", b"[" * 100_000 + b"]" * 100_000)
    assert (frame["status"], frame["code"]) == (400, "bad_json")
    assert "nested too deep" in frame["message"]


def test_a_subscribe_message_nested_too_deep_is_bad_json(server: ServerProcess) -> None:
    conn = HttpConn(server.ports["http"])
    try:
        conn.send(upgrade_request() + ws_frame(1, b"[" * 30_000 + b"]" * 30_000))
        answer = Answer()
        deadline = time.monotonic() + ANSWER_TIMEOUT
        assert read_response(conn, answer, False, deadline) is not None
        read_ws_messages(conn, answer, deadline, until_close=False)
        message = json.loads(answer.frames[-1]["payload"])
        assert (message["type"], message["code"]) == ("error", "bad_json")
    finally:
        conn.close()


PEER_FAULTS = {
    "short body, then gone": b"POST /api/ops/set_delay HTTP/1.1\r\nContent-Length: 100\r\n\r\n{}",
    "a bad header": b"GET /api/system HTTP/1.1\r\nX-\xc3\x9c: \xff\r\n\r\n",
    "a bad method": b"GET /api/system HTTP/1.1\r\n\r\nget / HTTP/1.1\r\n\r\n",
    "gone before the error reply": upgrade_request() + ws_frame(2, b"binary first"),
}


@pytest.mark.parametrize("label", PEER_FAULTS)
def test_what_a_peer_does_wrong_logs_no_traceback(server: ServerProcess, label: str) -> None:
    for _ in range(5):  # a race (the peer gone before the reply): several tries
        conn = HttpConn(server.ports["http"])
        conn.send(PEER_FAULTS[label])
        half_close_and_read(conn, Answer())
        conn.close()
    http_health(server.ports["http"])  # still answers; and the log is written up to here
    before = server.log.tracebacks
    assert server.log.scan() == 0, server.log.excerpts[-3:]
    assert server.log.tracebacks == before


def test_the_log_names_what_was_wrong(server: ServerProcess) -> None:
    conn = HttpConn(server.ports["http"])
    conn.send(PEER_FAULTS["a bad header"])
    half_close_and_read(conn, Answer())
    conn.close()
    http_health(server.ports["http"])
    lines = Path(server.log.path).read_text().splitlines()
    kinds = {json.loads(line).get("event") for line in lines if line.startswith("{")}
    assert all(line.startswith("{") for line in lines)  # one JSON event a line: no traceback
    assert "http_bad_request" in kinds
    assert "http_internal_error" not in kinds
