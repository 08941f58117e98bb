#!/usr/bin/env python3
"""Write protocol/golden/*.bin (whole frames: 4-byte length + msgpack) and manifest.json.

The golden frames are the byte-for-byte reference every client is tested against: the
Python codec's own output (``encode_frame(pack(frame))``), checked by
tests/protocol/test_golden.py, and the C++ client's encoder and decoder
(clients/cpp/tests).  Key order is the one the C++ encoder writes, so a client may
compare bytes, not just values.  Run after changing a frame here; ``--check`` only
compares.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from commserver.protocol.codec import pack
from commserver.protocol.framing import encode_frame

GOLDEN_DIR = Path(__file__).resolve().parent.parent / "protocol" / "golden"

# Content that exercises every msgpack family a client must pass through unchanged.
CONTENT_KINDS: dict[Any, Any] = {
    "i": -1,
    "i8": -100,
    "i64": -(2**63),
    "u8": 200,
    "u16": 300,
    "u64": 2**64 - 1,
    "f": 1.0,
    "nil": None,
    "t": True,
    "bin": b"\x00\xff",
    "s40": "x" * 40,
    "utf8": "h\u00e9",
    1: "an integer key",
}

# name -> (endpoint, direction, frame); direction "client" is client -> server.
FRAMES: dict[str, tuple[str, str, dict[str, Any]]] = {
    # --- robot endpoint, client -> server
    "robot_hello": (
        "robot",
        "client",
        {
            "type": "hello",
            "name": "scout-1",
            "comm_type": 3,
            "step_markers": True,
            "radio_metadata": True,
            "token": "s3cret",
            "world": "env-7",
        },
    ),
    "robot_hello_minimal": (
        "robot",
        "client",
        {"type": "hello", "name": "r1", "comm_type": 7, "step_markers": False},
    ),
    "send_broadcast": (
        "robot",
        "client",
        {"type": "send", "to": "broadcast", "content": {"pose": [1.5, 2.0]}},
    ),
    "send_p2p": ("robot", "client", {"type": "send", "to": "scout-2", "content": "hello"}),
    "send_group": ("robot", "client", {"type": "send", "group": "team-a", "content": [1, 2, 3]}),
    "send_content_kinds": (
        "robot",
        "client",
        {"type": "send", "to": "scout-2", "content": CONTENT_KINDS},
    ),
    "join": ("robot", "client", {"type": "join", "group": "team-a"}),
    "leave": ("robot", "client", {"type": "leave", "group": "team-a"}),
    "ping": ("robot", "client", {"type": "ping", "id": 17}),
    "get_tx_queue": ("robot", "client", {"type": "get_tx_queue"}),
    "bye": ("robot", "client", {"type": "bye"}),
    # --- robot endpoint, server -> client
    "robot_welcome": (
        "robot",
        "server",
        {"type": "welcome", "name": "scout-1", "comm_type": 3, "tick": 42, "resumed": False},
    ),
    "deliver": (
        "robot",
        "server",
        {
            "type": "deliver",
            "kind": "broadcast",
            "from": "scout-2",
            "to": "broadcast",
            "content": {"pose": [1.5, 2.0]},
            "sent_tick": 40,
            "received_tick": 42,
        },
    ),
    "deliver_radio": (
        "robot",
        "server",
        {
            "type": "deliver",
            "kind": "p2p",
            "from": "scout-2",
            "to": "scout-1",
            "content": CONTENT_KINDS,
            "sent_tick": 40,
            "received_tick": 43,
            "radio": {
                "distance": 10.0,
                "path_loss_db": 60.0,
                "rx_power_dbm": -40.0,
                "snr_db": None,
                "duplicate": False,
                "delay": {"base": 2, "propagation": 1, "jitter": -1, "transmit": 1},
            },
        },
    ),
    "deliver_radio_null": (
        "robot",
        "server",
        {
            "type": "deliver",
            "kind": "multicast",
            "from": "scout-2",
            "to": "team-a",
            "content": None,
            "sent_tick": 0,
            "received_tick": 0,
            "radio": None,
        },
    ),
    "tick_marker": ("robot", "server", {"type": "tick", "tick": 43}),
    "joined": ("robot", "server", {"type": "joined", "group": "team-a"}),
    "left": ("robot", "server", {"type": "left", "group": "team-a"}),
    "pong": ("robot", "server", {"type": "pong", "id": 17}),
    "tx_queue": (
        "robot",
        "server",
        {
            "type": "tx_queue",
            "tick": 42,
            "messages": 3,
            "bytes": 102,
            "tx_bits_per_tick": 800,
            "queue_messages": 64,
            "queue_bytes": 0,
        },
    ),
    "robot_error": (
        "robot",
        "server",
        {"type": "error", "code": "rate_limited", "message": "more than 10 messages per second"},
    ),
    # --- environment endpoint
    "environment_hello": (
        "environment",
        "client",
        {"type": "hello", "token": "env-secret", "world": "env-7"},
    ),
    "environment_hello_minimal": ("environment", "client", {"type": "hello"}),
    "tick": (
        "environment",
        "client",
        {
            "type": "tick",
            "tick": 12,
            "distances": [["r1", "r2", 4.5], ["r1", "r3", None]],
            "positions": {"r4": [0.0, 1.0], "r5": [3.0, 4.0, 1.5]},
            "obstructions": [
                {"a": "r1", "b": "r2", "blocked": True},
                {"a": "r1", "b": "r3", "extra_loss_db": 12.5, "directed": True},
                {"a": "r1", "b": "r4"},
            ],
        },
    ),
    "tick_bare": ("environment", "client", {"type": "tick", "tick": 1}),
    "update": (
        "environment",
        "client",
        {"type": "update", "positions": {"r1": [1.0, 1.0]}},
    ),
    "environment_welcome": (
        "environment",
        "server",
        {"type": "welcome", "tick": 11, "endpoint": "environment"},
    ),
    "tick_ack": ("environment", "server", {"type": "tick_ack", "tick": 12, "delivered": 37}),
    "update_ack": ("environment", "server", {"type": "update_ack"}),
    "environment_error": (
        "environment",
        "server",
        {
            "type": "error",
            "code": "tick_not_increasing",
            "message": "tick 12 is not greater than the current tick 12",
        },
    ),
    # --- control endpoint
    "control_hello": ("control", "client", {"type": "hello", "token": "ctl-secret"}),
    "request_set_delay": (
        "control",
        "client",
        {"type": "request", "id": 1, "op": "set_delay", "args": {"delay": 2}},
    ),
    "request_get_system": (
        "control",
        "client",
        {"type": "request", "id": 2, "op": "get_system", "args": {}},
    ),
    "request_set_range_unset": (
        "control",
        "client",
        {"type": "request", "id": 3, "op": "set_range", "args": {"range": None}},
    ),
    "control_welcome": ("control", "server", {"type": "welcome", "tick": 0, "endpoint": "control"}),
    "response_ok": (
        "control",
        "server",
        {
            "type": "response",
            "id": 1,
            "ok": True,
            "result": {
                "link_enabled": True,
                "range": None,
                "delay": 2,
                "delivery_prob": None,
                "tick": 0,
            },
        },
    ),
    "response_error": (
        "control",
        "server",
        {
            "type": "response",
            "id": "q2",
            "ok": False,
            "error": {"code": "unknown_robot", "message": "no robot named 'ghost' is registered"},
        },
    ),
    "event": (
        "control",
        "server",
        {
            "type": "event",
            "event": {"kind": "robot", "tick": 42, "event": "connected", "name": "d"},
        },
    ),
}


def frame_bytes(name: str) -> bytes:
    """The whole frame of golden ``name``, as the Python codec writes it."""
    return encode_frame(pack(FRAMES[name][2]))


def _jsonable(value: Any) -> Any:
    if isinstance(value, bytes):
        return {"$bin": value.hex()}
    if isinstance(value, dict):
        return {
            str(k) if isinstance(k, str) else f"$int:{k}": _jsonable(v) for k, v in value.items()
        }
    if isinstance(value, list):
        return [_jsonable(v) for v in value]
    return value


def manifest() -> str:
    """manifest.json: each golden's file, endpoint, direction and frame (bytes as hex,
    an integer key as "$int:N"), for people and for clients without a msgpack decoder."""
    rows = [
        {
            "name": name,
            "file": f"{name}.bin",
            "endpoint": endpoint,
            "direction": f"{direction} -> {'server' if direction == 'client' else 'client'}",
            "frame": _jsonable(frame),
        }
        for name, (endpoint, direction, frame) in FRAMES.items()
    ]
    return json.dumps(rows, indent=1, ensure_ascii=False) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--check", action="store_true", help="fail if a file is stale")
    check = parser.parse_args().check
    wanted = {f"{name}.bin": frame_bytes(name) for name in FRAMES}
    wanted_text = {"manifest.json": manifest().encode()}
    stale = []
    for file, data in {**wanted, **wanted_text}.items():
        path = GOLDEN_DIR / file
        if not path.exists() or path.read_bytes() != data:
            stale.append(file)
            if not check:
                GOLDEN_DIR.mkdir(parents=True, exist_ok=True)
                path.write_bytes(data)
    extra = sorted(p.name for p in GOLDEN_DIR.glob("*.bin") if p.name not in wanted)
    if check and (stale or extra):
        print(f"stale: {stale}, not generated: {extra}; run scripts/gen_golden.py")
        return 1
    for name in extra:
        (GOLDEN_DIR / name).unlink()
    print(f"{len(wanted)} golden frames in {GOLDEN_DIR}" + (f", rewrote {stale}" if stale else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
