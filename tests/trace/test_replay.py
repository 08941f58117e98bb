"""Replay: a real traced run replays identically (every radio model on, a robot
resuming mid-run, content kept or hashed), and a what-if whose answer is known."""

from __future__ import annotations

from pathlib import Path

import pytest

from commserver.core import Kind
from commserver.trace.recorder import TracedCore, header, records_of
from commserver.trace.replay import Change, check, counterfactual
from tests.trace.runs import load, traced_run


@pytest.mark.parametrize("content", [False, True], ids=["hash", "content"])
async def test_a_run_with_every_model_on_and_a_resume_replays_identically(
    tmp_path: Path, content: bool
) -> None:
    path = tmp_path / "run.trace"
    await traced_run(path, trace_content=content)
    records = load(path)
    types = {r["type"] for r in records}
    assert {"queued", "dropped", "delivered", "rejected", "op", "tick", "join"} <= types
    registers = [r["name"] for r in records if r["type"] == "register"]
    assert registers.count("d") == 2  # registered, then resumed mid-run
    reasons = {r["reason"] for r in records if r["type"] == "dropped"}
    assert {"blocked", "ramp_loss", "burst_loss", "lost"} <= reasons
    assert any(r["type"] == "queued" and r["copy"] == 1 for r in records)  # duplicates
    sends = [r for r in records if r["type"] == "send"]
    assert all(("content" in r) == content and ("hash" in r) != content for r in sends)
    result = check(records)
    assert (result.identical, result.first) == (True, None)
    assert result.outcomes == sum(
        r["type"] in {"queued", "dropped", "delivered", "rejected"} for r in records
    )


async def test_a_changed_outcome_is_found_and_named(tmp_path: Path) -> None:
    path = tmp_path / "run.trace"
    await traced_run(path, radio=False, ticks=3)
    records = load(path)
    i = next(i for i, r in enumerate(records) if r["type"] == "delivered")
    records[i] = {**records[i], "received_tick": records[i]["received_tick"] + 1}
    result = check(records)
    assert result.mismatches == 1
    assert result.first is not None
    assert "delivered" in result.first


def pair_run() -> list[dict[str, object]]:
    """Four robots broadcasting for 30 ticks; the pair (a, b) at 50 %, the rest 100 %."""
    core = TracedCore(seed=7)
    first = header(core, {}, False, {})
    for name in "abcd":
        core.register(name, 7)
    core.run_op("set_robot_delivery_prob", {"robot1": "a", "robot2": "b", "prob": 50})
    core.run_op("set_robot_delivery_prob", {"robot1": "c", "robot2": "d", "prob": 70})
    for tick in range(1, 31):
        for name in "abcd":
            core.send(name, Kind.BROADCAST, "broadcast", tick)
        core.advance(tick)
        for name in "abcd":
            core.take_due(name)
    return records_of(core, first)


def test_raising_a_pairs_probability_to_100_gains_exactly_the_copies_it_lost() -> None:
    records = pair_run()
    lost = [
        r for r in records if r["type"] == "dropped" and {r["sender"], r["receiver"]} == {"a", "b"}
    ]
    assert lost
    assert all(r["reason"] == "lost" for r in lost)
    change = Change("set_robot_delivery_prob", {"robot1": "a", "robot2": "b", "prob": 100})
    diff = counterfactual(records, [change])
    assert diff.gained == {"lost": len(lost)}
    assert sum(diff.lost.values()) == 0
    expected_links = {("a", "b"): 0, ("b", "a"): 0}
    for r in lost:
        expected_links[(str(r["sender"]), str(r["receiver"]))] += 1
    assert dict(diff.gained_links) == {k: v for k, v in expected_links.items() if v}
    assert diff.delivered_after == diff.delivered_before + len(lost)
    assert diff.overridden == 1  # the trace's own 50 % for that pair is pinned away
    assert check(diff.records).identical  # the counterfactual trace replays itself


def test_a_change_from_a_tick_on_gains_only_that_ticks_and_later_copies() -> None:
    records = pair_run()
    change = Change("set_robot_delivery_prob", {"robot1": "a", "robot2": "b", "prob": 100}, 20)
    lost_from_20 = [
        r
        for r in records
        if r["type"] == "dropped"
        and {r["sender"], r["receiver"]} == {"a", "b"}
        and int(str(r["tick"])) >= 20
    ]
    diff = counterfactual(records, [change])
    assert diff.gained == {"lost": len(lost_from_20)}
    assert check(diff.records).identical


def test_every_model_changing_op_is_recorded_whoever_runs_it() -> None:
    # protocol.ops.run_op records on a traced core: a panel, a scenario's timeline
    # or a test calling it directly; read-only ops change nothing and are left out.
    from commserver.exceptions import InvalidArgumentError
    from commserver.protocol.ops import run_op

    core = TracedCore()
    core.register("a", 7)
    run_op(core, "set_delay", {"delay": 2})
    run_op(core, "stats", {})
    with pytest.raises(InvalidArgumentError):
        run_op(core, "set_delay", {"delay": -1})
    records = records_of(core, header(core, {}, False, {}))
    ops = [(r["args"], r.get("failed", False)) for r in records if r["type"] == "op"]
    assert ops == [({"delay": 2}, False), ({"delay": -1}, True)]
    assert check(records).identical
