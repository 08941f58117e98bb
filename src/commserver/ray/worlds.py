"""Many worlds in one process: the world-host interface, without Ray.

A world today is one :class:`~commserver.server.CommServer` with its own ephemeral ports, its
own seed and its own core, run on the caller's event loop.  The interface (``create_world``,
``list_worlds``, ``remove_world``, endpoints returned) is the one the in-server worlds of
``hello.world`` will answer later, so callers do not change when a world stops being a
whole server.  Ray wraps this class as an actor (:mod:`commserver.ray.host`); tests can drive
it alone.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from commserver.config import FIELDS, ConfigError, ServerConfig, resolve
from commserver.exceptions import ModelError
from commserver.server import CommServer

MAX_WORLD_NAME = 64
# Set by the host, never by a world's config: each world listens on ports the OS picks.
PORTS = tuple(name for name in FIELDS if name.endswith("_port"))
HOST_OWNED = ("host", "seed", *PORTS)


class WorldExistsError(ModelError):
    """A world of that name already exists (on this host, or on another one)."""

    code = "world_exists"


class UnknownWorldError(ModelError):
    """No world of that name exists."""

    code = "unknown_world"


class WorldLostError(UnknownWorldError):
    """The world's host restarted, so the world and its state are gone; create it again."""

    code = "world_lost"


@dataclass(frozen=True)
class Endpoints:
    """Where a world's three endpoints listen, and which host holds it."""

    world: str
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

    def as_dict(self) -> dict[str, Any]:
        """Plain data, for JSON and for ``list_worlds``."""
        return dataclasses.asdict(self)


def world_config(seed: int, host: str, config: Mapping[str, Any] | None) -> ServerConfig:
    """A world's ServerConfig: the given settings, ephemeral ports, the host's address."""
    settings = dict(config or {})
    for name in settings:
        if name not in FIELDS:
            close = difflib.get_close_matches(name, sorted(FIELDS), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ConfigError(f"unknown setting {name!r} for a world{hint}")
        if name in HOST_OWNED:
            raise ConfigError(f"{name!r} is set by the world host, not by a world's config")
    # Every listener a world has on by default gets a port the OS picks; the others stay off.
    ports = {name: 0 for name in PORTS if FIELDS[name].default is not None}
    return resolve({**settings, **ports, "host": host, "seed": seed}, environ={})


def check_name(name: object) -> str:
    """A world name: a non-empty string of printable characters, at most 64 long."""
    if not isinstance(name, str) or not name or not name.isprintable():
        raise ModelError(f"a world name must be a non-empty printable string, not {name!r:.80}")
    if len(name) > MAX_WORLD_NAME:
        raise ModelError(f"a world name is at most {MAX_WORLD_NAME} characters, got {len(name)}")
    return name


class Worlds:
    """The worlds of one host, each a running CommServer on this event loop."""

    def __init__(self, bind: str = "127.0.0.1", advertise: str | None = None) -> None:
        self.bind, self.advertise = bind, advertise or bind
        self.label = ""  # the owning actor's name, put into every Endpoints
        self.servers: dict[str, CommServer] = {}
        self.endpoints: dict[str, Endpoints] = {}
        self.specs: dict[str, dict[str, Any]] = {}  # name -> seed and config, of running worlds
        self.lost: dict[str, dict[str, Any]] = {}  # name -> spec, worlds a restart took
        self.spec_file: Path | None = None  # where both are kept, so a loss is never silent

    async def create_world(
        self, name: str, seed: int = 0, config: Mapping[str, Any] | None = None
    ) -> Endpoints:
        """Start a world; its endpoints listen on fresh ephemeral ports."""
        name = check_name(name)
        if name in self.servers:
            raise WorldExistsError(f"a world named {name!r} already exists on this host")
        if not isinstance(seed, int) or isinstance(seed, bool):
            raise ModelError(f"seed: expected an integer, got {seed!r:.80}")
        settings = world_config(seed, self.bind, config)
        server = CommServer(settings)
        await server.start()
        self.servers[name] = server
        self.lost.pop(name, None)
        self.endpoints[name] = Endpoints.of(name, seed, self.advertise, server.ports, self.label)
        # The resolved values (plain numbers and strings), so the spec file always encodes.
        given = {key: getattr(settings, key) for key in config or {}}
        self.specs[name] = {"seed": seed, "config": given}
        self._save()
        return self.endpoints[name]

    def list_worlds(self) -> dict[str, dict[str, Any]]:
        """Every world: running ones with their endpoints, lost ones marked ``lost``."""
        out = {n: {"state": "running", **e.as_dict()} for n, e in self.endpoints.items()}
        out.update({n: {"state": "lost", "world": n, **spec} for n, spec in self.lost.items()})
        return dict(sorted(out.items()))

    def get(self, name: str) -> Endpoints:
        """A running world's endpoints, or the reason there are none."""
        if name in self.endpoints:
            return self.endpoints[name]
        if name in self.lost:
            raise WorldLostError(
                f"world {name!r} was lost when its host restarted; create it again"
            )
        raise UnknownWorldError(f"no world named {name!r} on this host")

    async def remove_world(self, name: str) -> None:
        """Shut a world down in order (its clients are told ``shutting_down``)."""
        if self.lost.pop(name, None) is not None:
            self._save()
            return
        server = self.servers.pop(name, None)
        if server is None:
            raise UnknownWorldError(f"no world named {name!r} on this host")
        del self.endpoints[name], self.specs[name]
        self._save()
        await server.close()

    async def close(self) -> None:
        """Shut every world down."""
        for name in list(self.servers):
            await self.remove_world(name)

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
        self._save()
