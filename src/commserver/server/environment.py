"""The environment endpoint's session: one environment per world pushes ticks and
geometry (the rules: ``protocol.endpoints.EnvironmentConnection``)."""

from __future__ import annotations

from collections.abc import Awaitable

import structlog

from commserver.protocol.connection import Attach, RunTick
from commserver.protocol.endpoints import EnvironmentConnection
from commserver.server.connection import Session

log = structlog.get_logger("commserver")


class EnvironmentSession(Session):
    """The environment's connection (the simulator that owns time and the world)."""

    endpoint = "environment"
    protocol = EnvironmentConnection

    def _attach(self, request: Attach) -> bool:
        """Take the world's one environment place; False if another holds it."""
        if self.world.environment is not None:
            return False
        self.world.environment = self
        return True

    def _tick(self, request: RunTick) -> int | Awaitable[int]:
        # Synchronous when there is no write to wait for: then a tick costs the
        # transport no coroutine and no request bound.
        delivered, waits = self.world.begin_tick(request.tick)
        return self.world.finish_tick(waits, delivered) if waits else delivered

    def on_close(self) -> None:
        """Let another environment attach; the clock stays where it is."""
        if self.world.environment is self:
            self.world.environment = None
            log.info("environment_detached", tick=self.world.core.tick)


EnvironmentSession.performers = {
    **Session.performers,
    Attach: EnvironmentSession._attach,
    RunTick: EnvironmentSession._tick,
}
