"""``serve --trace`` over many worlds: one decision trace per world, each its own file.

The default world's file is the path given (``trace_path``), every other world's is
``PATH.<world>`` beside it.  A world's writer is made with the world, its file opened
and its header written when the server listens (or at once for a world created while
it runs, never overwriting a file there); a removed world's trace is finished in the
background and set aside, so a new world of that name starts a fresh file.
"""

from __future__ import annotations

import asyncio
import datetime
from collections import Counter
from collections.abc import Callable, Iterable, Mapping

from commserver.config import ServerConfig
from commserver.server.trace import TraceWriter, set_aside
from commserver.server.worlds import World, trace_path
from commserver.trace.recorder import TracedCore, header


class Traces:
    """The trace writers of a server's worlds (none without ``serve --trace``)."""

    def __init__(
        self,
        config: ServerConfig,
        counters: Counter[str],
        effective_config: Callable[[], dict[str, object]],
        limits: Mapping[str, int],
    ) -> None:
        self.config, self.counters = config, counters
        self.effective_config, self.limits = effective_config, limits
        self.closing: set[asyncio.Task[None]] = set()  # traces of removed worlds

    def attach(self, world: World) -> str | None:
        """Give a traced world its writer (not yet started); the path, or None."""
        if world.trace is not None or not isinstance(world.core, TracedCore):
            return None
        if not self.config.trace:
            return None
        path = trace_path(self.config.trace, world.name)
        writer = world.trace = TraceWriter(world.core, path, self.config.trace_content)

        def failed(writer: TraceWriter) -> None:  # counted and published at once
            self.counters["errors.trace_failed"] += 1
            world.events.publish(
                {"kind": "trace", "tick": world.core.tick, "event": "failed", **writer.state()}
            )

        writer.on_failure = failed
        return path

    def start(self, world: World, *, fresh: bool = False) -> None:
        """Open a world's trace file and write its header (its own seed and radio);
        ``fresh``: a world created while running never overwrites a file there."""
        if world.trace is None:
            return
        assert isinstance(world.core, TracedCore)
        config = {**self.effective_config(), "seed": world.seed, "world": world.name}
        created = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
        first = header(world.core, config, self.config.trace_content, self.limits, created)
        world.trace.start(first, fresh=fresh)

    def retire(self, world: World) -> None:
        """A removed world's trace: set aside and finished in the background."""
        if world.trace is not None and world.trace.started:
            set_aside(world.trace)  # a new world of this name must never overwrite it
            task = asyncio.ensure_future(world.trace.close())
            self.closing.add(task)
            task.add_done_callback(self.closing.discard)

    async def close(self, worlds: Iterable[World]) -> None:
        """Finish every trace: of the hosted worlds, and of those removed while running."""
        for world in worlds:
            if world.trace is not None and world.trace.started:
                await world.trace.close()
        if self.closing:
            await asyncio.gather(*self.closing)
