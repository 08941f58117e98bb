"""Many worlds in one server: the world-host interface, without Ray.

A world host is ONE :class:`~commserver.server.CommServer` (one set of ephemeral ports)
holding many in-server worlds (``server/worlds.py``): ``create_world`` goes to the server's
world registry, and the :class:`Endpoints` it returns are the host's shared ports plus the
world's name, which clients put in their hello (``world=``).  Removing a world closes its
connections with ``world_removed``.  Ray wraps this class as an actor
(:mod:`commserver.ray.host`); tests can drive it alone.
"""

from __future__ import annotations

import asyncio
import dataclasses
import difflib
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from commserver.config import FIELDS, ConfigError, ServerConfig, resolve
from commserver.exceptions import InvalidArgumentError, WorldLostError
from commserver.quoting import quote
from commserver.server import CommServer
from commserver.server.worlds import DEFAULT_WORLD, LocalHost, UnknownWorldError, WorldExistsError

# Set by the host, never by its config: every listener gets a port the OS picks, and each
# world has its own seed.
PORTS = tuple(name for name in FIELDS if name.endswith("_port"))
HOST_OWNED = ("host", "seed", *PORTS)

__all__ = ["Endpoints", "UnknownWorldError", "WorldExistsError", "WorldLostError", "Worlds"]


@dataclass(frozen=True)
class Endpoints:
    """Where a world is: its host's shared ports, and the name clients put in ``hello``."""

    world: str  # pass as world= to RobotClient, EnvironmentClient and ControlClient
    seed: int
    host: str  # the address clients connect to
    robot: int
    environment: int
    control: int
    host_actor: str = ""  # the world host's Ray actor name, "" outside Ray
    extra: dict[str, int] = dataclasses.field(default_factory=dict)  # other listeners (http)

    @classmethod
    def of(
        cls, world: str, seed: int, host: str, ports: Mapping[str, int], actor: str
    ) -> Endpoints:
        """From a server's ``ports``: the three endpoints, any other listener in ``extra``."""
        main = {k: ports[k] for k in ("robot", "environment", "control")}
        rest = {k: v for k, v in ports.items() if k not in main}
        return cls(world, seed, host, **main, host_actor=actor, extra=rest)

    @classmethod
    def from_listing(cls, entry: Mapping[str, Any]) -> Endpoints:
        """From one ``list_worlds`` entry (which also says the world's state and load)."""
        return cls(**{f.name: entry[f.name] for f in dataclasses.fields(cls)})

    def as_dict(self) -> dict[str, Any]:
        """Plain data, for JSON and for ``list_worlds``."""
        return dataclasses.asdict(self)


