"""The environment endpoint: one environment at a time pushes ticks and geometry."""

from __future__ import annotations

from collections.abc import Awaitable
from typing import Any

import structlog

from commserver.exceptions import ProtocolError, TickNotIncreasingError
from commserver.protocol import environment as frames
from commserver.protocol.codec import decode_hello
from commserver.server.connection import Session

log = structlog.get_logger("commserver")


class EnvironmentSession(Session):
    """The environment's connection (the simulator that owns time and the world)."""

    endpoint = "environment"

    def _decode_hello(self, payload: bytes) -> frames.Hello:
        """The first frame, decoded by msgspec: hello, else ``hello_required``."""
        return decode_hello(frames.CLIENT_FRAMES, frames.Hello, payload)

    def decode(self, payload: bytes) -> Any:
        """One later frame, decoded and validated in one pass by msgspec."""
        return frames.CLIENT_FRAMES(payload)

    async def on_hello(self, frame: Any) -> None:
        """Accept one environment; a second gets fatal ``environment_busy``."""
        self.check_token(frame.token)
        self.bind_world(frame.world)
        if self.world.environment is not None:
            raise ProtocolError("another environment is connected", code="environment_busy")
        self.world.environment = self
        log.info("environment_attached", tick=self.world.core.tick)
        self.send({"type": "welcome", "tick": self.world.core.tick, "endpoint": "environment"})

    def on_frame(self, frame: Any) -> Awaitable[None] | None:
        """tick: geometry, clock, deliveries, then tick_ack; update: geometry only."""
        core = self.world.core
        if isinstance(frame, frames.Tick):
            if frame.tick <= core.tick:  # checked first: the whole frame is then ignored
                raise TickNotIncreasingError(frame.tick, core.tick)
            core.update_geometry(frame.distances or (), frame.positions, frame.obstructions)
            return self._tick(frame.tick)
        if isinstance(frame, frames.Update):
            core.update_geometry(frame.distances or (), frame.positions, frame.obstructions)
            self.send({"type": "update_ack"})
        return None

    async def _tick(self, tick: int) -> None:
        delivered = await self.world.run_tick(tick)
        self.send({"type": "tick_ack", "tick": tick, "delivered": delivered})

    def on_close(self) -> None:
        """Let another environment attach; the clock stays where it is."""
        if self.world.environment is self:
            self.world.environment = None
            log.info("environment_detached", tick=self.world.core.tick)
