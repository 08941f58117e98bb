"""Replay a trace's inputs through a fresh core, sans I/O: identity, and "what if".

Every draw is keyed per decision (seed, sender, seq, receiver), so the same inputs in
the same order give the same outcomes however the original frames interleaved on the
wire: ``check`` compares each replayed outcome with the recorded one, byte for byte.
``counterfactual`` applies changed parameters (control ops) from the start or from a
tick, runs the same inputs, and says which deliveries were gained and lost, by the
reason the copy was dropped (in the run where it was not delivered) and by link.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import msgspec

from commserver.core import CommSystem
from commserver.core.types import Kind, Reason
from commserver.exceptions import CommServerError, ProtocolError
from commserver.protocol import trace as fmt
from commserver.protocol.ops import run_op
from commserver.quoting import quote

Record = dict[str, Any]
CopyKey = tuple[str, int, str]  # sender, seq, receiver
VALUE_ARGS = frozenset({"prob", "delay", "range", "params", "enabled"})  # what an op sets


@dataclass(frozen=True, slots=True)
class Change:
    """A control op applied by the replay: from the start (``at`` None) or once the
    clock reaches tick ``at`` (sends of that tick and later see it)."""

    op: str
    args: Mapping[str, Any]
    at: int | None = None

    def record(self) -> Record:
        """The op as a trace input record."""
        return {"type": "op", "op": self.op, "args": dict(self.args)}

    def pins(self, record: Record) -> bool:
        """True when ``record`` sets the value this change set (the same op and target):
        once the change applies, the trace's own setting of it is left out, so the
        change holds for the rest of the run."""
        if record["type"] != "op" or record["op"] != self.op:
            return False
        target = {k: v for k, v in self.args.items() if k not in VALUE_ARGS}
        theirs = {k: v for k, v in record["args"].items() if k not in VALUE_ARGS}
        return len(target) < len(self.args) and target == theirs


def build_core(header: Mapping[str, Any]) -> CommSystem:
    """A fresh core as the trace's header describes it: seed, limits, radio profile."""
    core = CommSystem(header["seed"], **header.get("limits", {}))
    if header.get("radio"):
        core.load_radio_profile(header["radio"])
    return core


def _send(core: CommSystem, r: Record) -> None:
    content = r.get("content")
    body = msgspec.Raw(content) if content is not None else bytes(r["size"])  # same size
    core.send(r["sender"], Kind(r["kind"]), r["to"], body)


def _geometry(core: CommSystem, r: Record) -> None:
    core.update_geometry(r.get("distances") or (), r.get("positions"), r.get("obstructions"))


def _tick(core: CommSystem, r: Record) -> None:
    if "distances" in r or "positions" in r or "obstructions" in r:
        _geometry(core, r)
    core.advance(r["tick"])


APPLY: dict[str, Callable[[CommSystem, Record], object]] = {
    "register": lambda c, r: c.register(r["name"], r["comm_type"]),
    "disconnect": lambda c, r: c.disconnect(r["name"]),
    "metadata": lambda c, r: c.enable_metadata(),
    "join": lambda c, r: c.add_to_group(r["group"], r["name"]),
    "leave": lambda c, r: c.remove_from_group(r["group"], r["name"]),
    "send": _send,
    "geometry": _geometry,
    "tick": _tick,
    "take": lambda c, r: c.take_due(r["name"], r.get("limit")),
    "drop_due": lambda c, r: c.drop_due(r["name"], Reason(r["reason"])),
    "op": lambda c, r: run_op(c, r["op"], dict(r["args"])),
}
assert set(APPLY) == fmt.INPUTS  # one table of record types: every input replays


def apply(core: CommSystem, record: Record) -> bool:
    """Run one input; False when the core refused it (as a ``failed`` one was)."""
    try:
        APPLY[record["type"]](core, record)
    except CommServerError:
        return False
    return True


def steps(records: Iterable[Record]) -> Iterator[tuple[Record, list[Record]]]:
    """Each input with the outcome records that follow it (header and end skipped)."""
    current: Record | None = None
    outcomes: list[Record] = []
    for record in records:
        kind = record["type"]
        if kind in fmt.OUTCOMES:
            if current is None:
                raise ProtocolError("an outcome record before any input", code="bad_trace")
            outcomes.append(record)
        elif kind in fmt.INPUTS:
            if current is not None:
                yield current, outcomes
            current, outcomes = record, []
    if current is not None:
        yield current, outcomes


class Runner:
    """A fresh core fed one input at a time; ``feed`` returns the outcomes it caused."""

    def __init__(self, header: Mapping[str, Any]) -> None:
        self.core = build_core(header)
        self._produced: list[Record] = []
        self.core.attach_sink(lambda o: self._produced.append(fmt.outcome_record(o)))

    def feed(self, record: Record) -> tuple[bool, list[Record]]:
        """Apply one input; (accepted, its outcomes)."""
        ok = apply(self.core, record)
        produced, self._produced = self._produced, []
        return ok, produced


@dataclass
class Check:
    """The result of an identity replay."""

    inputs: int = 0
    outcomes: int = 0
    mismatches: int = 0
    first: str | None = None  # the first difference, for a person
    cut: str | None = None  # why the trace is not whole (no ``end`` record), if it is not

    @property
    def identical(self) -> bool:
        """True when every outcome (and every refusal) was the same, over a whole trace:
        a cut trace is never identical, what it lost cannot be compared."""
        return self.mismatches == 0 and self.cut is None


