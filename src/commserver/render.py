"""Results as text for a person: the tables ``commserver ctl`` and the demo print.

Its own module so that the CLI and the demo both use it without importing each other.
"""

from __future__ import annotations

import json
from typing import Any


def render(value: Any) -> str:
    """A result as a readable table: maps as key/value rows, nested keys dotted."""
    if isinstance(value, dict):
        rows = list(_flatten(value))
        if not rows:
            return "(empty)"
        width = max(len(k) for k, _ in rows)
        return "\n".join(f"{k.ljust(width)}  {v}" for k, v in rows)
    if isinstance(value, list):
        return "\n".join(_scalar(item) for item in value) or "(none)"
    return "ok" if value is None else _scalar(value)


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
