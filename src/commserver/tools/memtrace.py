"""Where a server process's memory goes: tracemalloc snapshots on demand (a debug aid).

``python -m commserver.tools.memtrace DIR serve ...`` runs ``commserver serve ...``
with a SIGUSR1 handler that writes a tracemalloc snapshot to ``DIR/snap-N.pickle``
and its figures (traced bytes, gc counts, RSS) to ``DIR/snap-N.json``; SIGUSR2 does
the same after a full ``gc.collect()``, which tells garbage that waits for the
collector from memory that is really held.  The fuzzer's and the soak's
``--tracemalloc`` start the server this way (tracing itself is switched on by
``PYTHONTRACEMALLOC``, so imports are traced too) and print the allocation sites that
grew between two snapshots.  It is not part of any protocol: nothing but a local
signal reaches it.
"""

from __future__ import annotations

import gc
import json
import os
import signal
import sys
import tracemalloc
from pathlib import Path
from types import FrameType
from typing import Any

IGNORED = ("<frozen importlib._bootstrap>", "<frozen importlib._bootstrap_external>", "<unknown>")


def rss_mb() -> float:
    """This process's resident memory in MB (from /proc)."""
    pages = int(Path("/proc/self/statm").read_text().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 1e6


class Snapshots:
    """Writes numbered snapshots into a directory, each with its figures."""

    def __init__(self, directory: Path) -> None:
        self.directory = directory
        self.number = 0

    def take(self, collect: bool) -> Path:
        """Write snapshot N (after a full collection if ``collect``); its JSON's path."""
        collected = gc.collect() if collect else None
        snapshot = tracemalloc.take_snapshot().filter_traces(
            [tracemalloc.Filter(False, name) for name in IGNORED]
        )
        stem = self.directory / f"snap-{self.number}"
        self.number += 1
        snapshot.dump(str(stem.with_suffix(".pickle")))
        traced, peak = tracemalloc.get_traced_memory()
        figures: dict[str, Any] = {
            "traced_mb": round(traced / 1e6, 2),
            "traced_peak_mb": round(peak / 1e6, 2),
            "rss_mb": round(rss_mb(), 1),
            "gc_count": gc.get_count(),
            "gc_threshold": gc.get_threshold(),
            "gc_objects": len(gc.get_objects()),
            "allocated_blocks": sys.getallocatedblocks(),
            "collected": collected,
        }
        partial = stem.with_suffix(".json.part")
        partial.write_text(json.dumps(figures))
        partial.rename(stem.with_suffix(".json"))  # the reader waits for the whole file
        return stem.with_suffix(".json")


def install(directory: Path) -> None:
    """SIGUSR1: a snapshot; SIGUSR2: a snapshot after a full collection."""
    directory.mkdir(parents=True, exist_ok=True)
    snapshots = Snapshots(directory)

    def handler(signum: int, _frame: FrameType | None) -> None:
        snapshots.take(collect=signum == signal.SIGUSR2)

    signal.signal(signal.SIGUSR1, handler)
    signal.signal(signal.SIGUSR2, handler)


def growth(before: Path, after: Path, top: int = 15) -> list[str]:
    """The ``top`` allocation sites (file:line) that grew most between two snapshots."""
    old = tracemalloc.Snapshot.load(str(before))
    new = tracemalloc.Snapshot.load(str(after))
    lines = []
    for stat in new.compare_to(old, "lineno")[:top]:
        frame = stat.traceback[0]
        lines.append(
            f"{stat.size_diff / 1e3:+10.1f} kB {stat.count_diff:+8d} blocks  "
            f"{_short(frame.filename)}:{frame.lineno}"
        )
    return lines


def summary(snapshots: list[Path]) -> dict[str, Any]:
    """Each snapshot's figures and the sites that grew from the first to each later one
    (the JSON paths ``ServerProcess.snapshot`` returned, in order)."""
    figures = [json.loads(path.read_text()) for path in snapshots]
    first = snapshots[0].with_suffix(".pickle")
    return {
        "snapshots": figures,
        "growth": {
            f"{0}->{i}": growth(first, path.with_suffix(".pickle"))
            for i, path in enumerate(snapshots[1:], 1)
        },
    }


def _short(filename: str) -> str:
    for marker in ("/site-packages/", "/src/", "/lib/python3"):
        if marker in filename:
            return filename.split(marker, 1)[1]
    return filename


def main(argv: list[str]) -> int:
    """``DIR`` then the ``commserver`` command line."""
    install(Path(argv[0]))
    from commserver.cli import main as commserver_main

    return commserver_main(argv[1:])


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
