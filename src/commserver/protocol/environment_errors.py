"""msgspec's errors on environment frames, as the sentences the endpoint always sent.

msgspec says ``Expected `array` of length >= 2 - at `$.positions[...]` ``; a peer
reads ``'positions.a' in the 'tick' frame must be an array of at least 2 items, not 1
items`` (the words of ``protocol.messages``, which pydantic's errors were turned into
before this endpoint moved to msgspec).  Only a rejected frame comes here: its bytes
are decoded again, untyped, to name the robot behind ``[...]`` and to quote the
length or type that was wrong.  Top-level faults (not a map, no string ``type``, an
unknown type) keep the robot endpoint's words (``StructDecoder.error``).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

import msgspec

from commserver.exceptions import ProtocolError
from commserver.protocol.codec import frame_type, invalid
from commserver.protocol.messages import TYPE_WORDS
from commserver.quoting import clip, quote

Fallback = Callable[[Exception, bytes], ProtocolError]
_AT = re.compile(r"^(?P<what>.*?) - at (?P<key>`key` in )?`(?P<path>\$[^`]*)`$", re.DOTALL)
_STEP = re.compile(r"\.(?P<field>\w+)|\[(?P<index>\d+)\]|(?P<any>\[\.\.\.\])")
_MISSING = re.compile(r"^Object missing required field `(?P<field>[^`]*)`$")
_FIXED = re.compile(r"^Expected `array` of length (?P<n>\d+), got (?P<got>\d+)$")
_SIZED = re.compile(r"^Expected `(?P<kind>array|str)` of length (?P<op>[<>])= (?P<n>\d+)$")
_BOUND = re.compile(r"^Expected `float` [<>]= ")
_TYPES = re.compile(r"^Expected `(?P<want>[^`]*)`, got `[^`]*`$")
_WANTS = {
    "int": "an integer",
    "float": "a number",
    "str": "a string",
    "bool": "true or false",
    "array": "an array",
    "object": "a map",
    "null": "null",
}
_UNDECODED = object()


def describe_error(exc: Exception, payload: bytes, fallback: Fallback, entry: Any) -> ProtocolError:
    """One ProtocolError for msgspec's ``exc`` on ``payload``; ``entry`` is the type
    of a map's values behind ``[...]`` (a position)."""
    match = _AT.match(str(exc)) if isinstance(exc, msgspec.ValidationError) else None
    nested = match is not None and match["path"] not in ("$", "$.type")
    missing = _MISSING.match(str(exc))
    if not (nested or (missing and missing["field"] != "type")):
        return fallback(exc, payload)  # not a map, no string type, unknown type, bad bytes
    try:
        whole = msgspec.msgpack.decode(payload)
    except (msgspec.MsgspecError, RecursionError) as undecodable:
        return fallback(undecodable, payload)  # as before: bytes are checked first
    frame = f"the {quote(frame_type(payload))} frame"
    if match is None:
        assert missing is not None
        return invalid(f"{frame} needs the field {quote(missing['field'])}")
    try:
        loc, value = _locate(whole, match["path"], entry)
        if match["key"]:
            key = next(k for k in value if type(k) is not str)
            loc.append(key)
            return invalid(f"{_where(loc, frame)} must be a string, not {_word(key)}")
        return invalid(_sentence(match["what"], loc, value, frame))
    except (LookupError, TypeError, AttributeError, StopIteration, ValueError):
        # msgspec and the untyped decode disagree on where: say less, never fail.
        return invalid(f"{frame} is not valid")


def _locate(whole: Any, path: str, entry: Any) -> tuple[list[Any], Any]:
    """The field's parts (names, indexes, map keys) and its value in the decoded frame."""
    loc: list[Any] = []
    value = whole
    for step in _STEP.finditer(path):
        if step["field"] is not None:
            loc.append(step["field"])
            value = value.get(step["field"]) if isinstance(value, dict) else None
        elif step["index"] is not None:
            loc.append(int(step["index"]))
            value = value[int(step["index"])]
        else:  # a map's value, by msgspec unnamed: the first that fails is the one
            key, value = next((k, v) for k, v in value.items() if _fails(v, entry))
            loc.append(key)
    return loc, value


def _fails(value: Any, entry: Any) -> bool:
    try:
        msgspec.convert(value, entry)
    except msgspec.ValidationError:
        return True
    return False


def _sentence(what: str, loc: list[Any], value: Any, frame: str) -> str:
    where = _where(loc, frame)
    if fixed := _FIXED.match(what):
        n, got = int(fixed["n"]), int(fixed["got"])
        if got < n:  # a short row misses its next item
            return f"{frame} needs the field {quote(_path([*loc, got]))}"
        return f"{where} must be an array of at most {n} items, not {got} items"
    if sized := _SIZED.match(what):
        bound = "at least" if sized["op"] == ">" else "at most"
        unit = "characters" if sized["kind"] == "str" else "items"
        noun = "a string" if sized["kind"] == "str" else "an array"
        return f"{where} must be {noun} of {bound} {sized['n']} {unit}, not {len(value)} {unit}"
    if _BOUND.match(what):
        return f"{where} must be a finite number, not {_word(value)}"
    if types := _TYPES.match(what):
        members = [m.strip() for m in types["want"].split("|")]
        if len(members) > 1:
            members = [m for m in members if m != "null"]  # an optional field: its type
        wants = " or ".join(_WANTS.get(m, m) for m in members)
        return f"{where} must be {wants}, not {_word(value)}"
    return f"{where} is not valid"


def _where(loc: list[Any], frame: str) -> str:
    return f"{quote(_path(loc))} in {frame}" if loc else frame


def _word(value: Any) -> str:
    return TYPE_WORDS.get(type(value), "another type")


def _path(loc: list[Any]) -> str:
    """``distances[0][2]``, ``positions.a``: the field as a person would write it."""
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return clip(out)  # a part may be a peer's map key (a robot name in positions)
