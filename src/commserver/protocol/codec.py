"""msgpack payloads to validated frame models and back.

Every decode or validation failure becomes one ProtocolError: undecodable bytes are
fatal (``not_msgpack``); a well-formed map that is not a valid frame is not
(``unknown_type`` or ``invalid_message``), so one bad request does not end a session.
"""

from __future__ import annotations

from typing import Any, TypeVar

import msgpack
from pydantic import TypeAdapter, ValidationError

from commserver.exceptions import ProtocolError
from commserver.protocol.messages import describe
from commserver.quoting import quote

T = TypeVar("T")


def pack(frame: dict[str, Any]) -> bytes:
    """Encode one frame map."""
    data: bytes = msgpack.packb(frame, use_bin_type=True)
    return data


def unpack(payload: bytes) -> dict[str, Any]:
    """Decode one payload into a map with a string ``type``."""
    try:
        obj = msgpack.unpackb(payload, raw=False, strict_map_key=True)
    except (ValueError, TypeError, msgpack.UnpackException) as exc:
        raise ProtocolError(f"frame is not valid msgpack: {exc}", code="not_msgpack") from exc
    if not isinstance(obj, dict):
        raise ProtocolError(
            f"a frame must be a msgpack map, not {type(obj).__name__}", code="not_msgpack"
        )
    if not isinstance(obj.get("type"), str):
        raise ProtocolError(
            "a frame must have a string 'type'", code="invalid_message", fatal=False
        )
    return obj


def validate(adapter: TypeAdapter[T], frame: dict[str, Any]) -> T:
    """Validate a decoded map against a discriminated union of frame models."""
    try:
        # The adapter's SchemaValidator itself: the TypeAdapter wrapper costs a few
        # percent of a robot's send path.
        result: T = adapter.validator.validate_python(frame)
        return result
    except ValidationError as exc:
        raise _as_protocol_error(exc, frame) from exc


def decode(adapter: TypeAdapter[T], payload: bytes) -> T:
    """Unpack and validate one payload."""
    return validate(adapter, unpack(payload))


def _as_protocol_error(exc: ValidationError, frame: dict[str, Any]) -> ProtocolError:
    errors = exc.errors(include_url=False, include_context=True)
    if errors and errors[0]["type"] == "union_tag_invalid":
        return ProtocolError(
            f"unknown frame type {quote(frame.get('type'))}", code="unknown_type", fatal=False
        )
    return ProtocolError(describe(frame.get("type"), errors), code="invalid_message", fatal=False)
