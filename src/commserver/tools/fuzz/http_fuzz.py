"""The HTTP endpoint's fuzz inputs, its session, and its health check (protocol/http.md).

Inputs: requests on a kept-alive connection (every route and method, wrong methods,
odd paths, mutated headers, huge header lines and many headers, JSON bodies of op
arguments with the same bad values as the control endpoint, bodies that are not JSON
or too large, chunked bodies); requests on a fresh connection that asks to close;
and raw bytes on a fresh connection, half-closed: request lines that are not HTTP,
truncated requests, lying lengths, and WebSocket handshakes (bad and good) to
``/api/events`` followed by bad frames (unmasked, reserved bits, unknown opcodes,
fragmented control frames, 2⁶³ lengths, invalid UTF-8, bad subscribe messages).
"""

from __future__ import annotations

import json
import random
import time
from collections.abc import Callable

from commserver.protocol.ops import OPS
from commserver.tools.fuzz.generate import ARGS, FuzzInput, Pools, _any_value, nasty
from commserver.tools.fuzz.http_wire import (
    HttpConn,
    half_close_and_read,
    read_response,
    read_ws_messages,
    upgrade_request,
    ws_frame,
)
from commserver.tools.fuzz.msgpack_raw import Raw
from commserver.tools.fuzz.wire import ANSWER_TIMEOUT, Answer, Conn

ROUTES = (
    ("GET", "/"),
    ("GET", "/panel/panel.js"),
    ("GET", "/panel/panel.css"),
    ("GET", "/panel/index.html"),
    ("GET", "/api/ops"),
    ("POST", "/api/ops/{op}"),
    ("GET", "/api/robots"),
    ("GET", "/api/system"),
    ("GET", "/api/stats"),
    ("GET", "/api/events"),
    ("GET", "/metrics"),
)
METHODS = ("GET", "POST", "PUT", "DELETE", "HEAD", "OPTIONS", "PATCH", "TRACE", "FOO", "get")
ODD_PATHS = (
    "/nope",
    "/panel/../../etc/passwd",
    "/panel/%2e%2e/x",
    "/panel/",
    "//api//ops",
    "/api/ops/",
    "/api/ops/%ff%fe",
    "/api/ops/" + "x" * 5000,
    "/api/stats?x=1&x=2&" + "y" * 300,
    "/%00",
    "/api/robots#frag",
    "*",
    "http://127.0.0.1/api/system",
)
JSON_TEXTS = (
    b"",
    b"{}",
    b"[]",
    b"null",
    b"7",
    b'"x"',
    b"{delay: 2}",
    b'{"delay": NaN}',
    b'{"range": Infinity}',
    b'{"range": 1e999}',
    b'{"delay": 18446744073709551615}',
    b'{"name": "\\ud800"}',
    b"\xff\xfe{}",
    b'{"a":' * 5000 + b"1" + b"}" * 5000,
    b"[" * 100_000 + b"]" * 100_000,
    b'{"name": ' + b"[" * 979 + b"]" * 979 + b"}",
    b"x" * ((1 << 20) + 1),
)


