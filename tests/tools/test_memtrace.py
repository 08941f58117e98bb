"""tracemalloc snapshots of a process and the sites that grew between them."""

from __future__ import annotations

import linecache
import tracemalloc
from pathlib import Path

from commserver.tools import memtrace
from commserver.tools.process import launch


def test_the_site_that_grew_is_named_with_its_size(tmp_path: Path) -> None:
    tracemalloc.start()
    try:
        snapshots = memtrace.Snapshots(tmp_path)
        first = snapshots.take(collect=False)
        held = [bytearray(1000) for _ in range(500)]  # about 500 kB at this line
        second = snapshots.take(collect=True)
    finally:
        tracemalloc.stop()
    summary = memtrace.summary([first, second])
    assert [s["collected"] is None for s in summary["snapshots"]] == [True, False]
    top = summary["growth"]["0->1"][0]
    where, line = top.split()[-1].rsplit(":", 1)
    assert where.endswith("test_memtrace.py"), summary["growth"]
    assert "held = " in linecache.getline(__file__, int(line))
    assert float(top.split()[0]) >= 500  # kB
    assert len(held) == 500


def test_a_traced_server_process_writes_snapshots_on_demand(tmp_path: Path) -> None:
    server = launch(tmp_path / "server.log", http=False, trace_dir=tmp_path / "tm")
    try:
        first = server.snapshot(collect=True)
        second = server.snapshot()
    finally:
        assert server.stop() == 0  # the signal handlers left the orderly shutdown alone
    summary = memtrace.summary([first, second])
    assert [s["collected"] is None for s in summary["snapshots"]] == [False, True]
    assert summary["snapshots"][0]["traced_mb"] > 1  # the server's heap, traced from start
    assert len(summary["growth"]["0->1"]) == 15
