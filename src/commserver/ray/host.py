"""The world-host actor: one per core, one CommServer each, many worlds in it.

Every method is ``async``, so Ray runs the actor as an async actor: one event loop, on
which the host's listeners and sessions keep running between calls.  The server starts
listening on the first call (the constructor cannot await).  The actor is restarted by
Ray when its process dies (``max_restarts``); the restarted host comes back with an empty
server and reports the worlds it held as lost (their specs are kept in a file in the Ray
session's directory on that node), never silently.
"""

from __future__ import annotations

import os
import re
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import ray

from commserver.ray.worlds import Endpoints, Worlds

NAMESPACE = "commserver"
HOST_PREFIX = "commserver-host-"


def rss_bytes() -> int:
    """This process's resident memory (Linux ``/proc``), for the per-world memory figures."""
    pages = int(Path("/proc/self/statm").read_text().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE")


class WorldHostActor:
    """The actor's body; :data:`WorldHost` is the Ray actor class made from it."""

    def __init__(
        self,
        bind: str = "127.0.0.1",
        advertise: str | None = None,
        config: Mapping[str, Any] | None = None,
    ) -> None:
        context = ray.get_runtime_context()
        if advertise is None and bind in ("0.0.0.0", "::"):
            advertise = str(ray.util.get_node_ip_address())  # type: ignore[no-untyped-call]
        self.worlds = Worlds(bind, advertise, config)
        self.name = context.get_actor_name() or ""
        self.worlds.label = self.name
        with warnings.catch_warnings():  # Ray's own property reads its deprecated actor_id
            warnings.simplefilter("ignore")
            self.restarted = bool(context.was_current_actor_reconstructed)
        safe = re.sub(r"[^A-Za-z0-9_.-]", "_", self.name or str(context.get_actor_id()))
        # In this Ray session's own directory: another cluster on the machine (another
        # session) may have a host of the same name.
        session = Path(context.get_temp_dir()) / context.get_session_name()
        spec_dir = session / "commserver-worlds"
        spec_dir.mkdir(parents=True, exist_ok=True)
        self.worlds.recover(spec_dir / f"{safe}.json", self.restarted)

    async def create_world(
        self, name: str, seed: int = 0, radio: Mapping[str, Any] | None = None
    ) -> Endpoints:
        """A new world in this host's server: the shared ports and the world's name."""
        return await self.worlds.create_world(name, seed, radio)

    async def list_worlds(self) -> dict[str, dict[str, Any]]:
        """Every world of this host: running ones with endpoints, lost ones marked lost."""
        return self.worlds.list_worlds()

    async def get_world(self, name: str) -> Endpoints:
        """One world's endpoints (UnknownWorldError, or WorldLostError after a restart)."""
        return self.worlds.get(name)

    async def remove_world(self, name: str) -> dict[str, Any]:
        """Remove one world; its connections are closed with ``world_removed``."""
        return await self.worlds.remove_world(name)

    async def info(self) -> dict[str, Any]:
        """Who and where this host is: name, node, placement group, restart, pid, memory,
        its ports (one set for all its worlds) and how many worlds it holds."""
        await self.worlds.start()
        context = ray.get_runtime_context()
        return {
            "name": self.name,
            "node_id": context.get_node_id(),
            "placement_group_id": context.get_placement_group_id(),
            "restarted": self.restarted,
            "pid": os.getpid(),
            "rss_bytes": rss_bytes(),
            "ports": dict(self.worlds.server.ports),
            "worlds": len(self.worlds.endpoints),
        }

    async def shutdown(self) -> None:
        """Close the host's server (before ``ray.kill``, for an orderly end)."""
        await self.worlds.close()


# One CPU per host (one host per core); restarted forever; calls retried while it restarts.
WorldHost = ray.remote(num_cpus=1, max_restarts=-1, max_task_retries=-1)(WorldHostActor)
