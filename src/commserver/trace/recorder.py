"""TracedCore: the core, recording every input that changes the model, sans I/O.

Each model-changing call appends its input record to ``trace_records`` *before* the
core runs it, so the outcomes it causes (appended by the core's outcome feed, whose
sink is ``trace_records.append``) follow their input, as replay needs them.  A call the
core refuses is kept with ``failed: true`` (replay expects the same refusal).  Calls
made from inside a recorded call (an op that joins a group) are not recorded twice.

The list holds cheap items: input dicts and the core's own outcome objects; turning
them into bytes (``records``) is the writer's job, off the event loop.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

from commserver.core import CommSystem
from commserver.core.outcomes import Dropped
from commserver.core.types import Copy, Kind, Reason, SendResult
from commserver.exceptions import CommServerError
from commserver.protocol import trace as fmt
from commserver.protocol.ops import run_op

OUT_OF_RANGE = Reason.OUT_OF_RANGE


class TracedCore(CommSystem):
    """A CommSystem whose inputs and outcomes land in ``trace_records``."""

    def __init__(self, seed: int = 0, **limits: Any) -> None:
        super().__init__(seed, **limits)
        self.trace_records: list[object] = []
        self._depth = 0  # > 0 inside a recorded call
        self._geometry: dict[str, Any] | None = None  # the last geometry record, to merge
        self.attach_sink(self.trace_records.append)  # every copy on the per-copy path

    def take_records(self) -> list[object]:
        """The items recorded since the last call (to hand to a writer)."""
        items = self.trace_records.copy()
        self.trace_records.clear()  # the same list: the sink stays attached to it
        return items

    def _run(self, record: dict[str, Any], call: Any, *args: Any) -> Any:
        if self._depth:
            return call(*args)
        self._depth += 1
        self.trace_records.append(record)
        try:
            return call(*args)
        except CommServerError:
            record["failed"] = True
            raise
        finally:
            self._depth -= 1

    # --- robots ---------------------------------------------------------------------
    def register(self, name: str, comm_type: int) -> bool:
        record = {"type": "register", "name": name, "comm_type": comm_type}
        return bool(self._run(record, super().register, name, comm_type))

    def disconnect(self, name: str) -> None:
        self._run({"type": "disconnect", "name": name}, super().disconnect, name)

    def enable_metadata(self) -> None:
        self._run({"type": "metadata"}, super().enable_metadata)

    def add_to_group(self, group: str, name: str) -> bool:
        record = {"type": "join", "group": group, "name": name}
        return bool(self._run(record, super().add_to_group, group, name))

    def remove_from_group(self, group: str, name: str) -> bool:
        record = {"type": "leave", "group": group, "name": name}
        return bool(self._run(record, super().remove_from_group, group, name))

    def run_op(self, op: str, args: Mapping[str, Any]) -> object:
        """A control op by name (``protocol/ops.py``); ``record_op`` records it."""
        return run_op(self, op, args)

    def record_op(self, op: str, args: dict[str, Any], call: Callable[[], object]) -> object:
        """Run a checked, model-changing op (``protocol.ops.run_op`` calls this on a
        traced core, whoever runs the op: a panel, a scenario's timeline, a test)."""
        return self._run({"type": "op", "op": op, "args": args}, call)

    # --- the hot path: sends and deliveries -------------------------------------------
    def send(self, sender: str, kind: Kind, to: str, content: object) -> SendResult:
        if self._depth:
            return super().send(sender, kind, to, content)
        records = self.trace_records
        record = {"type": "send", "tick": self.tick, "sender": sender, "kind": kind.value}
        record["to"], record["content"] = to, content  # content made bytes by the writer
        start = len(records)
        records.append(record)
        try:
            result = super().send(sender, kind, to, content)
        except CommServerError:
            record["failed"] = True
            raise
        record["seq"] = self._state.robots[sender].next_seq - 1
        skipped = result.dropped.get(OUT_OF_RANGE)
        if skipped:  # the spatial index's out-of-range copies have no record each
            listed = sum(
                1
                for item in records[start:]
                if type(item) is Dropped and item.reason is OUT_OF_RANGE
            )
            if skipped > listed:
                record["skipped"] = skipped - listed
        return result

    def take_due(self, name: str, limit: int | None = None) -> list[Copy]:
        if self._depth:
            return super().take_due(name, limit)
        records = self.trace_records
        record: dict[str, Any] = {"type": "take", "name": name}
        records.append(record)
        copies = super().take_due(name, limit)
        if not copies:
            records.pop()  # nothing changed; nothing was emitted after it
        elif super().has_due(name):
            record["limit"] = len(copies)  # it took part of what was due
        return copies

    def drop_due(self, name: str, reason: Reason) -> int:
        record = {"type": "drop_due", "name": name, "reason": reason.value}
        return int(self._run(record, super().drop_due, name, reason))

    # --- the world --------------------------------------------------------------------
    def update_geometry(
        self,
        distances: Iterable[Sequence[object]] = (),
        positions: Mapping[str, object] | None = None,
        obstructions: Iterable[object] | None = None,
    ) -> None:
        distances = distances if isinstance(distances, list | tuple) else list(distances)
        if obstructions is not None and not isinstance(obstructions, list | tuple):
            obstructions = list(obstructions)
        record: dict[str, Any] = {"type": "geometry"}
        if distances:
            record["distances"] = distances
        if positions:
            record["positions"] = positions
        if obstructions:
            record["obstructions"] = obstructions
        self._geometry = None
        self._run(record, super().update_geometry, distances, positions, obstructions)
        self._geometry = record

    def advance(self, tick: int) -> list[str]:
        if self._depth:
            return super().advance(tick)
        records = self.trace_records
        geometry = self._geometry
        self._geometry = None
        if geometry is not None and records and records[-1] is geometry:
            geometry["type"], geometry["tick"] = "tick", tick  # the tick frame's geometry
            record = geometry
        else:
            record = {"type": "tick", "tick": tick}
            records.append(record)
        # Recorded before it runs: the medium resolves the tick inside advance, and its
        # outcomes must follow the tick record (replay applies the same geometry first).
        self._depth += 1
        try:
            return super().advance(tick)
        except CommServerError:
            record["failed"] = True
            raise
        finally:
            self._depth -= 1


def encode_item(item: object, content: bool) -> bytes:
    """An item of ``trace_records`` as its framed record (the writer's thread)."""
    if isinstance(item, dict):
        return fmt.encode_record(send_record(item, content) if item["type"] == "send" else item)
    return fmt.encode_outcome(item)  # type: ignore[arg-type]


def to_record(item: object, content: bool) -> dict[str, Any]:
    """An item of ``trace_records`` as its trace record (``protocol/trace.md``)."""
    if isinstance(item, dict):
        if item.get("type") == "send":
            return send_record(item, content)
        return item
    return fmt.outcome_record(item)  # type: ignore[arg-type]


def send_record(item: Mapping[str, Any], content: bool) -> dict[str, Any]:
    """A send with its content's size and hash, or the content itself."""
    record = dict(item)
    data = fmt.content_bytes(record.pop("content"))
    record["size"] = len(data)
    if content:
        record["content"] = data
    else:
        record["hash"] = fmt.content_hash(data)
    return record


def header(
    core: CommSystem,
    config: Mapping[str, Any],
    content: bool,
    limits: Mapping[str, Any],
    created: str | None = None,
) -> dict[str, Any]:
    """The first record: what a replay needs to build the same core (``created``: the
    caller's UTC timestamp; the model keeps no clock)."""
    record = {
        "type": "header",
        "format": fmt.FORMAT,
        "version": fmt.VERSION,
        "seed": core.seed,
        "content": "full" if content else "hash",
        "config": dict(config),
        "radio": dict(core.profile) if core.profile is not None else None,
        "limits": dict(limits),
    }
    if created is not None:
        record["created"] = created
    return record


def records_of(core: TracedCore, first: Mapping[str, Any], content: bool = False) -> list[Any]:
    """A whole in-memory trace (header, what ``core`` recorded, end), as a reader of the
    file would get it: for runs without a server (tests, batch runs)."""
    end = {"type": "end", "tick": core.tick, "stats": core.snapshot_stats()}
    data = [fmt.encode_record(first), *(encode_item(i, content) for i in core.take_records())]
    return fmt.decode_records(b"".join([*data, fmt.encode_record(end)]))
