"""A real ``commserver serve`` process, raw HTTP with whatever headers a test forges,
and network namespaces for the peers that must not be on loopback.

Raw sockets, not aiohttp's client: the point is the hostile headers (a foreign
``Origin``, a rebound ``Host``, ``text/plain`` bodies) exactly as a browser sends them.
"""

from __future__ import annotations

import base64
import contextlib
import json
import os
import resource
import shutil
import socket
import subprocess
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

START_TIMEOUT = 30.0  # seconds for a loaded machine to start the child
IO_TIMEOUT = 10.0  # seconds any one answer may take
ENDPOINTS = ("robot", "environment", "control")


@dataclass
class Served:
    """A running server process: its ports, its log (JSON lines) and its stdout."""

    process: subprocess.Popen[bytes]
    ports: dict[str, int]
    log: Path
    out: Path
    host: str = "127.0.0.1"

    def events(self, name: str) -> list[dict[str, Any]]:
        """Every log event called ``name`` so far."""
        lines = self.log.read_text(errors="replace").splitlines()
        return [e for e in map(_json_or_none, lines) if e is not None and e.get("event") == name]

    def stop(self) -> int:
        """SIGTERM (an orderly shutdown), then its exit code."""
        if self.process.poll() is None:
            self.process.terminate()
        try:
            return self.process.wait(30)
        except subprocess.TimeoutExpired:
            self.process.kill()
            return self.process.wait()


def _json_or_none(line: str) -> dict[str, Any] | None:
    try:
        value = json.loads(line)
    except ValueError:
        return None
    return value if isinstance(value, dict) else None


def serve_command(*extra: str, http: bool = True) -> list[str]:
    """``commserver serve`` on ephemeral ports with JSON logs (plus ``extra``)."""
    cmd = [sys.executable, "-m", "commserver", "serve", "--log-format", "json"]
    cmd += [arg for endpoint in ENDPOINTS for arg in (f"--{endpoint}-port", "0")]
    if http:
        cmd += ["--http-port", "0", "--metrics-port", "0"]
    return [*cmd, *extra]


@contextlib.contextmanager
def served(
    tmp: Path,
    *extra: str,
    prefix: Sequence[str] = (),
    nofile: int | None = None,
    http: bool = True,
    host: str = "127.0.0.1",
) -> Iterator[Served]:
    """A server process for the block; always stopped at its end.

    ``prefix``: run it under this command (``ip netns exec NS``); ``nofile``: its
    RLIMIT_NOFILE (soft and hard)."""
    log, out = tmp / "server.log", tmp / "server.out"

    def limit() -> None:
        if nofile is not None:
            resource.setrlimit(resource.RLIMIT_NOFILE, (nofile, nofile))

    with log.open("wb") as err_file, out.open("wb") as out_file:
        process = subprocess.Popen(
            [*prefix, *serve_command(*extra, http=http)],
            stdout=out_file,
            stderr=err_file,
            preexec_fn=limit if nofile is not None else None,
        )
    server = Served(process, {}, log, out, host)
    try:
        server.ports = _wait_for_ports(server, (*ENDPOINTS, "http") if http else ENDPOINTS)
        yield server
    finally:
        server.stop()


def _wait_for_ports(server: Served, required: tuple[str, ...]) -> dict[str, int]:
    deadline = time.monotonic() + START_TIMEOUT
    while time.monotonic() < deadline:
        ports = {e["endpoint"]: int(e["port"]) for e in server.events("listening")}
        if set(required) <= set(ports) and server.events(
            "panel" if "http" in required else "listening"
        ):
            return ports
        if server.process.poll() is not None:
            raise RuntimeError(f"the server exited with {server.process.returncode}: {server.log}")
        time.sleep(0.05)  # a child process starting: there is nothing to wait on
    raise RuntimeError(f"the server did not listen within {START_TIMEOUT} s: see {server.log}")


# --- raw HTTP --------------------------------------------------------------------------
@dataclass
class Reply:
    """One HTTP response as it came off the wire."""

    status: int
    headers: dict[str, str]
    body: bytes

    def json(self) -> Any:
        return json.loads(self.body)

    @property
    def code(self) -> str | None:
        """The API's error code, when the body is its JSON error shape."""
        try:
            return str(self.json()["error"]["code"])
        except (ValueError, KeyError, TypeError):
            return None


def request(
    port: int,
    method: str,
    path: str,
    headers: dict[str, str] | None = None,
    body: bytes = b"",
    *,
    host: str = "127.0.0.1",
) -> Reply:
    """One request on a fresh connection (``Connection: close``), its whole answer.

    ``headers`` may hold ``Host``; without one it is ``127.0.0.1:PORT``."""
    fields = {"Host": f"{host}:{port}", **(headers or {}), "Connection": "close"}
    if body or method == "POST":
        fields["Content-Length"] = str(len(body))
    head = f"{method} {path} HTTP/1.1\r\n" + "".join(f"{k}: {v}\r\n" for k, v in fields.items())
    with socket.create_connection((host, port), timeout=IO_TIMEOUT) as sock:
        sock.sendall(head.encode() + b"\r\n" + body)
        data = _read_all(sock)
    return parse_reply(data)


