"""A tiny msgpack writer that can splice in bytes no packer would write.

msgpack's packer refuses nesting past its limit and always writes string keys as
given; the fuzzer needs both broken on purpose: ``Raw`` bytes are written verbatim,
as a value or as a map key (an int or array key, 5,000 levels of nesting).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import msgpack


@dataclass(frozen=True, slots=True)
class Raw:
    """Encoded msgpack written as is; ``note`` says what it is for finding reports."""

    data: bytes
    note: str


def encode(value: object) -> bytes:
    """msgpack of ``value``, where any ``Raw`` inside is spliced in verbatim."""
    if isinstance(value, Raw):
        return value.data
    if isinstance(value, dict):
        parts = [_header(len(value), 0x80, 0xDE)]
        for key, item in value.items():
            parts += [encode(key), encode(item)]
        return b"".join(parts)
    if isinstance(value, list | tuple):
        return b"".join([_header(len(value), 0x90, 0xDC), *(encode(v) for v in value)])
    data: bytes = msgpack.packb(value, use_bin_type=True)
    return data


def _header(count: int, fix: int, sixteen: int) -> bytes:
    if count <= 15:
        return bytes([fix | count])
    if count <= 0xFFFF:
        return bytes([sixteen]) + struct.pack(">H", count)
    return bytes([sixteen + 1]) + struct.pack(">I", count)


def nested(depth: int, leaf: bytes = b"\xc0") -> Raw:
    """``depth`` one-element arrays around ``leaf`` (nil by default)."""
    return Raw(b"\x91" * depth + leaf, f"nested {depth}")


def map_nested(depth: int) -> Raw:
    """``depth`` one-entry maps {"k": {"k": ...}}."""
    return Raw(b"\x81\xa1k" * depth + b"\xc0", f"map nested {depth}")


RAW_VALUES: tuple[Raw, ...] = (
    nested(100),
    nested(600),
    nested(978),
    nested(979),
    nested(1100),
    nested(5000),
    map_nested(979),
    map_nested(3000),
    Raw(b"\x81\x01\xa1x", "map with an int key"),
    Raw(b"\x81\x91\x01\xa1x", "map with an array key"),
    Raw(b"\x81\xc0\xa1x", "map with a nil key"),
    Raw(b"\x82\xa1a\x01\xa1a\x02", "map with a duplicate key"),
    Raw(b"\xd4\x01\x00", "ext 1"),
    Raw(b"\xd6\xff\x00\x00\x00\x00", "timestamp ext"),
    Raw(b"\xc7\x00\x05", "empty ext 5"),
    Raw(b"\xa2\xff\xfe", "str with invalid utf-8"),
    Raw(b"\xd9\x03abc", "str8 of a short string"),
    Raw(b"\xca\x7f\xc0\x00\x00", "float32 nan"),
    Raw(b"\xca\x3f\x80\x00\x00", "float32 1.0"),
    Raw(b"\xcb\x7f\xef\xff\xff\xff\xff\xff\xff", "float64 max"),
    Raw(b"\xcf\xff\xff\xff\xff\xff\xff\xff\xff", "uint64 max"),
    Raw(b"\xd3\x80\x00\x00\x00\x00\x00\x00\x00", "int64 min"),
    Raw(b"\xdd\x00\x00\x00\x02\x01", "array32 claiming 2 with 1"),
    Raw(b"\xdf\x7f\xff\xff\xff", "map32 claiming 2**31 entries"),
    Raw(b"\xc1", "the never-used byte"),
)
