"""Validation errors as one sentence for a person, naming the field (no pydantic jargon).

pydantic reports a union field once per member (``id.int``, ``id.constrained-str``) and
prefixes its own words ("Value error, ", "Input should be"); a peer should read
"'id' must be an integer or a string, not a float" instead.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from typing import Any

from commserver.quoting import clip, quote

# What each pydantic error type expects, as words; the ctx values fill the braces.
EXPECTED = {
    "int_type": "an integer",
    "int_parsing": "an integer",
    "string_type": "a string",
    "float_type": "a number",
    "bool_type": "true or false",
    "dict_type": "a map",
    "list_type": "an array",
    "tuple_type": "an array",
    "none_required": "null",
    "finite_number": "a finite number",
    "literal_error": "one of {expected}",
    "string_too_long": "a string of at most {max_length} characters",
    "string_too_short": "a string of at least {min_length} characters",
    "too_short": "an array of at least {min_length} items",
    "too_long": "an array of at most {max_length} items",
    "greater_than_equal": "a number >= {ge}",
    "less_than_equal": "a number <= {le}",
}
TYPE_WORDS = {
    bool: "a boolean",
    int: "an integer",
    float: "a float",
    str: "a string",
    bytes: "binary data",
    list: "an array",
    tuple: "an array",
    dict: "a map",
    type(None): "null",
}
LENGTHS = {"string_too_long", "string_too_short", "too_short", "too_long"}
# A loc part naming a union member rather than a field: "int", "constrained-str", "list[...]".
_UNION_TAG = re.compile(r"^(int|str|float|bool|none|list|dict|tuple)$|^constrained-|\[")


def describe(frame_type: object, errors: Sequence[Mapping[str, Any]]) -> str:
    """One sentence for the first field that is wrong (union members merged)."""
    if not errors:
        return f"the {quote(frame_type)} frame is invalid"
    path = _path(errors[0]["loc"][1:])
    same = [e for e in errors if _path(e["loc"][1:]) == path]
    first = same[0]
    if first["type"] == "missing":
        return f"the {quote(frame_type)} frame needs the field {quote(path)}"
    if first["type"] == "value_error":
        return str(first.get("ctx", {}).get("error", first["msg"]))
    wanted = " or ".join(dict.fromkeys(_expected(e) for e in same))
    given = _given(first)
    frame = f"the {quote(frame_type)} frame"
    where = f"{quote(path)} in {frame}" if path else frame
    return f"{where} must be {wanted}, not {given}"


def _given(error: Mapping[str, Any]) -> str:
    value = error.get("input")
    if error["type"] in LENGTHS and isinstance(value, str | list | tuple):
        return f"{len(value)} {'characters' if isinstance(value, str) else 'items'}"
    return TYPE_WORDS.get(type(value), "another type")


def _expected(error: Mapping[str, Any]) -> str:
    words = EXPECTED.get(error["type"])
    if words is None:
        return str(error["msg"]).removeprefix("Input should be ").lower()
    return words.format(**(error.get("ctx") or {}))


def _path(loc: Sequence[object]) -> str:
    """``distances[0][2]``, ``positions.a``: the field as a person would write it."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif not _UNION_TAG.search(str(part)):
            out += f".{part}" if out else str(part)
    return clip(out)  # a part may be a peer's map key (a robot name in positions)