def cut_reason(records: Sequence[Record]) -> str | None:
    """Why a trace is cut short, or None when its last record is ``end``."""
    last = records[-1] if records else {"type": None}
    if last["type"] == "end":
        return None
    if last["type"] == "stopped":
        return (
            f"the trace stopped at tick {last.get('tick')} after {last.get('records')} "
            f"records: {quote(last.get('error'))}"
        )
    return "the trace has no end record: it was cut short (a crash, or a writer that failed)"


def check(records: Sequence[Record]) -> Check:
    """Replay the inputs and compare every outcome, byte for byte."""
    runner, result = Runner(records[0]), Check(cut=cut_reason(records))
    for number, (record, expected) in enumerate(steps(records[1:]), start=1):
        ok, produced = runner.feed(record)
        result.inputs += 1
        result.outcomes += len(expected)
        same = ok == (not record.get("failed")) and [fmt.encode_record(r) for r in produced] == [
            fmt.encode_record(r) for r in expected
        ]
        if not same:
            result.mismatches += 1
            if result.first is None:
                result.first = (
                    f"input {number} ({record['type']} at tick {runner.core.tick}): "
                    f"recorded {expected!r}{' refused' if record.get('failed') else ''}, "
                    f"replayed {produced!r}{'' if ok else ' refused'}"
                )
    return result


@dataclass
class Difference:
    """Deliveries gained and lost by a counterfactual, by reason and by link."""

    delivered_before: int = 0
    delivered_after: int = 0
    gained: Counter[str] = field(default_factory=Counter)  # by the original drop reason
    lost: Counter[str] = field(default_factory=Counter)  # by the counterfactual's reason
    gained_links: Counter[tuple[str, str]] = field(default_factory=Counter)
    lost_links: Counter[tuple[str, str]] = field(default_factory=Counter)
    refused_inputs: int = 0  # inputs the changed core refused that the original took
    overridden: int = 0  # the trace's own ops left out: they set what a change pins
    records: list[Record] = field(default_factory=list)  # the counterfactual trace


def counterfactual(records: Sequence[Record], changes: Sequence[Change]) -> Difference:
    """Run the inputs with ``changes`` applied; compare the deliveries."""
    header = dict(records[0])
    header["changes"] = [{"op": c.op, "args": dict(c.args), "at": c.at} for c in changes]
    runner, out = Runner(header), Difference(records=[header])
    pending = sorted(changes, key=lambda c: -1 if c.at is None else c.at)
    pending = _apply_due(runner, pending, None, out)
    applied: list[Change] = [c for c in changes if c.at is None]
    for record, _expected in steps(records[1:]):
        if any(c.pins(record) for c in applied):
            out.overridden += 1
            continue
        ok, produced = runner.feed(record)
        if not ok and not record.get("failed"):
            out.refused_inputs += 1
        out.records.append(_marked(record, ok))
        out.records.extend(produced)
        if record["type"] == "tick":
            pending = _apply_due(runner, pending, runner.core.tick, out)
            applied = [c for c in changes if c not in pending]
    after = [r for r in out.records if r["type"] in fmt.OUTCOMES]
    _compare([r for r in records if r["type"] in fmt.OUTCOMES], after, out)
    stats = runner.core.snapshot_stats()
    out.records.append({"type": "end", "tick": runner.core.tick, "stats": stats})
    return out


def _marked(record: Record, ok: bool) -> Record:
    marked = {k: v for k, v in record.items() if k != "failed"}
    if not ok:
        marked["failed"] = True
    return marked


def _apply_due(
    runner: Runner, pending: list[Change], tick: int | None, out: Difference
) -> list[Change]:
    """Apply the changes due at ``tick`` (None: the ones from the start)."""
    left = []
    for change in pending:
        if change.at is None if tick is None else (change.at is not None and change.at <= tick):
            ok, produced = runner.feed(change.record())
            if not ok:
                raise ProtocolError(f"--set {change.op}: the core refused it", code="bad_change")
            out.records.append(change.record())
            out.records.extend(produced)
        else:
            left.append(change)
    return left


def _delivered(outcomes: Iterable[Record]) -> Counter[CopyKey]:
    return Counter(
        (r["sender"], r["seq"], r["receiver"]) for r in outcomes if r["type"] == "delivered"
    )


def _drop_reasons(outcomes: Iterable[Record]) -> dict[CopyKey, str]:
    return {
        (r["sender"], r["seq"], r["receiver"]): r["reason"]
        for r in outcomes
        if r["type"] == "dropped"
    }


def _compare(before: list[Record], after: list[Record], out: Difference) -> None:
    was, now = _delivered(before), _delivered(after)
    out.delivered_before, out.delivered_after = sum(was.values()), sum(now.values())
    why_not_before, why_not_after = _drop_reasons(before), _drop_reasons(after)
    for key, count in (now - was).items():
        out.gained[why_not_before.get(key, "not_sent")] += count
        out.gained_links[(key[0], key[2])] += count
    for key, count in (was - now).items():
        out.lost[why_not_after.get(key, "pending")] += count
        out.lost_links[(key[0], key[2])] += count
