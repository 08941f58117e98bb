"""Expiry: a message or copy older than ttl_ticks is dropped (``expired``), never delivered.

Age = the current tick - the tick the message was sent.  A message still in its sender's
transmit queue when it would leave older than the TTL is dropped there (a message-side
``expired``: it used no air time); a copy waiting at a receiver (disconnected, or held by
a long delay) is dropped when the clock moves past sent_tick + ttl.  The TTL is the
sender's, fixed when the message is sent.  ``none`` (the default) never expires.
"""

from __future__ import annotations

from commserver.core.params import MAX_DELAY, Integer, Param, Value

PARAMS = (
    Param(
        "expiry",
        "ttl_ticks",
        "none",
        Integer(0, MAX_DELAY, word="none"),
        role="sender",
        doc="'none' = never",
        unit="ticks",
    ),
)


def expires(value: Value, sent_tick: int) -> int | None:
    """The last tick a message sent at ``sent_tick`` may be delivered (None = never)."""
    return None if value == "none" else sent_tick + int(value)  # type: ignore[arg-type]
