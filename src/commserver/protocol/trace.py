"""The decision trace's records: encode and decode, sans I/O (``protocol/trace.md``).

A trace is the project's framing (a 4-byte big-endian length, then a msgpack map) over
a file: one record per frame, each a map with a string ``type``.  The first record is
the ``header`` (format name, version, seed, the full configuration); then, in the
order the core saw them, the inputs that change the model and the outcomes each input
caused.  A reader may stop anywhere: every complete frame is a complete record.

``RECORDS`` is the one table of record types and their fields; the spec, the
encoder and the tests are checked against it.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import fields
from typing import Any, BinaryIO

import msgspec

from commserver.core.outcomes import Delivered, Dropped, Outcome, Queued, Rejected
from commserver.exceptions import ProtocolError
from commserver.protocol.framing import HEADER, FrameDecoder
from commserver.quoting import quote

FORMAT = "commserver-trace"
VERSION = 1
MAX_RECORD_BYTES = 64 << 20  # a header or a tick of 100,000 positions fits

# type -> its fields (beyond ``type``); an input's optional fields are left out when
# null, an outcome's are always there (null when unused).
RECORDS: dict[str, tuple[str, ...]] = {
    "header": (
        "format",
        "version",
        "seed",
        "content",
        "config",
        "radio",
        "limits",
        "created",
        "changes",
    ),
    # inputs
    "register": ("name", "comm_type"),
    "disconnect": ("name",),
    "metadata": (),
    "join": ("group", "name"),
    "leave": ("group", "name"),
    "send": ("tick", "sender", "seq", "kind", "to", "size", "hash", "content", "skipped"),
    "geometry": ("distances", "positions", "obstructions"),
    "tick": ("tick", "distances", "positions", "obstructions"),
    "take": ("name", "limit"),
    "drop_due": ("name", "reason"),
    "op": ("op", "args"),
    "end": ("tick", "stats"),
    # the writer failed: the last record of a trace that stopped early (nothing follows)
    "stopped": ("tick", "error", "records"),
    # outcomes (core/outcomes.py)
    "rejected": ("tick", "sender", "seq", "reason"),
    "queued": ("tick", "sender", "seq", "receiver", "copy", "received_tick"),
    "dropped": (
        "tick",
        "sender",
        "seq",
        "receiver",
        "reason",
        "copy",
        "distance",
        "rx_power_dbm",
        "draw",
    ),
    "delivered": ("tick", "sender", "seq", "receiver", "received_tick"),
}
ENDS = frozenset({"end", "stopped"})  # a complete trace's last record; stopped: cut short
INPUTS = frozenset(RECORDS) - {"header", *ENDS, "rejected", "queued", "dropped", "delivered"}
OUTCOMES = frozenset({"rejected", "queued", "dropped", "delivered"})
# Every input may carry "failed": true — the core refused it (replay expects the same).
_OUTCOME_TYPES: dict[type, tuple[str, tuple[str, ...]]] = {
    cls: (cls.__name__.lower(), tuple(f.name for f in fields(cls)))
    for cls in (Rejected, Queued, Dropped, Delivered)
}

_encoder = msgspec.msgpack.Encoder()
_decoder = msgspec.msgpack.Decoder()


_TYPE_KEYS = {
    cls: _encoder.encode("type") + _encoder.encode(kind)
    for cls, (kind, _names) in _OUTCOME_TYPES.items()
}


def outcome_record(outcome: Outcome) -> dict[str, Any]:
    """The record of one outcome from the core's feed: ``type``, then every field of
    the outcome in order (a value the deciding stage did not use is null)."""
    kind, names = _OUTCOME_TYPES[type(outcome)]
    record: dict[str, Any] = {"type": kind}
    for name in names:
        record[name] = getattr(outcome, name)
    return record


def encode_outcome(outcome: Outcome) -> bytes:
    """``encode_record(outcome_record(outcome))``, at C speed: msgspec encodes the
    dataclass as a map of its fields (at most 15: one fixmap byte), and the ``type``
    pair goes in front of them.  The writer's thread spends most of its time here."""
    body = _encoder.encode(outcome)
    payload = bytes((body[0] + 1,)) + _TYPE_KEYS[type(outcome)] + body[1:]
    return HEADER.pack(len(payload)) + payload


def content_hash(content: bytes) -> str:
    """The hash a send record carries: BLAKE2b, 8 bytes, as 16 hex digits."""
    return hashlib.blake2b(content, digest_size=8).hexdigest()


def content_bytes(content: object) -> bytes:
    """A send's content as the msgpack bytes the robot sent (``msgspec.Raw``), or its
    msgpack encoding when a caller of the core passed a Python value."""
    if isinstance(content, msgspec.Raw | bytes | bytearray | memoryview):
        return bytes(content)
    return _encoder.encode(content)


def encode_record(record: Mapping[str, Any]) -> bytes:
    """One record as a frame: the length, then its msgpack map."""
    payload = _encoder.encode(record)
    return HEADER.pack(len(payload)) + payload


def encode_records(records: Iterable[Mapping[str, Any]]) -> bytes:
    """Many records as consecutive frames."""
    return b"".join(encode_record(r) for r in records)


def decode_payload(payload: bytes) -> dict[str, Any]:
    """One frame's payload as a record; a ProtocolError names what is wrong."""
    try:
        record = _decoder.decode(payload)
    except msgspec.DecodeError as exc:
        raise ProtocolError(f"a trace record is not msgpack: {exc}", code="bad_trace") from None
    if not isinstance(record, dict) or not isinstance(record.get("type"), str):
        raise ProtocolError("a trace record must be a map with a string 'type'", code="bad_trace")
    if record["type"] not in RECORDS:
        raise ProtocolError(f"unknown trace record type {quote(record['type'])}", code="bad_trace")
    return record


def check_header(record: Mapping[str, Any]) -> None:
    """The first record must be a header of a version this build reads."""
    if record.get("type") != "header" or record.get("format") != FORMAT:
        raise ProtocolError("not a commserver trace (no header record first)", code="bad_trace")
    if record.get("version") != VERSION:
        raise ProtocolError(
            f"trace version {quote(record.get('version'))}; this build reads version {VERSION}",
            code="bad_trace",
        )


def decode_records(data: bytes) -> list[dict[str, Any]]:
    """Every record of a whole trace held in memory; a cut-off last frame is an error."""
    decoder = FrameDecoder(MAX_RECORD_BYTES)
    decoder.receive_data(data)
    if decoder.buffered:
        raise ProtocolError(
            f"the trace ends inside a record ({decoder.buffered} bytes)", code="bad_trace"
        )
    records = [decode_payload(p) for p in decoder.frames_received()]
    if records:
        check_header(records[0])
    return records


def read_records(stream: BinaryIO, chunk: int = 1 << 20) -> Iterator[dict[str, Any]]:
    """Stream the records of a trace file; a cut-off last frame (a trace still being
    written, or a crash) ends the stream without error."""
    decoder = FrameDecoder(MAX_RECORD_BYTES)
    first = True
    while data := stream.read(chunk):
        decoder.receive_data(data)
        for payload in decoder.frames_received():
            record = decode_payload(payload)
            if first:
                check_header(record)
                first = False
            yield record
