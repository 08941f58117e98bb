"""Expiry: a message or copy older than ttl_ticks is dropped (``expired``), never delivered.

Age = the current tick - the tick the message was sent.  A message still in its sender's
transmit queue when it would leave older than the TTL is dropped there (a message-side
``expired``: it used no air time); a copy waiting at a receiver (disconnected, or held by
a long delay) is dropped when the clock moves past sent_tick + ttl.  The TTL is the
sender's, fixed when the message is sent.  ``none`` (the default) never expires.
"""

from __future__ import annotations

from commserver.core.params import Param, Value
from commserver.exceptions import InvalidArgumentError


def ttl(value: object, argument: str) -> Value:
    """``none`` or a whole number of ticks >= 0."""
    if value == "none":
        return "none"
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise InvalidArgumentError(
            argument, f"must be 'none' or an integer >= 0 (ticks), not {value!r}"
        )
    return value


PARAMS = (Param("expiry", "ttl_ticks", "none", ttl, role="sender", doc="'none' = never"),)


def expires(value: Value, sent_tick: int) -> int | None:
    """The last tick a message sent at ``sent_tick`` may be delivered (None = never)."""
    return None if value == "none" else sent_tick + int(value)  # type: ignore[arg-type]
