"""The asyncio server: three TCP endpoints over the communication core."""

from commserver.server.app import CommServer

__all__ = ["CommServer"]
