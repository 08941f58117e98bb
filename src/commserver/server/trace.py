"""The trace file writer at the server's edge: batches encoded and written off the loop.

The core (``trace.recorder.TracedCore``) appends cheap items to a list; at the end of
each tick, and every ``FLUSH_SECONDS`` when no tick comes, the server hands the list
to this writer's thread, which encodes the records and writes them.  The event loop
only swaps a list and puts it on a queue: it never waits for the disk.
"""

from __future__ import annotations

import asyncio
import contextlib
import queue
import threading
from collections.abc import Mapping
from pathlib import Path
from typing import Any, BinaryIO

import structlog

from commserver.trace.recorder import TracedCore, encode_item

log = structlog.get_logger("commserver")
FLUSH_SECONDS = 0.25


class TraceWriter:
    """One trace file, written by one thread from a queue of batches."""

    def __init__(self, core: TracedCore, path: str | Path, content: bool) -> None:
        self.core, self.path, self.content = core, Path(path), content
        self.records = 0
        self.bytes = 0
        self.batches = 0
        self.lost = 0  # records not written because the file failed
        self.error: str | None = None
        self._queue: queue.SimpleQueue[list[object] | None] = queue.SimpleQueue()
        self._file: BinaryIO | None = None
        self._thread: threading.Thread | None = None
        self._timer: asyncio.Task[None] | None = None

    def start(self, first: Mapping[str, Any]) -> None:
        """Open the file (an OSError names it), write the header, start the thread."""
        self._file = self.path.open("wb")
        self._queue.put([dict(first)])
        self._thread = threading.Thread(target=self._write_all, name="trace-writer", daemon=True)
        self._thread.start()
        self._timer = asyncio.get_running_loop().create_task(self._flush_now_and_then())

    @property
    def started(self) -> bool:
        """Whether ``start`` opened the file (a fleet worker never does)."""
        return self._file is not None

    def flush(self) -> None:
        """Hand what the core recorded to the thread (the loop does no I/O here)."""
        if self.core.trace_records:
            self._queue.put(self.core.take_records())

    async def close(self) -> None:
        """Flush, write the ``end`` record, and wait (in a thread) for the file."""
        if self._timer is not None:
            self._timer.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._timer
        self.flush()
        stats = self.core.snapshot_stats()
        self._queue.put([{"type": "end", "tick": self.core.tick, "stats": stats}])
        self._queue.put(None)
        if self._thread is not None:
            await asyncio.to_thread(self._thread.join)
        if self.error is not None:
            log.error("trace_failed", error=self.error, written=self.records, lost=self.lost)
        else:
            log.info("trace_written", path=str(self.path), records=self.records, bytes=self.bytes)

    def backlog(self) -> int:
        """Batches handed over and not yet written."""
        return self._queue.qsize()

    async def _flush_now_and_then(self) -> None:
        while True:
            await asyncio.sleep(FLUSH_SECONDS)
            self.flush()

    def _write_all(self) -> None:
        assert self._file is not None
        content, out = self.content, self._file
        try:
            self._write_batches(out, content)
        finally:
            try:
                out.close()
            except OSError as exc:  # the last buffered bytes did not fit either
                self.error = self.error or f"{self.path}: {exc.strerror or exc}"

    def _write_batches(self, out: BinaryIO, content: bool) -> None:
        while (batch := self._queue.get()) is not None:
            if self.error is not None:  # the file failed: count what is not written
                self.lost += len(batch)
                continue
            data = b"".join([encode_item(item, content) for item in batch])
            try:
                out.write(data)
                out.flush()  # a reader tailing the file sees whole batches
            except OSError as exc:  # a full disk: the run goes on, the loss is counted
                self.error = f"{self.path}: {exc.strerror or exc}"
                self.lost += len(batch)
                continue
            self.records += len(batch)
            self.bytes += len(data)
            self.batches += 1


def set_aside(writer: TraceWriter) -> None:
    """Rename a removed world's trace ``FILE.<world>`` to ``FILE.<world>.<n>``, the
    first free ``n`` from 1, while its writer finishes it: the open handle follows the
    file, and a world created again under the name starts a fresh ``FILE.<world>``."""
    for n in range(1, 1_000_000):
        target = writer.path.with_name(f"{writer.path.name}.{n}")
        if not target.exists():
            try:
                writer.path.rename(target)
            except OSError as exc:  # the trace stays where it is, and says why
                log.warning("trace_not_set_aside", path=str(writer.path), error=str(exc))
                return
            writer.path = target
            return