def host_config(host: str, config: Mapping[str, Any] | None) -> ServerConfig:
    """A host's ServerConfig: the given server-wide settings, ephemeral ports, the address.

    Settings such as ``queue_limit``, ``max_robots`` or ``clock`` apply to every world of
    the host (they are the server's); what differs per world is its seed and radio profile.
    """
    settings = dict(config or {})
    for name in settings:
        if name not in FIELDS:
            close = difflib.get_close_matches(name, sorted(FIELDS), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ConfigError(f"unknown setting {name!r} for a world host{hint}")
        if name in HOST_OWNED:
            raise ConfigError(f"{name!r} is set by the world host itself, not by its config")
    # Every listener on by default gets a port the OS picks; the others stay off.
    ports = {name: 0 for name in PORTS if FIELDS[name].default is not None}
    return resolve({**settings, **ports, "host": host}, environ={})


class Worlds:
    """The worlds of one host: one CommServer on this event loop, many worlds in it."""

    def __init__(
        self,
        bind: str = "127.0.0.1",
        advertise: str | None = None,
        config: Mapping[str, Any] | None = None,
    ) -> None:
        self.advertise = advertise or bind
        self.server = CommServer(host_config(bind, config))
        self.label = ""  # the owning actor's name, put into every Endpoints
        self.endpoints: dict[str, Endpoints] = {}
        self.specs: dict[str, dict[str, Any]] = {}  # name -> seed and radio, of running worlds
        self.lost: dict[str, dict[str, Any]] = {}  # name -> spec, worlds a restart took
        self.spec_file: Path | None = None  # where both are kept, so a loss is never silent
        self._listening: asyncio.Future[None] | None = None
        # World ops over the host's own control port keep these records too, so that a
        # world made with `ctl create_world` is reported lost after a restart as well.
        self.server.world_host = _HostOps(self)  # the server's world-ops hook (a fleet uses it too)

    async def start(self) -> None:
        """Listen on the host's ports (each picked by the OS), shared by all its worlds;
        calls after the first (even concurrent ones) wait for that one."""
        if self._listening is None:
            self._listening = asyncio.ensure_future(self.server.start())
        await asyncio.shield(self._listening)

    async def create_world(
        self, name: str, seed: int = 0, radio: Mapping[str, Any] | None = None
    ) -> Endpoints:
        """A new world in the host's server (its registry checks name, seed and radio)."""
        if name == DEFAULT_WORLD:
            raise InvalidArgumentError(
                "name", f"{quote(name)} is every host's own world; give yours another name"
            )
        await self.start()
        return self.create_now(name, seed, radio)

    def create_now(self, name: str, seed: object, radio: object) -> Endpoints:
        """``create_world`` once the server listens (its control port's op comes here too)."""
        radio_table: Any = dict(radio) if isinstance(radio, Mapping) else radio
        world = self.server.create_world(name, seed, radio_table)  # type: ignore[arg-type]
        self.lost.pop(name, None)
        ports = self.server.ports
        self.endpoints[name] = Endpoints.of(name, world.seed, self.advertise, ports, self.label)
        self.specs[name] = {"seed": world.seed, "radio": radio_table}
        self._save()
        return self.endpoints[name]

    def list_worlds(self) -> dict[str, dict[str, Any]]:
        """Every world: running ones with endpoints and load, lost ones marked ``lost``."""
        out: dict[str, dict[str, Any]] = {}
        for name, ends in self.endpoints.items():
            world = self.server.worlds.get(name).describe()
            load = {k: world[k] for k in ("tick", "robots", "connections")}
            out[name] = {"state": "running", **ends.as_dict(), **load}
        out.update({n: {"state": "lost", "world": n, **spec} for n, spec in self.lost.items()})
        return dict(sorted(out.items()))

    def get(self, name: str) -> Endpoints:
        """A running world's endpoints, or the reason there are none."""
        if name in self.endpoints:
            return self.endpoints[name]
        if name in self.lost:
            raise WorldLostError(lost_message(name))
        raise UnknownWorldError(f"no world named {quote(name)} on this host")

    async def remove_world(self, name: str) -> dict[str, Any]:
        """Remove a world: its connections close with ``world_removed``; a lost one is
        forgotten."""
        return self.remove_now(name)

    def remove_now(self, name: str) -> dict[str, Any]:
        """``remove_world`` (its control port's op comes here too)."""
        if name == DEFAULT_WORLD:
            self.server.remove_world(name)  # refused, with the registry's own reason
        if self.lost.pop(name, None) is not None:
            self.server.worlds.lost.pop(name, None)
            self._save()
            return {"removed": name, "connections_closed": 0}
        if name not in self.endpoints:
            raise UnknownWorldError(f"no world named {quote(name)} on this host")
        world = self.server.remove_world(name)  # its trace, if any, is finished too
        del self.endpoints[name], self.specs[name]
        self._save()
        return {"removed": name, "connections_closed": len(world.sessions)}

    async def close(self) -> None:
        """Shut the host's server down (every connection is told ``shutting_down``)."""
        self.endpoints.clear()
        self.specs.clear()
        self._save()
        await self.server.close()

    # --- what survives a restart: the specs, so a lost world is reported, never silent
    def _save(self) -> None:
        if self.spec_file is not None:
            tmp = self.spec_file.with_suffix(".tmp")
            tmp.write_text(json.dumps({"running": self.specs, "lost": self.lost}))
            tmp.replace(self.spec_file)

    def recover(self, spec_file: Path, restarted: bool) -> None:
        """Keep specs in this file; after a restart, every world it lists is marked lost."""
        self.spec_file = spec_file
        if restarted and spec_file.exists():
            saved = json.loads(spec_file.read_text())
            self.lost = {**saved["lost"], **saved["running"]}
        # A hello naming one is refused world_lost, as a fleet's for a dead worker's world.
        self.server.worlds.lost.update({name: lost_message(name) for name in self.lost})
        self._save()


def lost_message(name: str) -> str:
    """What a lost world's name is answered with, by the host and by its server."""
    return f"world {quote(name)} was lost when its host restarted; create it again"


class _HostOps(LocalHost):
    """The world ops of a Ray host's control port, through its :class:`Worlds`."""

    def __init__(self, worlds: Worlds) -> None:
        super().__init__(worlds.server)
        self.worlds = worlds

    def create_world(self, name: str, seed: object, radio: object) -> dict[str, object]:
        """create_world: as on any server, and recorded for the host's restart report."""
        self.worlds.create_now(name, seed, radio)
        return self.server.worlds.get(name).describe()

    def remove_world(self, name: str) -> dict[str, object]:
        """remove_world: as on any server, and forgotten by the host's records."""
        return dict(self.worlds.remove_now(name))
