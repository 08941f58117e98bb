"""Bounded quoting of a peer's values in error messages and logs.

A bad value is quoted by its type and a short prefix, never its full ``repr``: a
value 979 lists deep made ``repr`` raise RecursionError, and a 1 MiB string would be
echoed whole into the error frame.  ``reprlib`` stops at a fixed depth and width, so
quoting costs the same whatever the peer sent.

This is the one builder for every message that echoes a peer's input (an error frame,
an HTTP error body, a log line): ``quote`` for a value, ``clip`` for a peer's string
used as a label.  tests/server/test_error_quoting.py sends every op a 300,000-character
value and checks that no answer quotes it whole.
"""

from __future__ import annotations

import reprlib

LIMIT = 60  # characters of a quoted value at most (then "...")
_SCALARS = (str, int, float, bool, type(None))

_repr = reprlib.Repr()
_repr.maxlevel = 2
_repr.maxstring = 40
_repr.maxlong = 30
_repr.maxother = 40
_repr.maxlist = _repr.maxtuple = _repr.maxdict = _repr.maxset = 4


def quote(value: object) -> str:
    """``value`` for a message: a scalar as its short repr, anything else typed.

    ``quote('abc') == "'abc'"``, ``quote([[1]]) == 'list [[1]]'``; never longer than
    about LIMIT characters and never recursive.
    """
    text = _repr.repr(value)
    if len(text) > LIMIT:
        text = text[: LIMIT - 3] + "..."
    if isinstance(value, _SCALARS):
        return text
    return f"{type(value).__name__} {text}"


def clip(text: str) -> str:
    """A peer's string used as a label (an argument or field name): at most LIMIT long."""
    return text if len(text) <= LIMIT else text[: LIMIT - 3] + "..."
