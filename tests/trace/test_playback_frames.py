"""trace/playback.py: the frames of a real traced run add up to the trace's totals."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

from commserver.trace.analysis import tables, totals
from commserver.trace.playback import frames
from tests.trace.runs import load, traced_run


async def test_frames_add_up_to_the_report_and_follow_the_ticks(tmp_path: Path) -> None:
    path = tmp_path / "run.trace"
    await traced_run(path, medium=False, ticks=8)
    records = load(path)
    played = frames(records)
    ticks = [r["tick"] for r in records if r["type"] == "tick"]
    assert [f["tick"] for f in played if f["tick"] > 0] == ticks
    whole = totals(tables(records))
    assert sum(f["delivered"] for f in played) == whole["copies"]["delivered"]
    dropped: Counter[str] = Counter()
    for f in played:
        dropped.update(f["dropped"])
    recorded = Counter(r["reason"] for r in records if r["type"] == "dropped")
    assert dropped == recorded
    assert sum(len(f["messages"]) for f in played) == whole["messages"]["accepted"]
    last = played[-1]["robots"]
    assert sum(sent for sent, _ in last.values()) == whole["messages"]["accepted"]
    assert sum(received for _, received in last.values()) == whole["copies"]["delivered"]
