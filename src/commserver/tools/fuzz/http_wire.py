"""Blocking HTTP/1.1 and WebSocket exchanges with the HTTP endpoint, and what came back.

Each HTTP response (and each WebSocket message after a ``101``) becomes one frame of
an ``Answer``, shaped so that the fuzzer's findings apply unchanged: a ``500`` or a
body or message naming ``internal_error`` carries ``code: internal_error``, an
error status is ``type: error``, bytes that are not HTTP count as undecodable.
"""

from __future__ import annotations

import base64
import contextlib
import json
import os
import select
import socket
import struct
import time
from typing import Any

from commserver.tools.fuzz.wire import ANSWER_TIMEOUT, Answer, Conn, Frame

MAX_RESPONSE = 16 << 20  # bytes of one response: more than the endpoint ever sends
WS_KEY = base64.b64encode(b"commserver-fuzz!").decode()


class HttpConn(Conn):
    """One blocking connection that reads HTTP responses (and WebSocket frames)."""

    def __init__(self, port: int, timeout: float = ANSWER_TIMEOUT) -> None:
        super().__init__(port, timeout)
        self.port = port
        self.buffer = bytearray()
        self.eof = False

    def peer_closed(self) -> bool:
        """Whether the server closed the connection since its last response."""
        if self.eof:
            return True
        readable, _, _ = select.select([self.sock], [], [], 0)
        if not readable:
            return False
        try:
            return self.sock.recv(1, socket.MSG_PEEK) == b""
        except OSError:
            return True

    def reopen(self) -> None:
        """The same conn on a fresh socket (a replay sends what this one sends)."""
        self.sock.close()
        self.sock = socket.create_connection(("127.0.0.1", self.port), timeout=ANSWER_TIMEOUT)
        self.buffer, self.eof, self.open, self.sent = bytearray(), False, True, bytearray()

    def fill(self, deadline: float) -> bool:
        """Read more bytes; False at EOF or past the deadline."""
        left = deadline - time.monotonic()
        if self.eof or left <= 0:
            return False
        self.sock.settimeout(left)
        try:
            data = self.sock.recv(1 << 16)
        except TimeoutError:
            return False
        except ConnectionResetError:
            data = b""
        if not data:
            self.eof = True
            return False
        self.buffer += data
        return True

    def take(self, n: int, deadline: float) -> bytes | None:
        """Exactly ``n`` bytes, or None if the connection ended or time ran out first."""
        while len(self.buffer) < n:
            if not self.fill(deadline):
                return None
        data = bytes(self.buffer[:n])
        del self.buffer[:n]
        return data

    def take_line(self, deadline: float, marker: bytes = b"\r\n") -> bytes | None:
        """Bytes up to ``marker`` (dropped), or None."""
        while (end := self.buffer.find(marker)) < 0:
            if len(self.buffer) > MAX_RESPONSE or not self.fill(deadline):
                return None
        return self.take(end + len(marker), deadline)


def read_response(conn: HttpConn, answer: Answer, head: bool, deadline: float) -> Frame | None:
    """One HTTP response into ``answer`` (None: none came whole, the reason noted)."""
    status: int | None = 100
    headers: dict[str, str] = {}
    while status == 100:  # "100 Continue" (an Expect header) comes before the response
        block = conn.take_line(deadline, b"\r\n\r\n")
        if block is None:
            _ended(conn, answer, deadline)
            return None
        status, headers = _head(block)
    if status is None:
        answer.undecodable += 1
        return None
    body = b"" if head or status in (101, 204, 304) else _body(conn, headers, deadline)
    if body is None:
        _ended(conn, answer, deadline)
        return None
    frame = response_frame(status, headers, body)
    answer.frames.append(frame)
    return frame


def _ended(conn: HttpConn, answer: Answer, deadline: float) -> None:
    if conn.eof:
        answer.closed, conn.open = True, False
    elif time.monotonic() >= deadline:
        answer.timed_out = True
    else:  # more than MAX_RESPONSE bytes without an end of headers
        answer.undecodable += 1


def _head(block: bytes) -> tuple[int | None, dict[str, str]]:
    lines = block.decode("latin-1").split("\r\n")
    parts = lines[0].split(" ", 2)
    if len(parts) < 2 or not parts[0].startswith("HTTP/1.") or not parts[1].isdigit():
        return None, {}
    headers = {}
    for line in lines[1:]:
        name, _, value = line.partition(":")
        if name:
            headers[name.strip().lower()] = value.strip()
    return int(parts[1]), headers


def _body(conn: HttpConn, headers: dict[str, str], deadline: float) -> bytes | None:
    if "chunked" in headers.get("transfer-encoding", ""):
        return _chunked(conn, deadline)
    length = headers.get("content-length")
    if length is not None:
        return conn.take(int(length), deadline) if length.isdigit() else None
    while conn.fill(deadline):  # no length: the body runs to the close
        pass
    body, conn.buffer = bytes(conn.buffer), bytearray()
    return body if conn.eof else None


