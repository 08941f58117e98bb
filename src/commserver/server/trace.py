"""The trace file writer at the server's edge: batches encoded and written off the loop.

The core (``trace.recorder.TracedCore``) appends cheap items to a list; at the end of
each tick, and every ``FLUSH_SECONDS`` when no tick comes, the server hands the list
to this writer's thread, which encodes the records and writes them.  The event loop
only swaps a list and puts it on a queue: it never waits for the disk.

The writer never dies silently (protocol/trace.md, "When the writer fails"): a batch
it cannot encode or write stops the trace.  It writes a last ``stopped`` record if
the file still takes one, and tells the loop, which logs ``trace_failed`` at once and
calls ``on_failure`` (the server counts ``errors.trace_failed`` and publishes a
``trace`` event); ``state()`` says so in get_config and stats.  Tracing does not
resume: a trace with a gap could not be replayed, so what follows is counted as lost.
"""

from __future__ import annotations

import asyncio
import contextlib
import queue
import threading
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, BinaryIO

import structlog

from commserver.protocol.trace import encode_record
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
        self.closed = False
        self.on_failure: Callable[[TraceWriter], None] | None = None  # on the loop
        self._queue: queue.SimpleQueue[list[object] | None] = queue.SimpleQueue()
        self._file: BinaryIO | None = None
        self._thread: threading.Thread | None = None
        self._timer: asyncio.Task[None] | None = None
        self._loop: asyncio.AbstractEventLoop | None = None

    def start(self, first: Mapping[str, Any], *, fresh: bool = False) -> None:
        """Open the file (an OSError names it), write the header, start the thread.

        ``fresh``: never overwrite a file already there (a removed world's trace whose
        set-aside rename failed): take the first free ``PATH.<n>`` instead."""
        self._file = self._open_fresh() if fresh else self.path.open("wb")
        self._loop = asyncio.get_running_loop()
        self._queue.put([dict(first)])
        self._thread = threading.Thread(target=self._write_all, name="trace-writer", daemon=True)
        self._thread.start()
        self._timer = asyncio.get_running_loop().create_task(self._flush_now_and_then())

    def _open_fresh(self) -> BinaryIO:
        candidates = [
            self.path,
            *(self.path.with_name(f"{self.path.name}.{n}") for n in range(1, 1000)),
        ]
        for candidate in candidates:
            try:
                out = candidate.open("xb")  # exclusive: fails if the file exists
            except FileExistsError:
                if not candidate.is_file():  # a directory there: this path cannot be written
                    raise
                continue  # a trace there: never overwritten
            if candidate != self.path:
                log.warning("trace_path_taken", path=str(self.path), writing=str(candidate))
            self.path = candidate
            return out
        raise FileExistsError(f"{self.path} and its first 999 numbered names all exist")

    def state(self) -> dict[str, object]:
        """What get_config and stats show of this trace: where, whether it is still
        written, what it holds and, after a failure, why it stopped and what was lost."""
        state = "failed" if self.error is not None else "closed" if self.closed else "writing"
        return {
            "path": str(self.path),
            "state": state,
            "records": self.records,
            "bytes": self.bytes,
            "lost": self.lost,
            "error": self.error,
        }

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
        self.closed = True
        if self.error is not None:  # logged when it happened; this is the final count
            log.error(
                "trace_stopped",
                path=str(self.path),
                error=self.error,
                written=self.records,
                lost=self.lost,
            )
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
            if self.error is not None:  # the trace stopped: count what is not written
                self.lost += len(batch)
                continue
            try:
                data = b"".join([encode_item(item, content) for item in batch])
            except Exception as exc:  # whatever it is (a tick past 64 bits...), stop and say
                self._failed(out, batch, exc, self.bytes)
                continue
            try:
                out.write(data)
                out.flush()  # a reader tailing the file sees whole batches
            except OSError as exc:  # a full disk: the run goes on, the loss is counted
                self._failed(out, batch, exc, self.bytes)
                continue
            self.records += len(batch)
            self.bytes += len(data)
            self.batches += 1

    def _failed(self, out: BinaryIO, batch: list[object], exc: Exception, whole: int) -> None:
        """The writer thread's failure: stop, say why in the file if it still takes a
        record (after its last whole batch, at byte ``whole``), and tell the loop
        (which logs, counts and publishes it)."""
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        self.error = f"{self.path}: {type(exc).__name__}: {reason}"
        self.lost += len(batch)
        stopped = {
            "type": "stopped",
            "tick": self.core.tick,
            "error": self.error,
            "records": self.records,
        }
        try:  # a full disk may still take these few bytes, a bad record surely does
            out.seek(whole)  # past a torn batch the framing would be lost
            out.truncate()
            out.write(encode_record(stopped))
            out.flush()
        except Exception:  # the error is reported either way
            pass
        if self._loop is not None:
            with contextlib.suppress(RuntimeError):  # the loop is closed: close() reports
                self._loop.call_soon_threadsafe(self._report)

    def _report(self) -> None:
        """On the loop: log the failure now and let the server count and publish it."""
        log.error("trace_failed", path=str(self.path), error=self.error, written=self.records)
        if self.on_failure is not None:
            self.on_failure(self)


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
