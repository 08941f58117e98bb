"""serve --trace: the settings, a path it cannot write, and a trace written off the
loop holding every record the core made (the server's stats agree)."""

from __future__ import annotations

from pathlib import Path

import pytest

from commserver.cli import _parser
from commserver.config import ConfigError, resolve
from commserver.server import CommServer
from commserver.trace.replay import check
from tests.server.harness import make_config
from tests.trace.runs import load, traced_run


def test_trace_and_trace_content_are_settings_like_any_other() -> None:
    args = _parser().parse_args(["serve", "--trace", "run.trace", "--trace-content"])
    assert (args.trace, args.trace_content) == ("run.trace", True)
    assert _parser().parse_args(["serve"]).trace_content is None  # unset: the default wins
    assert resolve({}, environ={}).trace_content is False
    assert resolve({}, environ={"COMMSERVER_TRACE_CONTENT": "yes"}).trace_content is True
    with pytest.raises(ConfigError, match="trace_content: expected true or false"):
        resolve({}, environ={"COMMSERVER_TRACE_CONTENT": "maybe"})


async def test_a_trace_path_it_cannot_write_fails_before_listening(tmp_path: Path) -> None:
    server = CommServer(make_config(trace=str(tmp_path / "missing" / "run.trace")))
    with pytest.raises(OSError, match=r"missing/run\.trace"):
        await server.start()
    assert server.ports == {}
    await server.close()


async def test_many_batches_arrive_whole_and_in_order(tmp_path: Path) -> None:
    path = tmp_path / "run.trace"
    stats = await traced_run(path, radio=False, ticks=30)
    records = load(path)
    assert records[0]["type"] == "header"
    assert records[-1]["type"] == "end"
    delivered = sum(r["type"] == "delivered" for r in records)
    assert delivered == records[-1]["stats"]["copies"]["delivered"]
    assert stats["copies"]["created"] == records[-1]["stats"]["copies"]["created"]
    assert check(records).identical


async def test_a_file_that_fails_mid_run_counts_what_it_lost(tmp_path: Path) -> None:
    # /dev/full accepts the open and refuses every write (ENOSPC): the run goes on and
    # every record not written is counted.
    server = CommServer(make_config(trace="/dev/full"))
    await server.start()
    writer = server.trace
    assert writer is not None
    server.core.register("a", 7)
    writer.flush()
    await server.close()
    assert writer.error is not None
    assert "No space left" in writer.error
    assert (writer.records, writer.lost) == (0, 3)  # header, register, end