class HttpGenerator:
    """The inputs of the HTTP endpoint: 75% kept-alive requests, 10% on a fresh
    connection that closes, 15% raw bytes and WebSocket exchanges."""

    def __init__(self, endpoint: str, rng: random.Random, pools: Pools) -> None:
        self.endpoint = endpoint
        self.rng = rng
        self.pools = pools

    def next(self) -> FuzzInput:
        roll = self.rng.random()
        if roll < 0.15:
            return self.raw()
        if roll < 0.25:
            data, label = self.request(close=True)
            return FuzzInput(self.endpoint, "first", data, label)
        data, label = self.request()
        return FuzzInput(self.endpoint, "frame", data, label)

    # --- requests ---------------------------------------------------------------
    def request(self, close: bool = False) -> tuple[bytes, str]:
        """One whole request (consistent framing, so the connection stays usable)."""
        rng = self.rng
        method, path = rng.choice(ROUTES)
        labels = []
        if rng.random() < 0.15:
            method = rng.choice(METHODS)
            labels.append(f"method {method}")
        if rng.random() < 0.1:
            path = rng.choice(ODD_PATHS)
            labels.append(f"path {path[:40]}")
        path = path.replace("{op}", rng.choice([*sorted(OPS), "nope", "subscribe"]))
        body = self.body(path) if method in ("POST", "PUT", "PATCH") else b""
        headers = [("Host", "127.0.0.1")]
        header_label = self.headers(headers)
        if header_label:
            labels.append(header_label)
        if close:
            headers.append(("Connection", "close"))
        chunked = body and rng.random() < 0.1
        headers.append(
            ("Transfer-Encoding", "chunked") if chunked else ("Content-Length", str(len(body)))
        )
        head = f"{method} {path} HTTP/1.1\r\n" + "".join(f"{k}: {v}\r\n" for k, v in headers)
        payload = _chunks(body) if chunked else body
        label = " ".join([f"{method} {path[:60]}", *labels, f"body {body[:40]!r}"])
        return head.encode("utf-8", "surrogateescape") + b"\r\n" + payload, label

    def body(self, path: str) -> bytes:
        """Op arguments as JSON, a bad value in one of them, or a body that is not one."""
        rng = self.rng
        if rng.random() < 0.2:
            return rng.choice(JSON_TEXTS)
        op = path.rsplit("/", 1)[-1]
        spec = OPS.get(op)
        args = {a: ARGS.get(a, _any_value)(rng, self.pools) for a, _ in spec.args} if spec else {}
        if rng.random() < 0.6:
            key = rng.choice([*args, "bogus"])
            value, _note = nasty(rng)
            args[key] = _jsonable(value)
        return json.dumps(_jsonable(args), allow_nan=True).encode()

    def headers(self, headers: list[tuple[str, str]]) -> str:
        """Append mutated headers; say which."""
        rng = self.rng
        roll = rng.random()
        if roll < 0.5:
            return ""
        choices: list[tuple[str, Callable[[], list[tuple[str, str]]]]] = [
            ("huge header", lambda: [("X-Big", "v" * rng.choice((8000, 9000, 70_000)))]),
            ("many headers", lambda: [(f"X-{i}", "1") for i in range(rng.choice((99, 101, 500)))]),
            ("bad authorization", lambda: [("Authorization", rng.choice(AUTHS))]),
            ("content-type", lambda: [("Content-Type", rng.choice(CONTENT_TYPES))]),
            ("accept-encoding", lambda: [("Accept-Encoding", "gzip, br, deflate, zstd, *")]),
            ("expect", lambda: [("Expect", "100-continue")]),
            (
                "upgrade h2c",
                lambda: [("Upgrade", "h2c"), ("HTTP2-Settings", "AAMAAABkAAQCAAAAAAIAAAAA")],
            ),
            ("range", lambda: [("Range", "bytes=5-1,0-99999999999999999999")]),
            ("non-ascii header", lambda: [("X-Ü", "\udcff\udcfe")]),
        ]
        label, make = rng.choice(choices)
        headers += make()
        return label

    # --- raw bytes and WebSockets -----------------------------------------------
    def raw(self) -> FuzzInput:
        rng = self.rng
        data, _label = self.request()
        choices: list[tuple[str, Callable[[], bytes]]] = [
            ("random bytes", lambda: rng.randbytes(rng.randrange(1, 300))),
            ("truncated request", lambda: data[: rng.randrange(1, len(data))]),
            ("request + noise", lambda: data + rng.randbytes(rng.randrange(1, 100))),
            (
                "pipelined requests",
                lambda: b"".join(self.request()[0] for _ in range(rng.randrange(2, 10))),
            ),
            (
                "lying content-length",
                lambda: (
                    b"POST /api/ops/set_delay HTTP/1.1\r\nHost: x\r\nContent-Length: 100\r\n\r\n{}"
                ),
            ),
            (
                "two content-lengths",
                lambda: (
                    b"POST /api/ops/stats HTTP/1.1\r\n"
                    + b"Content-Length: 2\r\nContent-Length: 3\r\n\r\n{}"
                ),
            ),
            (
                "bad chunk",
                lambda: CHUNKED_POST + b"zz\r\n{}\r\n0\r\n\r\n",
            ),
            (
                "huge chunk size",
                lambda: CHUNKED_POST + b"ffffffffffffffffff\r\n{}",
            ),
            ("HTTP/0.9", lambda: b"GET /\r\n"),
            ("HTTP/2 preface", lambda: b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n"),
            ("bare LF", lambda: b"GET /api/system HTTP/1.1\nHost: x\n\n"),
            ("bad version", lambda: b"GET /api/system HTTP/9.9\r\n\r\n"),
            ("header without colon", lambda: b"GET /api/system HTTP/1.1\r\nnocolon\r\n\r\n"),
            ("obs-fold header", lambda: b"GET /api/system HTTP/1.1\r\nX: a\r\n b\r\n\r\n"),
            ("NUL in request line", lambda: b"GET /api/\x00system HTTP/1.1\r\n\r\n"),
            ("very long request line", lambda: b"GET /" + b"a" * 70_000 + b" HTTP/1.1\r\n\r\n"),
        ]
        if rng.random() < 0.5:
            label, ws = self.websocket()
            return FuzzInput(self.endpoint, "raw", ws, label)
        label, make = rng.choice(choices)
        return FuzzInput(self.endpoint, "raw", make(), label)

    def websocket(self) -> tuple[str, bytes]:
        """A handshake to /api/events (bad a third of the time) and frames after it."""
        rng = self.rng
        if rng.random() < 0.3:
            label, handshake = rng.choice(BAD_HANDSHAKES)
            return f"ws handshake: {label}", handshake
        frames = [self.ws_frame() for _ in range(rng.randrange(1, 4))]
        return "ws " + ", ".join(label for label, _ in frames), upgrade_request() + b"".join(
            data for _, data in frames
        )

    def ws_frame(self) -> tuple[str, bytes]:
        rng = self.rng
        subscribe = json.dumps({"type": "subscribe"} | self.subscribe_options()).encode()
        choices: list[tuple[str, Callable[[], bytes]]] = [
            ("subscribe", lambda: ws_frame(1, subscribe)),
            (
                "subscribe msgpack",
                lambda: ws_frame(1, b'{"type": "subscribe", "format": "msgpack"}'),
            ),
            ("bad format", lambda: ws_frame(1, b'{"type": "subscribe", "format": 7}')),
            ("not JSON", lambda: ws_frame(1, rng.choice(JSON_TEXTS[:14]))),
            ("binary first", lambda: ws_frame(2, b"\x81\xa4type\xa9subscribe")),
            ("invalid UTF-8 text", lambda: ws_frame(1, b"\xff\xfe\xfd")),
            ("unmasked", lambda: ws_frame(1, subscribe, mask=False)),
            ("reserved bits", lambda: ws_frame(1, subscribe, rsv=rng.randrange(1, 8))),
            ("unknown opcode", lambda: ws_frame(rng.choice((3, 7, 11, 15)), b"x")),
            ("fragmented ping", lambda: ws_frame(9, b"p", fin=False)),
            ("ping", lambda: ws_frame(9, b"p" * rng.choice((1, 125)))),
            ("oversize ping", lambda: ws_frame(9, b"p" * 126)),
            (
                "close bad code",
                lambda: ws_frame(8, (rng.choice((0, 999, 1005, 5000))).to_bytes(2, "big")),
            ),
            ("close 1 byte", lambda: ws_frame(8, b"\x03")),
            ("continuation first", lambda: ws_frame(0, b"x")),
            (
                "fragments",
                lambda: ws_frame(1, subscribe[:5], fin=False) + ws_frame(0, subscribe[5:]),
            ),
            ("2^63 length", lambda: b"\x81\xff\x7f\xff\xff\xff\xff\xff\xff\xff" + b"\x00" * 4),
            ("over max_msg_size", lambda: ws_frame(1, b"x" * ((1 << 16) + 1))),
            ("truncated frame", lambda: ws_frame(1, subscribe)[: rng.randrange(1, 8)]),
        ]
        label, make = rng.choice(choices)
        return label, make()

    def subscribe_options(self) -> dict[str, object]:
        rng = self.rng
        options: dict[str, object] = {}
        for key in ("detail", "links", "positions", "sample", "kinds", "token", "world"):
            if rng.random() < 0.3:
                value, _note = nasty(rng)
                options[key] = _jsonable(value)
        return options


CHUNKED_POST = b"POST /api/ops/stats HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\n"
AUTHS = ("Bearer", "Bearer " + "t" * 9000, "Basic eDp5", "Bearer \x7f", "bearer x y z")
CONTENT_TYPES = (
    "application/json; charset=utf-16",
    "multipart/form-data; boundary=x",
    "text/plain",
    ";;;",
)
BAD_HANDSHAKES = (
    ("no key", upgrade_request().replace(b"Sec-WebSocket-Key", b"X-Nope")),
    ("version 8", upgrade_request().replace(b"Version: 13", b"Version: 8")),
    ("bad key", upgrade_request().replace(b"Key: ", b"Key: !!")),
    ("POST upgrade", upgrade_request().replace(b"GET ", b"POST ", 1)),
    ("other path", upgrade_request("/api/stats")),
    ("no upgrade header", upgrade_request().replace(b"Upgrade: websocket\r\n", b"")),
    (
        "bad extension",
        upgrade_request(extra="Sec-WebSocket-Extensions: permessage-deflate; x=\x01\r\n"),
    ),
    ("deflate", upgrade_request(extra="Sec-WebSocket-Extensions: permessage-deflate\r\n")),
)


def _chunks(body: bytes) -> bytes:
    parts = [body[i : i + 1000] for i in range(0, len(body), 1000)]
    return b"".join(b"%x\r\n%s\r\n" % (len(p), p) for p in parts) + b"0\r\n\r\n"


def _jsonable(value: object) -> object:
    """A fuzz value JSON can carry (bytes and raw msgpack become strings)."""
    if isinstance(value, bytes):
        return value.decode("latin-1")
    if isinstance(value, Raw):
        return value.note
    if isinstance(value, list):
        return [_jsonable(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    return value


class HttpSession:
    """The HTTP endpoint's kept-alive connection: one request, one response."""

    def __init__(self, endpoint: str, port: int) -> None:
        self.endpoint = endpoint
        self.port = port
        self.connections = 0

    def open_conn(self) -> HttpConn:
        self.connections += 1
        return HttpConn(self.port)

    def connect(self, _name: str) -> Conn | None:
        return self.open_conn()  # no hello: any connection is a session

    def exchange(self, conn: Conn, data: bytes) -> Answer:
        """Send one request and read its response (a close after it is not a finding)."""
        assert isinstance(conn, HttpConn)
        if conn.peer_closed():  # after its last response (a 400 closes): a new socket
            conn.reopen()
            self.connections += 1
        answer = Answer()
        head = data.startswith(b"HEAD ")
        if conn.send(data):
            frame = read_response(conn, answer, head, time.monotonic() + ANSWER_TIMEOUT)
            if frame is not None and frame.get("connection") == "close":
                conn.close()  # asked or told to close: the next input reconnects
        else:
            answer.closed = True
        return answer

    def raw(self, data: bytes) -> tuple[Answer, Conn]:
        conn = self.open_conn()
        answer = Answer()
        conn.send(data)
        half_close_and_read(conn, answer)
        conn.close()
        return answer, conn


def http_health(port: int) -> float:
    """GET /api/system answers 200 with a result, and /api/events subscribes: the
    milliseconds the GET took (raises ``RuntimeError`` saying what failed)."""
    conn = HttpConn(port)
    try:
        start = time.perf_counter()
        answer = Answer()
        conn.send(b"GET /api/system HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
        frame = read_response(conn, answer, False, time.monotonic() + ANSWER_TIMEOUT)
        latency = (time.perf_counter() - start) * 1000
        if frame is None or frame["status"] != 200 or b'"result"' not in frame["body"]:
            raise RuntimeError(f"the HTTP endpoint did not answer GET /api/system: {answer}")
    finally:
        conn.close()
    conn = HttpConn(port)
    try:
        conn.send(upgrade_request() + ws_frame(1, b'{"type": "subscribe"}'))
        answer = Answer()
        deadline = time.monotonic() + ANSWER_TIMEOUT
        frame = read_response(conn, answer, False, deadline)
        if frame is not None and frame["status"] == 101:
            read_ws_messages(conn, answer, deadline, until_close=False)
        if b'"subscribed"' not in (answer.frames[-1].get("payload") or b""):
            raise RuntimeError(f"the events WebSocket did not subscribe: {answer}")
    finally:
        conn.close()
    return latency
