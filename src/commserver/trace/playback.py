"""A recorded trace as the panel's tick events, one frame per tick (``commserver
trace`` playback in the web panel, ``server/playback.py``).  Sans I/O.

Each frame has the shape of a live tick event (``server/events.py``) so the panel draws
it the same way: ``positions`` as the environment last gave them, ``messages``,
``copies`` (every delivered and dropped copy, with its reason, distance and rx power),
``delivered`` and ``dropped`` by reason, and the robots' cumulative ``sent`` and
``received``.  Outcomes count in the tick their record names (a delivery in the tick
it was handed out).  ``counters`` is that tick's row of the trace report's per-tick
table (``analysis.tick_table``: messages, rejected, copies, delivered, dropped), so the
panel shows at tick T what ``commserver trace report`` says about T.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from typing import Any

from commserver.trace.analysis import tables
from commserver.trace.replay import Record


def frames(records: Sequence[Record]) -> list[dict[str, Any]]:
    """One frame per tick record of the trace, in order."""
    report = {row["tick"]: row for row in tables(records).ticks}
    positions: dict[str, list[float]] = {}
    robots: dict[str, list[int]] = {}  # name -> [sent, received], cumulative
    out: list[dict[str, Any]] = []
    frame = _frame(0, positions, report)
    for record in records[1:]:
        kind = record["type"]
        if kind == "register":
            robots.setdefault(record["name"], [0, 0])
        elif kind in ("geometry", "tick") and record.get("positions"):
            positions.update({n: list(p[:2]) for n, p in record["positions"].items()})
        if kind == "tick":
            out.append(_close(frame, robots))
            frame = _frame(record["tick"], positions, report)
        elif kind == "send":
            robots.setdefault(record["sender"], [0, 0])[0] += 1
            frame["messages"].append([record["sender"], record["kind"], record["to"], True])
            frame["sent"] += 1
        elif kind == "rejected":
            _reject(frame, record)
        elif kind in ("delivered", "dropped"):
            _copy(frame, record, robots)
    out.append(_close(frame, robots))
    return [f for f in out if f["tick"] > 0 or f["messages"] or f["copies"]]


def _close(frame: dict[str, Any], robots: dict[str, list[int]]) -> dict[str, Any]:
    """The frame as it ends: every robot's counts so far, drops as a plain dict."""
    frame["robots"] = {name: list(counts) for name, counts in sorted(robots.items())}
    frame["dropped"] = dict(sorted(frame["dropped"].items()))
    return frame


def _frame(
    tick: int,
    positions: dict[str, list[float]],
    report: dict[int, dict[str, Any]],
) -> dict[str, Any]:
    row = report.get(tick, {"tick": tick})
    return {
        "kind": "tick",
        "tick": tick,
        "tick_rate": 0.0,
        "positions": {n: list(p) for n, p in positions.items()},
        "robots": {},  # name -> [sent, received] so far, filled in at _close
        "messages": [],
        "copies": [],
        "links": [],
        "sent": 0,
        "delivered": 0,
        "dropped": Counter(),
        "counters": {
            k: row.get(k, 0) for k in ("messages", "rejected", "copies", "delivered", "dropped")
        },
    }


def _reject(frame: dict[str, Any], record: Record) -> None:
    for message in reversed(frame["messages"]):
        if message[0] == record["sender"]:
            message[3] = False
            break


def _copy(frame: dict[str, Any], record: Record, robots: dict[str, list[int]]) -> None:
    delivered = record["type"] == "delivered"
    outcome = "delivered" if delivered else str(record["reason"])
    copy = {
        "sender": record["sender"],
        "receiver": record["receiver"],
        "seq": record["seq"],
        "outcome": outcome,
    }
    for key in ("distance", "rx_power_dbm"):
        if record.get(key) is not None:
            copy[key] = record[key]
    frame["copies"].append(copy)
    frame["links"].append(
        [record["sender"], record["receiver"], int(delivered), int(not delivered)]
    )
    if delivered:
        frame["delivered"] += 1
        robots.setdefault(record["receiver"], [0, 0])[1] += 1
    else:
        frame["dropped"][outcome] += 1