def _chunked(conn: HttpConn, deadline: float) -> bytes | None:
    body = bytearray()
    while True:
        line = conn.take_line(deadline)
        if line is None:
            return None
        size = int(line.split(b";")[0].strip() or b"0", 16)
        if size == 0:
            conn.take_line(deadline)  # the empty trailer
            return bytes(body)
        chunk = conn.take(size + 2, deadline)
        if chunk is None:
            return None
        body += chunk[:-2]


def response_frame(status: int, headers: dict[str, str], body: bytes) -> Frame:
    """A response as the fuzzer's findings read frames."""
    frame: Frame = {"type": "error" if status >= 400 else "http", "status": status}
    frame["connection"] = headers.get("connection", "").lower()
    try:
        parsed: Any = json.loads(body) if body else None
    except (UnicodeDecodeError, json.JSONDecodeError):
        parsed = None  # the panel's files, metrics text, aiohttp's plain 400 page
    error = parsed.get("error") if isinstance(parsed, dict) else None
    if isinstance(error, dict):
        frame["code"] = error.get("code")
        frame["message"] = str(error.get("message"))[:300]
    if status == 500 or b"internal_error" in body:
        frame["code"] = "internal_error"
    frame["body"] = body[:300]
    return frame


# --- WebSocket frames ----------------------------------------------------------------
def ws_frame(
    opcode: int, payload: bytes, *, fin: bool = True, mask: bool = True, rsv: int = 0
) -> bytes:
    """One client WebSocket frame (RFC 6455 § 5.2), bits as given: may be invalid."""
    first = (0x80 if fin else 0) | (rsv & 7) << 4 | opcode & 0x0F
    n = len(payload)
    if n < 126:
        length = struct.pack("!B", n | (0x80 if mask else 0))
    elif n < 1 << 16:
        length = struct.pack("!BH", 126 | (0x80 if mask else 0), n)
    else:
        length = struct.pack("!BQ", 127 | (0x80 if mask else 0), n)
    if not mask:
        return bytes([first]) + length + payload
    key = os.urandom(4)
    masked = bytes(b ^ key[i % 4] for i, b in enumerate(payload))
    return bytes([first]) + length + key + masked


def upgrade_request(path: str = "/api/events", extra: str = "") -> bytes:
    """A valid WebSocket handshake for ``path`` (``extra``: more header lines)."""
    return (
        f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\n"
        f"Connection: Upgrade\r\nSec-WebSocket-Key: {WS_KEY}\r\n"
        f"Sec-WebSocket-Version: 13\r\n{extra}\r\n"
    ).encode()


def read_ws_messages(conn: HttpConn, answer: Answer, deadline: float, until_close: bool) -> None:
    """Server WebSocket frames into ``answer`` until a close frame or EOF (or the first
    message, unless ``until_close``)."""
    while True:
        head = conn.take(2, deadline)
        if head is None:
            _ended(conn, answer, deadline)
            return
        opcode, n = head[0] & 0x0F, head[1] & 0x7F
        if n >= 126:
            extended = conn.take(2 if n == 126 else 8, deadline)
            if extended is None:
                _ended(conn, answer, deadline)
                return
            n = int.from_bytes(extended, "big")
        payload = conn.take(n, deadline) if n <= MAX_RESPONSE else None
        if payload is None:
            answer.undecodable += int(n > MAX_RESPONSE)
            _ended(conn, answer, deadline)
            return
        answer.frames.append(ws_message(opcode, payload))
        if opcode == 8 or not until_close:
            return


def ws_message(opcode: int, payload: bytes) -> Frame:
    """A server WebSocket message as a frame (``code`` from a JSON error, the close code)."""
    frame: Frame = {"type": "ws", "opcode": opcode, "payload": payload[:300]}
    if opcode == 8:
        frame["type"] = "error"  # a close frame: the reason it closed
        frame["close_code"] = int.from_bytes(payload[:2], "big") if len(payload) >= 2 else None
    with contextlib.suppress(UnicodeDecodeError, json.JSONDecodeError):
        message = json.loads(payload) if opcode == 1 else None
        if isinstance(message, dict) and message.get("type") == "error":
            frame["code"] = message.get("code")
    if b"internal_error" in payload:
        frame["code"] = "internal_error"
    return frame


def half_close_and_read(conn: HttpConn, answer: Answer, timeout: float = ANSWER_TIMEOUT) -> None:
    """Shut our side, then read every response (and WebSocket message) until EOF."""
    with contextlib.suppress(OSError):  # already reset by the server: read the rest
        conn.sock.shutdown(socket.SHUT_WR)
    deadline = time.monotonic() + timeout
    while not conn.eof or conn.buffer:
        frame = read_response(conn, answer, head=False, deadline=deadline)
        if frame is None:
            return
        if frame["status"] == 101:
            read_ws_messages(conn, answer, deadline, until_close=True)
            while conn.fill(deadline):  # after the close frame: the TCP close
                pass
            answer.closed = answer.closed or conn.eof
            answer.timed_out = answer.timed_out or not conn.eof
            return
