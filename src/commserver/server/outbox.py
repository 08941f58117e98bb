"""A connection's bounded outbox and the writer task that drains it.

Frames are queued without awaiting (the core is driven from the event loop and must
never wait on one slow peer); the writer joins what is queued into one write and
awaits ``drain()``, so the transport's flow control bounds what sits in the kernel.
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
        self._on_space = on_space  # called when a write finished and room is back
        self.max_bytes = max_bytes
        self._writer = writer
        self._frames: deque[bytes] = deque()
        self._bytes = 0
        self._wakeup = asyncio.Event()
        self._progress = asyncio.Event()
        self.enqueued = 0  # frames ever queued
        self.written = 0  # frames ever handed to the transport
        self.draining = False  # the transport is paused: the peer is not reading
        self.closed = False

    def free_frames(self) -> int:
        """How many more frames fit (0 when either bound is reached)."""
        if self.closed or self._bytes >= self.max_bytes:
            return 0
        return max(0, self.max_frames - len(self._frames))

    def unsent(self) -> int:
        """Frames queued but never handed to the transport."""
        return len(self._frames)

    def put(self, frame: bytes, *, force: bool = False) -> bool:
        """Queue a frame; False (and nothing queued) when full, unless ``force``."""
        if self.closed or (not force and self.free_frames() == 0):
            return False
        self._frames.append(frame)
        self._bytes += len(frame)
        self.enqueued += 1
        self._wakeup.set()
        return True

    async def wait_written(self, target: int) -> None:
        """Until ``target`` frames were handed to the transport, or the peer stalls."""
        while self.written < target and not self.draining and not self.closed:
            self._progress.clear()
            await self._progress.wait()

    async def wait_empty(self) -> None:
        """Until everything queued has been written and drained (used at shutdown)."""
        while (self._frames or self.draining) and not self.closed:
            self._progress.clear()
            await self._progress.wait()

    async def run(self) -> None:
        """The writer task: write whatever is queued, then respect flow control."""
        try:
            while True:
                await self._wakeup.wait()
                self._wakeup.clear()
                if not self._frames:
                    continue
                batch = b"".join(self._frames)
                count = len(self._frames)
                self._frames.clear()
                self._bytes = 0
                self._writer.write(batch)
                self.written += count
                await self._drain()
        finally:
            self.closed = True
            self._progress.set()

    async def _drain(self) -> None:
        transport = self._writer.transport
        self.draining = transport.get_write_buffer_size() > transport.get_write_buffer_limits()[1]
        self._progress.set()
        await self._writer.drain()
        self.draining = False
        self._progress.set()
        if self._on_space is not None and not self._frames:
            self._on_space()
