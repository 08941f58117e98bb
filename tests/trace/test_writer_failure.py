"""Issue 23 items 2, 16 (trace show | head), 21 and 22: the trace writer never dies
silently, a cut trace never replays as identical, a removed world's trace is never
overwritten, and the largest accepted delays still serialize."""

from __future__ import annotations

import asyncio
import pathlib
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from commserver.protocol import trace as fmt
from commserver.trace.replay import check
from tests.server.harness import WAIT, Sim, running, until
from tests.trace.runs import load, traced_run

PYTHON = [sys.executable, "-m", "commserver"]


async def _trace_event(sim: Sim, panel: Any) -> dict[str, Any]:
    """The panel's next ``trace`` event (ticks and robot events pass by)."""

    async def wait() -> dict[str, Any]:
        while (event := await panel.next_event())["kind"] != "trace":
            pass
        return event  # type: ignore[no-any-return]

    return await asyncio.wait_for(wait(), WAIT)


async def test_a_full_disk_is_reported_while_running_not_only_at_stop(
    caplog: pytest.LogCaptureFixture,
) -> None:
    # /dev/full takes the open and refuses every write (ENOSPC): the header fails.
    async with running(trace="/dev/full") as sim:
        panel = await sim.control()
        await sim.robot("a")

        async def failed() -> bool:
            state = (await panel.request("get_config"))["trace_state"]
            return bool(state["state"] == "failed")

        await until(failed)
        state = (await panel.request("get_config"))["trace_state"]
        assert state["path"] == "/dev/full"
        assert "No space left on device" in state["error"]
        stats = await panel.request("stats")
        assert stats["trace_state"]["state"] == "failed"
        assert stats["server"]["counters"]["errors.trace_failed"] == 1
        running_log = caplog.text  # the suite routes in-process servers' logs to logging
        assert "trace_failed" in running_log  # logged when it happened, before any stop
        assert "trace_stopped" not in running_log


async def _failing_run(path: Path) -> None:
    """A traced run whose writer meets a record it cannot encode (an int past 64 bits:
    issue 23 item 2's overflow, which the bounds now keep out of every real record)."""
    async with running(trace=str(path)) as sim:
        panel = await sim.control()
        await panel.subscribe()
        await sim.robot("a")
        await sim.step()
        writer = sim.server.trace
        assert writer is not None
        sim.server.core.trace_records.append({"type": "op", "op": "x", "args": {"n": 2**70}})  # type: ignore[attr-defined]
        writer.flush()
        event = await _trace_event(sim, panel)
        assert "OverflowError" in event["error"]
        await sim.step()  # recorded after the failure: counted, never written
        state = (await panel.request("get_config"))["trace_state"]
        assert state["state"] == "failed"


async def test_a_record_it_cannot_encode_stops_the_trace_with_a_last_record_saying_why(
    tmp_path: Path,
) -> None:
    path = tmp_path / "run.trace"
    await _failing_run(path)
    records = load(path)
    assert records[0]["type"] == "header"
    last = records[-1]
    assert last["type"] == "stopped"
    assert "OverflowError" in last["error"]
    assert last["records"] == len(records) - 1
    assert "end" not in {r["type"] for r in records}
    result = check(records)
    assert not result.identical
    assert result.cut is not None
    assert "stopped" in result.cut


def _replay(path: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*PYTHON, "trace", "replay", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )


async def test_replay_of_a_stopped_trace_says_so_and_exits_non_zero(tmp_path: Path) -> None:
    path = tmp_path / "run.trace"
    await _failing_run(path)
    done = _replay(path)
    assert done.returncode == 3, done
    assert "identical" not in done.stdout
    assert "stopped at tick" in done.stderr


async def test_replay_of_a_trace_cut_before_its_end_says_so_and_exits_non_zero(
    tmp_path: Path,
) -> None:
    path = tmp_path / "run.trace"
    await traced_run(path, ticks=4)
    records = load(path)
    assert records[-1]["type"] == "end"
    cut = tmp_path / "cut.trace"
    cut.write_bytes(fmt.encode_records(records[:-1]))  # the end record lost, as in a crash
    done = _replay(cut)
    assert done.returncode == 3, done
    assert "identical" not in done.stdout
    assert "no end record" in done.stderr
    assert _replay(path).returncode == 0  # the whole one still replays identical


async def test_a_failed_set_aside_never_lets_a_new_world_overwrite_the_old_trace(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "run.trace"

    def refuse(self: Path, target: Any) -> Path:
        raise PermissionError(1, "Operation not permitted", str(self))

    async with running(trace=str(path)) as sim:
        panel = await sim.control()
        await panel.request("create_world", name="w", seed=4)
        await panel.request("set_delay", delay=1)  # in default: a record of its own
        monkeypatch.setattr(pathlib.Path, "rename", refuse)
        await panel.request("remove_world", name="w")
        monkeypatch.undo()
        await asyncio.wait_for(_closed(sim), WAIT)
        old = (tmp_path / "run.trace.w").read_bytes()
        await panel.request("create_world", name="w", seed=5)
    assert (tmp_path / "run.trace.w").read_bytes() == old  # never truncated
    kept, fresh = load(tmp_path / "run.trace.w"), load(tmp_path / "run.trace.w.1")
    assert (kept[0]["seed"], kept[-1]["type"]) == (4, "end")
    assert (fresh[0]["seed"], fresh[-1]["type"]) == (5, "end")


async def _closed(sim: Sim) -> None:
    """Until the removed world's trace is finished (its close ran in the background)."""
    while sim.server.traces.closing:
        await asyncio.gather(*sim.server.traces.closing)


async def test_the_largest_accepted_delays_and_propagation_serialize_and_replay(
    tmp_path: Path,
) -> None:
    """Item 2's recipe at the new bounds: the due tick is finite and fits 64 bits."""
    path = tmp_path / "run.trace"
    async with running(trace=str(path)) as sim:
        await sim.robot("a")
        await sim.robot("b")
        sim.env = await sim.environment()
        await sim.env.update(distances=[["a", "b", 1e12]])
        panel = await sim.control()
        await panel.request("set_delay", delay=10**12)
        await panel.request("set_robot_delay", robot1="a", robot2="b", delay=10**12)
        await panel.request("set_propagation", params={"speed": 1e-6})
        await panel.request("set_jitter", params={"amount": 1e12, "kind": "normal"})
        await sim.robots["a"].send("b", "far future")
        await sim.step()
        assert (await panel.request("stats"))["copies"]["pending"] == 1
        assert (await panel.request("get_config"))["trace_state"]["state"] == "writing"
    records = load(path)
    (queued,) = [r for r in records if r["type"] == "queued"]
    assert 2 * 10**12 + 10**18 <= queued["received_tick"] < 2**63
    assert records[-1]["type"] == "end"
    assert check(records).identical


def test_trace_show_into_a_closed_pipe_ends_quietly(tmp_path: Path) -> None:
    path = tmp_path / "run.trace"
    asyncio.run(traced_run(path, ticks=12))
    show = subprocess.Popen(
        [*PYTHON, "trace", "show", str(path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    assert show.stdout is not None
    assert show.stdout.readline()  # one line read, then the reader goes away (| head -1)
    show.stdout.close()
    _out, err = show.communicate(timeout=60)
    assert show.returncode in (0, 141)
    assert err == b""
