"""Results as text for a person: the tables ``commserver ctl`` and the demo print.

Its own module so that the CLI and the demo both use it without importing each other.
"""

from __future__ import annotations

import json
from typing import Any


def render(value: Any) -> str:
    """A result as a readable table: maps as key/value rows, nested keys dotted; a list
    of maps (``list_worlds``' worlds, ``list_pairs``) as a table with a column per key,
    under its key when the map holds more than that list."""
    if isinstance(value, dict):
        lists = {k: v for k, v in value.items() if _is_records(v)}
        rows = list(_flatten({k: v for k, v in value.items() if k not in lists}))
        if not rows and len(lists) == 1:
            return _columns(next(iter(lists.values())))
        parts = [_pairs(rows)] if rows else []
        parts += [f"{key}:\n{_columns(records)}" for key, records in lists.items()]
        return "\n".join(parts) or "(empty)"
    if _is_records(value):
        return _columns(value)
    if isinstance(value, list):
        return "\n".join(_scalar(item) for item in value) or "(none)"
    return "ok" if value is None else _scalar(value)


def _pairs(rows: list[tuple[str, str]]) -> str:
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k.ljust(width)}  {v}" for k, v in rows)


def _is_records(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(i, dict) for i in value)


def _columns(records: list[dict[str, Any]]) -> str:
    """Maps as a table: a header of every key (first seen first), a row per map."""
    keys = list(dict.fromkeys(str(k) for record in records for k in record))
    cells = [keys] + [
        [_scalar(record[k]) if k in record else "-" for k in keys] for record in records
    ]
    widths = [max(len(row[i]) for row in cells) for i in range(len(keys))]
    return "\n".join(
        "  ".join(cell.ljust(width) for cell, width in zip(row, widths, strict=True)).rstrip()
        for row in cells
    )


def _scalar(value: Any) -> str:
    """A value as JSON (true, null, {"a": 1}), except a string, shown bare."""
    return value if isinstance(value, str) else json.dumps(value, sort_keys=True)


def _flatten(value: dict[str, Any], prefix: str = "") -> list[tuple[str, str]]:
    rows: list[tuple[str, str]] = []
    for key, item in value.items():
        if isinstance(item, dict) and item:
            rows += _flatten(item, f"{prefix}{key}.")
        else:
            rows.append((prefix + str(key), _scalar(item)))
    return rows


# What each drop or rejection reason means, for people (the demo's per-tick lines).
REASONS = {
    "system_link_down": "all links are shut down",
    "send_link_down": "the sender's send link is down",
    "no_capability": "the sender or receiver lacks the kind's comm_type bit",
    "unknown_receiver": "p2p to a name that is not registered",
    "self_address": "p2p to itself",
    "receive_link_down": "the receiver's receive link is down",
    "out_of_range": "the receiver is beyond the sender's range",
    "lost": "lost to the delivery-probability draw",
    "queue_full": "the receiver's queue is at its limit",
    "removed": "a robot was removed",
    "slow_consumer": "the receiver did not read",
}

COUNTERS = """
what the counters mean:
  messages.accepted    send frames the server took
  messages.fanned_out  messages that passed the sender checks (link, capability, receiver)
  messages.rejected    messages stopped at the sender, by reason
  copies.created       one per (message, candidate receiver)
  copies.delivered     copies handed to a robot's connection
  copies.pending       copies waiting for their tick or for their robot to reconnect
  copies.dropped       copies that will never arrive, by reason
  always: accepted = fanned_out + rejected, created = delivered + pending + dropped

next: start a server you can poke with  scripts/serve  (or: .venv/bin/commserver serve),
then in another terminal:  .venv/bin/commserver ctl get_system"""
