"""msgpack payloads to validated frame models and back.

Every decode or validation failure becomes one ProtocolError: undecodable bytes are
fatal (``not_msgpack``); a well-formed map that is not a valid frame is not
(``unknown_type`` or ``invalid_message``), so one bad request does not end a session.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any, Generic, TypeVar

import msgpack
import msgspec
from pydantic import TypeAdapter, ValidationError

from commserver.exceptions import ProtocolError
from commserver.protocol.messages import describe
from commserver.quoting import quote

T = TypeVar("T")
H = TypeVar("H")  # an endpoint's hello frame type


def pack(frame: dict[str, Any]) -> bytes:
    """Encode one frame map."""
    data: bytes = msgpack.packb(frame, use_bin_type=True)
    return data


def unpack(payload: bytes) -> dict[str, Any]:
    """Decode one payload into a map with string keys and a string ``type``.

    msgspec's untyped decoder: about 40 % faster than msgpack's on a 10,000-position
    tick.  Only the frame's own keys must be strings; nested maps may use any keys.
    """
    try:
        obj = _decode_any(payload)
    except msgspec.DecodeError as exc:
        raise not_msgpack(decode_reason(str(exc))) from None
    except (msgspec.MsgspecError, RecursionError, ValueError, TypeError):
        raise not_msgpack("it nests deeper than the server decodes") from None
    if type(obj) is not dict:
        kind = _WORDS.get(_TYPE_WORDS.get(type(obj), ""), "another value")
        raise ProtocolError(f"a frame must be a msgpack map, not {kind}", code="not_msgpack")
    if not all(type(key) is str for key in obj):
        raise not_msgpack("a frame's own keys must be strings (content may use any keys)")
    if not isinstance(obj.get("type"), str):
        raise invalid("a frame must have a string 'type'")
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


def not_msgpack(reason: str) -> ProtocolError:
    """The fatal error of bytes that are not one msgpack map."""
    return ProtocolError(f"the frame is not valid msgpack: {reason}", code="not_msgpack")


# --- msgspec: the robot endpoint's one-pass decode -----------------------------------
_AT = re.compile(r"^(?P<what>.*?)(?: - at `(?P<path>[^`]*)`)?$", re.DOTALL)
_EXPECTED = re.compile(r"^Expected `(?P<want>[^`]*)`(?P<rest>.*?)(?:, got `(?P<got>[^`]*)`)?$")
_MISSING = re.compile(r"^Object missing required field `(?P<field>[^`]*)`$")
_LENGTH = re.compile(r"of length <= (?P<n>\d+)")
_WORDS = {
    "int": "an integer",
    "str": "a string",
    "bool": "true or false",
    "null": "null",
    "float": "a float",
    "array": "an array",
    "object": "a map",
    "bytes": "binary",
    "ext": "an extension value",
}


_WANTS = {"float": "a number"}  # what a field expects, where it differs from _WORDS
_GOT = {"bool": "a boolean", "bytes": "binary data"}  # what it was given, likewise
_decode_any = msgspec.msgpack.Decoder().decode
_TYPE_WORDS = {
    int: "int",
    str: "str",
    bool: "bool",
    type(None): "null",
    float: "float",
    list: "array",
    bytes: "bytes",
}


class StructDecoder(Generic[T]):
    """Decode and validate one payload into a msgspec struct of a tagged union.

    ``decode_raw`` is msgspec's own decoder (the session's loop calls it directly and
    sends what it raises through ``error``); ``__call__`` does both.
    """

    def __init__(self, union: type[T]) -> None:
        self.union = union
        self.decode_raw = msgspec.msgpack.Decoder(union).decode

    def __call__(self, payload: bytes) -> T:
        try:
            return self.decode_raw(payload)
        except (msgspec.MsgspecError, RecursionError) as exc:
            raise self.error(exc, payload) from None

    def json_schema(self) -> dict[str, Any]:
        """The JSON Schema of the union (for protocol/schemas/)."""
        schema: dict[str, Any] = msgspec.json.schema(self.union)
        return schema

    @staticmethod
    def error(exc: Exception, payload: bytes) -> ProtocolError:
        """One ProtocolError, a sentence for a person naming the field, for what
        msgspec raised on ``payload``."""
        if isinstance(exc, RecursionError):
            return not_msgpack("it nests deeper than the server decodes")
        if not isinstance(exc, msgspec.ValidationError):
            return not_msgpack(decode_reason(str(exc)))
        text = str(exc)
        if " - at `key` in `" in text:
            return not_msgpack("a frame's own keys must be strings (content may use any keys)")
        match = _AT.match(text)
        assert match is not None  # the pattern matches any text
        what, path = match["what"], match["path"] or "$"
        if path == "$" and what.startswith("Expected `object`"):
            got = _EXPECTED.match(what)
            kind = _WORDS.get(got["got"], got["got"]) if got and got["got"] else "another value"
            return ProtocolError(f"a frame must be a msgpack map, not {kind}", code="not_msgpack")
        if path == "$.type" or what == "Object missing required field `type`":
            if what.startswith("Invalid value"):
                name = quote(frame_type(payload))
                return ProtocolError(f"unknown frame type {name}", code="unknown_type", fatal=False)
            return invalid("a frame must have a string 'type'")
        return invalid(_field_reason(what, path, quote(frame_type(payload))))


class _Typed(msgspec.Struct):
    type: Any = None


def frame_type(payload: bytes) -> Any:
    """The ``type`` key of a well-formed frame map (None without one); for errors."""
    try:
        return msgspec.msgpack.decode(payload, type=_Typed).type
    except (msgspec.MsgspecError, RecursionError):
        return None


def decode_hello(decoder: Callable[[bytes], object], hello: type[H], payload: bytes) -> H:
    """A connection's first frame, decoded by a msgspec endpoint's ``decoder``: its
    ``hello``, else fatal ``bad_hello`` (a hello that fails its check) or
    ``hello_required`` (any other frame, or a map without a string type)."""
    try:
        frame = decoder(payload)
    except ProtocolError as exc:
        if exc.fatal:
            raise
        if frame_type(payload) == "hello":
            raise ProtocolError(exc.message, code="bad_hello") from None
        frame = None  # a map without a string type, or another frame: not a hello
    if not isinstance(frame, hello):
        raise ProtocolError("the first frame must be hello", code="hello_required")
    return frame


def invalid(message: str) -> ProtocolError:
    """The non-fatal error of a well-formed map that is not a valid frame."""
    return ProtocolError(message, code="invalid_message", fatal=False)


def _field_reason(what: str, path: str, frame: str) -> str:
    # The words of protocol.messages.describe, so every endpoint reads the same.
    field = path.removeprefix("$.")
    if missing := _MISSING.match(what):
        where = "" if path == "$" else f" {quote(field)} of"
        return f"the{where} {frame} frame needs the field {quote(missing['field'])}"
    where = f"the {frame} frame" if path == "$" else f"{quote(field)} in the {frame} frame"
    expected = _EXPECTED.match(what)
    if expected is None:
        return f"{where} is not valid"
    if limit := _LENGTH.search(expected["rest"] or ""):
        return f"{where} must be a string of at most {limit['n']} characters"
    want = " or ".join(_WANTS.get(w.strip(), _WORDS.get(w.strip(), w.strip()))
                       for w in expected["want"].split("|"))  # fmt: skip
    given = expected["got"] or ""
    got = _GOT.get(given, _WORDS.get(given, "another type"))
    return f"{where} must be {want}, not {got}"


def decode_reason(text: str) -> str:
    if "trailing characters" in text:
        return "bytes follow the end of its map"
    if "truncated" in text:
        return "it ends in the middle of a value"
    if "UTF-8" in text:
        return "a string is not valid UTF-8"
    if "opcode" in text:
        return "it holds a byte that starts no msgpack value"
    return "it is not one complete msgpack value"
