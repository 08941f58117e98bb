"""A connection's bounded outbox and the writer task that drains it.

Frames are queued without awaiting (the core is driven from the event loop and must
never wait on one slow peer).  The writer task joins what is queued into one write and
awaits ``drain()``, so the transport's flow control bounds what sits in the kernel.
When the outbox reaches its bound while the transport is still flowing, the queued
frames are written at once instead; only a peer whose transport is over its
high-water mark (it is not reading) makes the outbox refuse frames.  A sealed outbox
(the connection sent its final frame) refuses every frame after it.
"""

from __future__ import annotations

import asyncio
from collections import deque
from collections.abc import Callable


class Outbox:
    """Encoded frames waiting to be written, bounded in frames and in bytes."""

    def __init__(
        self,
        writer: asyncio.StreamWriter,
        max_frames: int,
        max_bytes: int,
        on_space: Callable[[], None] | None = None,
    ) -> None:
        self.max_frames = max_frames
        self.max_bytes = max_bytes
        self._on_space = on_space  # called when room is back after a refusal
        self._writer = writer
        self._write = writer.write
        self._transport = writer.transport
        self._high_water = self._transport.get_write_buffer_limits()[1]
        self._frames: deque[bytes] = deque()
        self._bytes = 0
        self._wakeup = asyncio.Event()
        self._progress = asyncio.Event()
        self._refused = False
        self.enqueued = 0  # frames ever queued
        self.written = 0  # frames ever handed to the transport
        self.closed = False
        self.sealed = False  # the final frame is queued: nothing may follow it

    @property
    def congested(self) -> bool:
        """The transport holds more than its high-water mark: the peer is not reading."""
        return self._transport.get_write_buffer_size() > self._high_water

    @property
    def queued_bytes(self) -> int:
        """Bytes waiting here and in the transport's buffer (the metrics' outbox bytes)."""
        return self._bytes + self._transport.get_write_buffer_size()

    def unsent(self) -> int:
        """Frames queued but never handed to the transport."""
        return len(self._frames)

    def seal(self) -> None:
        """Refuse every later frame (what is queued is still written)."""
        self.sealed = True

    def put(self, frame: bytes, *, force: bool = False) -> bool:
        """Queue a frame; False (nothing queued) when sealed, or full and congested
        unless ``force``."""
        if self.closed or self.sealed:
            return False
        if not force and (len(self._frames) >= self.max_frames or self._bytes >= self.max_bytes):
            if self.congested or self._transport.is_closing():
                self._refused = True
                return False
            self._write_queued()  # flowing: hand the backlog to the transport now
        self._frames.append(frame)
        self._bytes += len(frame)
        self.enqueued += 1
        self._wakeup.set()
        return True

    def put_many(self, frames: list[bytes]) -> int:
        """Queue frames in order, as ``put`` one by one would; return how many were
        queued (the rest were refused: sealed, or full and congested).

        A batch that fits the bounds whole is queued in one step, with one wake-up; or,
        when nothing is queued and the transport is flowing (not congested, not
        closing), handed to it at once in one write: the writer task would write just
        that, a loop turn later, for a wake-up and a drain.  Either way it counts as
        queued and, once handed over, as written; the transport's buffer stays within
        its high-water mark plus one batch, as when put writes a backlog at the bound.
        """
        count = len(frames)
        if self.closed or self.sealed or not count:
            return 0
        size = sum(map(len, frames))
        queue = self._frames
        if len(queue) + count > self.max_frames or self._bytes + size > self.max_bytes:
            return self._put_each(frames)  # at a bound: refusals and early writes as put's
        if not queue and not self.congested and not self._transport.is_closing():
            self._write(b"".join(frames))
            self.enqueued += count
            self.written += count
            self._progress.set()
            return count
        queue.extend(frames)
        self._bytes += size
        self.enqueued += count
        self._wakeup.set()
        return count

    def _put_each(self, frames: list[bytes]) -> int:
        for index, frame in enumerate(frames):
            if not self.put(frame):
                return index
        return len(frames)

    async def wait_written(self, target: int) -> None:
        """Until ``target`` frames were handed to the transport, or the peer stalls."""
        while self.written < target and not self.congested and not self.closed:
            self._progress.clear()
            await self._progress.wait()

    async def wait_empty(self) -> None:
        """Until everything queued was written and the transport drained (shutdown)."""
        while (self._frames or self.congested) and not self.closed:
            self._progress.clear()
            await self._progress.wait()

    async def run(self) -> None:
        """The writer task: write whatever is queued, then respect flow control."""
        try:
            while True:
                await self._wakeup.wait()
                self._wakeup.clear()
                self._write_queued()
                await self._writer.drain()
                self._progress.set()
                if self._refused and not self._frames:
                    self._refused = False
                    if self._on_space is not None:
                        self._on_space()
        finally:
            self.closed = True
            self._progress.set()
            # No room is reported after the writer ends; dropping the callback breaks the
            # session -> outbox -> bound method -> session cycle, so a closed connection
            # is freed at once instead of waiting (with its socket, streams and task)
            # for a full collection, which the server's gc tuning makes rare (the fuzzer's
            # RSS curve found it).
            self._on_space = None

    def _write_queued(self) -> None:
        if self._frames:
            self._writer.write(b"".join(self._frames))
            self.written += len(self._frames)
            self._frames.clear()
            self._bytes = 0
            self._progress.set()
