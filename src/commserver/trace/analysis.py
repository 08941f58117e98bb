"""A trace as tidy tables, sans I/O: one row per copy, per message, per tick.

The outcomes say what happened to each copy; the distance at send time, which a
queued copy's record does not carry, comes from replaying the inputs (the replay is
identical, ``replay.check``), asking the replayed core's geometry as each outcome is
emitted.  The tables' totals equal the core's ``stats`` (``tests/trace``): a copy the
spatial index ruled out of range without a record is counted in its message's
``skipped`` column.  Not yet: with the shared medium on, a message still waiting in a
transmit queue (``stats``' ``transmitting``) counts here as fanned out.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from commserver.core.outcomes import Outcome
from commserver.protocol import trace as fmt
from commserver.trace.replay import Record, build_core, steps

COPY_COLUMNS = (
    "sent_tick",
    "sender",
    "seq",
    "receiver",
    "copy",
    "outcome",
    "reason",
    "received_tick",
    "delivered_tick",
    "latency",
    "distance",
    "rx_power_dbm",
    "draw",
)
MESSAGE_COLUMNS = (
    "tick",
    "sender",
    "seq",
    "kind",
    "to",
    "size",
    "hash",
    "outcome",
    "reason",
    "copies",
    "skipped",
    "delivered",
)
TICK_COLUMNS = ("tick", "messages", "rejected", "copies", "delivered", "dropped")


@dataclass
class Tables:
    """The tidy tables of one trace, and its header and last stats."""

    header: Record
    copies: list[dict[str, Any]] = field(default_factory=list)
    messages: list[dict[str, Any]] = field(default_factory=list)
    ticks: list[dict[str, Any]] = field(default_factory=list)
    end: Record | None = None


class _Builder:
    def __init__(self, header: Record) -> None:
        self.out = Tables(header)
        self.pending: dict[tuple[str, int, str], list[dict[str, Any]]] = defaultdict(list)
        self.message: dict[tuple[str, int], dict[str, Any]] = {}
        self.core = build_core(header)
        self.distances: list[float | None] = []
        self.core.attach_sink(self._distance)

    def _distance(self, outcome: Outcome) -> None:
        receiver = getattr(outcome, "receiver", None)
        geometry = self.core.geometry
        self.distances.append(geometry.distance(outcome.sender, receiver) if receiver else None)

    def input(self, record: Record) -> None:
        from commserver.trace.replay import apply

        self.distances = []
        apply(self.core, record)
        if record["type"] == "send" and not record.get("failed"):
            row = {c: record.get(c) for c in MESSAGE_COLUMNS}
            row.update(outcome="fanned_out", copies=0, delivered=0)
            row["skipped"] = record.get("skipped", 0)
            self.out.messages.append(row)
            self.message[(record["sender"], record["seq"])] = row

    def outcome(self, record: Record, distance: float | None) -> None:
        kind, key = record["type"], (record["sender"], record["seq"])
        if kind == "rejected":
            row = self.message.get(key)
            if row is not None:
                row.update(outcome="rejected", reason=record["reason"])
            return
        copy_key = (record["sender"], record["seq"], record["receiver"])
        if kind == "queued" or (kind == "dropped" and not self._pending_drop(record)):
            self._new_copy(record, kind, distance)
        elif kind == "delivered":
            self._delivered(copy_key, record)

    def _new_copy(self, record: Record, kind: str, distance: float | None) -> None:
        row = {c: record.get(c) for c in COPY_COLUMNS}
        row.update(sent_tick=record["tick"], distance=record.get("distance", distance))
        row["outcome"] = "pending" if kind == "queued" else "dropped"
        row["copy"] = record.get("copy", 0)
        self.out.copies.append(row)
        message = self.message.get((record["sender"], record["seq"]))
        if message is not None:
            message["copies"] += 1
        if kind == "queued":
            self.pending[(record["sender"], record["seq"], record["receiver"])].append(row)

    def _pending_drop(self, record: Record) -> bool:
        """A drop of a queued copy (a purge, a slow consumer): it updates that row."""
        rows = self.pending.get((record["sender"], record["seq"], record["receiver"]))
        if not rows:
            return False
        row = rows.pop(0)
        row.update(outcome="dropped", reason=record["reason"])
        return True

    def _delivered(self, key: tuple[str, int, str], record: Record) -> None:
        rows = self.pending.get(key) or []
        match = next((r for r in rows if r["received_tick"] == record["received_tick"]), None)
        if match is None:
            return
        rows.remove(match)
        match.update(outcome="delivered", delivered_tick=record["tick"])
        match["latency"] = record["tick"] - match["sent_tick"]
        message = self.message.get((record["sender"], record["seq"]))
        if message is not None:
            message["delivered"] += 1


def tables(records: Sequence[Record]) -> Tables:
    """The copies, messages and ticks tables of a whole trace."""
    builder = _Builder(records[0])
    for record, outcomes in steps(records[1:]):
        builder.input(record)
        distances = builder.distances
        for i, outcome in enumerate(outcomes):
            builder.outcome(outcome, distances[i] if i < len(distances) else None)
    out = builder.out
    out.end = next((r for r in reversed(records) if r["type"] == "end"), None)
    out.ticks = tick_table(out)
    return out


def tick_table(t: Tables) -> list[dict[str, Any]]:
    """Per tick: messages sent (and rejected), copies made, delivered and dropped."""
    rows: dict[int, Counter[str]] = defaultdict(Counter)
    for m in t.messages:
        rows[m["tick"]]["messages"] += 1
        rows[m["tick"]]["rejected"] += m["outcome"] == "rejected"
    for c in t.copies:
        rows[c["sent_tick"]]["copies"] += 1
        if c["outcome"] == "delivered":
            rows[c["delivered_tick"]]["delivered"] += 1
        elif c["outcome"] == "dropped":
            rows[c["sent_tick"]]["dropped"] += 1
    return [{"tick": tick, **{c: rows[tick][c] for c in TICK_COLUMNS[1:]}} for tick in sorted(rows)]


def totals(t: Tables) -> dict[str, Any]:
    """The tables' totals in the shape of the ``stats`` op's messages and copies."""
    rejected = Counter(m["reason"] for m in t.messages if m["outcome"] == "rejected")
    dropped = Counter(c["reason"] for c in t.copies if c["outcome"] == "dropped")
    skipped = sum(m["skipped"] for m in t.messages)
    if skipped:
        dropped["out_of_range"] += skipped
    outcome = Counter(c["outcome"] for c in t.copies)
    return {
        "messages": {
            "accepted": len(t.messages),
            "fanned_out": len(t.messages) - sum(rejected.values()),
            "rejected": dict(sorted(rejected.items())),
        },
        "copies": {
            "created": len(t.copies) + skipped,
            "delivered": outcome["delivered"],
            "pending": outcome["pending"],
            "dropped": dict(sorted(dropped.items())),
        },
    }


assert {"send", "queued", "dropped", "delivered", "rejected"} <= set(fmt.RECORDS)
