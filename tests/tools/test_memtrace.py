"""tracemalloc snapshots of a process and the sites that grew between them."""

from __future__ import annotations

import tracemalloc
from pathlib import Path

from commserver.tools import memtrace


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
    assert "test_memtrace.py:16" in top, summary["growth"]
    assert float(top.split()[0]) >= 500  # kB
    assert len(held) == 500