def _read_all(sock: socket.socket) -> bytes:
    chunks = []
    while chunk := sock.recv(65536):
        chunks.append(chunk)
    return b"".join(chunks)


def parse_reply(data: bytes) -> Reply:
    """Status, headers and body of one response (a ``101`` has no body here)."""
    head, _, body = data.partition(b"\r\n\r\n")
    lines = head.decode("latin-1").split("\r\n")
    status = int(lines[0].split()[1])
    headers = {}
    for line in lines[1:]:
        key, _, value = line.partition(":")
        headers[key.strip().lower()] = value.strip()
    return Reply(status, headers, body)


def ws_upgrade(
    port: int, headers: dict[str, str] | None = None, *, host: str = "127.0.0.1"
) -> tuple[socket.socket, Reply]:
    """A WebSocket handshake on /api/events: the open socket and the head of its answer."""
    key = base64.b64encode(os.urandom(16)).decode()
    fields = {
        "Host": f"{host}:{port}",
        "Upgrade": "websocket",
        "Connection": "Upgrade",
        "Sec-WebSocket-Key": key,
        "Sec-WebSocket-Version": "13",
        **(headers or {}),
    }
    head = "GET /api/events HTTP/1.1\r\n" + "".join(f"{k}: {v}\r\n" for k, v in fields.items())
    sock = socket.create_connection((host, port), timeout=IO_TIMEOUT)
    sock.sendall(head.encode() + b"\r\n")
    data = b""
    while b"\r\n\r\n" not in data:
        chunk = sock.recv(65536)
        if not chunk:
            break
        data += chunk
    reply = parse_reply(data)
    if reply.status != 101:  # an error answer: its body follows its head
        length = int(reply.headers.get("content-length", "0"))
        while len(reply.body) < length and (chunk := sock.recv(65536)):
            reply.body += chunk
    return sock, reply


def ws_send_text(sock: socket.socket, text: str) -> None:
    """One masked text frame (a client's frames are masked)."""
    payload = text.encode()
    mask = os.urandom(4)
    masked = bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
    if len(payload) < 126:
        head = bytes([0x81, 0x80 | len(payload)])
    elif len(payload) < 1 << 16:
        head = bytes([0x81, 0x80 | 126]) + len(payload).to_bytes(2, "big")
    else:
        head = bytes([0x81, 0x80 | 127]) + len(payload).to_bytes(8, "big")
    sock.sendall(head + mask + masked)


def ws_read_text(sock: socket.socket) -> str:
    """The next (unmasked, unfragmented) text or close frame's payload."""

    def exactly(n: int) -> bytes:
        data = b""
        while len(data) < n:
            chunk = sock.recv(n - len(data))
            if not chunk:
                raise ConnectionError("closed mid-frame")
            data += chunk
        return data

    first, second = exactly(2)
    length = second & 0x7F
    if length == 126:
        length = int.from_bytes(exactly(2), "big")
    elif length == 127:
        length = int.from_bytes(exactly(8), "big")
    payload = exactly(length)
    return payload.decode(errors="replace") if first & 0x0F == 1 else f"<opcode {first & 0x0F}>"


# --- network namespaces ----------------------------------------------------------------
def netns_available() -> str | None:
    """Why namespaces cannot be made here, or None."""
    if os.geteuid() != 0:
        return "network namespaces need root"
    if shutil.which("ip") is None:
        return "network namespaces need iproute2 (apt-get install iproute2)"
    return None


@dataclass
class Pair:
    """Two namespaces joined by one veth link and nothing else (no route out)."""

    server_ns: str
    client_ns: str
    server_ip: str
    client_ip: str

    def run(self, code: str, timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
        """Python ``code`` run in the client namespace (stdout and stderr kept)."""
        return subprocess.run(
            ["ip", "netns", "exec", self.client_ns, sys.executable, "-c", code],
            capture_output=True,
            text=True,
            timeout=timeout,
            env=dict(os.environ),
        )


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, timeout=30)


@contextlib.contextmanager
def namespace_pair() -> Iterator[Pair]:
    """A server and a client namespace; both removed at the end, even on failure."""
    tag = f"{os.getpid() % 100_000}"
    pair = Pair(f"cs-srv-{tag}", f"cs-cli-{tag}", "10.231.7.1", "10.231.7.2")
    made: list[str] = []
    try:
        for ns in (pair.server_ns, pair.client_ns):
            _ip("netns", "add", ns)
            made.append(ns)
            _ip("-n", ns, "link", "set", "lo", "up")
        _ip("-n", pair.server_ns, "link", "add", "v-srv", "type", "veth", "peer", "name", "v-cli")
        _ip("-n", pair.server_ns, "link", "set", "v-cli", "netns", pair.client_ns)
        for ns, dev, address in (
            (pair.server_ns, "v-srv", pair.server_ip),
            (pair.client_ns, "v-cli", pair.client_ip),
        ):
            _ip("-n", ns, "addr", "add", f"{address}/30", "dev", dev)
            _ip("-n", ns, "link", "set", dev, "up")
        yield pair
    finally:
        for ns in made:  # deleting a namespace deletes its end of the veth, and so both
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=30)
