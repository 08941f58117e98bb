"""EnvironmentClient: push ticks and geometry, get acknowledgements."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from commserver.protocol import environment as frames

from .base import BaseClient


class EnvironmentClient(BaseClient):
    """The environment: ``await env.tick(1, positions={"r1": [0, 0]})``."""

    server_frames = frames.SERVER_FRAMES
    endpoint = "environment"
    default_port = 7101

    async def tick(
        self,
        tick: int,
        *,
        distances: Sequence[Sequence[Any]] | None = None,
        positions: Mapping[str, Sequence[float]] | None = None,
        obstructions: Sequence[Mapping[str, Any]] | None = None,
    ) -> frames.TickAck:
        """Advance to ``tick``; returns once its deliveries were handed to the robots.

        ``obstructions``: rows ``{a, b, blocked, extra_loss_db, directed}`` (radio v2).
        """
        frame: dict[str, Any] = {"type": "tick", "tick": tick}
        frame.update(_geometry(distances, positions))
        if obstructions is not None:
            frame["obstructions"] = [dict(row) for row in obstructions]
        await self.send_frame(frame)
        ack: frames.TickAck = await self.reply()
        return ack

    async def update(
        self,
        *,
        distances: Sequence[Sequence[Any]] | None = None,
        positions: Mapping[str, Sequence[float]] | None = None,
        obstructions: Sequence[Mapping[str, Any]] | None = None,
    ) -> None:
        """Geometry only; returns once applied."""
        frame: dict[str, Any] = {"type": "update", **_geometry(distances, positions)}
        if obstructions is not None:
            frame["obstructions"] = [dict(row) for row in obstructions]
        await self.send_frame(frame)
        await self.reply()


def _geometry(
    distances: Sequence[Sequence[Any]] | None, positions: Mapping[str, Sequence[float]] | None
) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if distances is not None:
        out["distances"] = [list(row) for row in distances]
    if positions is not None:
        out["positions"] = {name: list(p) for name, p in positions.items()}
    return out
