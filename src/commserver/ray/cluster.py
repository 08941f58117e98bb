"""Finding, starting and placing world hosts in a Ray cluster.

Hosts are detached actors named ``commserver-host-…`` in the ``commserver`` namespace, so
any job on the cluster sees the same hosts and finds a world by its name.  Each host is
one server (one set of ports) holding many worlds; a world's :class:`Endpoints` are its
host's ports and its name, which clients pass as ``world=`` in their hello.  Call these
after ``ray.init`` (any namespace: the helpers name theirs explicitly).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import ray
from ray.util.placement_group import PlacementGroup, get_current_placement_group
from ray.util.scheduling_strategies import (
    NodeAffinitySchedulingStrategy,
    PlacementGroupSchedulingStrategy,
)

from commserver.quoting import quote
from commserver.ray.host import HOST_PREFIX, NAMESPACE, WorldHost
from commserver.ray.worlds import Endpoints, WorldLostError, host_config
from commserver.server.worlds import UnknownWorldError, WorldExistsError

Handle = Any  # a Ray ActorHandle of WorldHost (Ray's handles are not generic)


def start_host(
    name: str,
    *,
    bind: str = "127.0.0.1",
    config: Mapping[str, Any] | None = None,
    **options: Any,
) -> Handle:
    """The host of that name, started if it does not exist yet (``options`` go to Ray).

    ``config``: server settings for every world of the host (``queue_limit``, ``clock``,
    ...), checked here so a wrong one is a ConfigError naming it, not a dead actor.
    """
    host_config(bind, config)
    return WorldHost.options(
        name=HOST_PREFIX + name,
        namespace=NAMESPACE,
        lifetime="detached",
        get_if_exists=True,
        **options,
    ).remote(bind, None, dict(config or {}))


def start_hosts(
    count: int | None = None,
    *,
    bind: str = "127.0.0.1",
    config: Mapping[str, Any] | None = None,
) -> list[Handle]:
    """``count`` hosts (default: one per CPU of the cluster), waiting until each listens."""
    total = int(ray.cluster_resources().get("CPU", 1)) if count is None else count
    hosts = [start_host(str(i), bind=bind, config=config) for i in range(total)]
    ray.get([h.info.remote() for h in hosts])
    return hosts


def hosts() -> dict[str, Handle]:
    """Every world host of the cluster, by actor name."""
    named = ray.util.list_named_actors(all_namespaces=True)
    return {
        a["name"]: ray.get_actor(a["name"], namespace=NAMESPACE)
        for a in named
        if isinstance(a, dict) and a["namespace"] == NAMESPACE and a["name"].startswith(HOST_PREFIX)
    }


def list_worlds() -> dict[str, dict[str, Any]]:
    """Every world on every host (running or lost), by world name."""
    found: dict[str, dict[str, Any]] = {}
    for listing in ray.get([h.list_worlds.remote() for h in hosts().values()]):
        found.update(listing)
    return dict(sorted(found.items()))


def find_world(name: str) -> Endpoints:
    """A world's endpoints, from any job; UnknownWorldError or WorldLostError if none."""
    entry = list_worlds().get(name)
    if entry is None:
        raise UnknownWorldError(f"no world named {quote(name)} on any commserver host")
    if entry["state"] == "lost":
        raise WorldLostError(
            f"world {quote(name)} was lost when its host restarted; create it again"
        )
    return Endpoints.from_listing(entry)


def create_world(
    name: str, seed: int = 0, radio: Mapping[str, Any] | None = None, *, host: Handle = None
) -> Endpoints:
    """Create a world on ``host``, or on the running host with the fewest worlds.

    ``radio`` is the world's own radio profile (a ``[radio]`` table, as in
    ``create_world`` over the control port); server settings are the host's.
    """
    existing = list_worlds().get(name) if isinstance(name, str) else None
    if existing is not None and existing["state"] != "lost":
        where = existing["host_actor"]
        raise WorldExistsError(f"a world named {quote(name)} already exists (on {where})")
    host = host if host is not None else _least_loaded()
    endpoints: Endpoints = ray.get(host.create_world.remote(name, seed, radio))
    return endpoints


def _least_loaded() -> Handle:
    # Hosts inside someone's placement group are kept for that group's worlds.
    candidates = hosts()
    if not candidates:
        raise UnknownWorldError("no commserver world host is running (start_hosts() first)")
    infos = dict(
        zip(candidates, ray.get([h.info.remote() for h in candidates.values()]), strict=True)
    )
    free = [n for n, i in infos.items() if i["placement_group_id"] is None] or list(infos)
    return candidates[min(free, key=lambda n: (infos[n]["worlds"], n))]


def remove_world(name: str) -> dict[str, Any]:
    """Remove a world wherever it lives: its connections are closed with
    ``world_removed`` (a lost one is forgotten)."""
    every = hosts()
    for actor, listing in zip(
        every, ray.get([h.list_worlds.remote() for h in every.values()]), strict=True
    ):
        if name in listing:
            answer: dict[str, Any] = ray.get(every[actor].remove_world.remote(name))
            return answer
    raise UnknownWorldError(f"no world named {quote(name)} on any commserver host")


def create_world_near(
    name: str,
    seed: int = 0,
    radio: Mapping[str, Any] | None = None,
    *,
    placement_group: PlacementGroup | None = None,
    bundle_index: int = -1,
) -> Endpoints:
    """Create a world next to the calling process and return its endpoints.

    Inside a placement group (the caller's own, or the one given), the world goes to a
    host scheduled in that group, so the world and its driver are packed as the group
    says.  Otherwise it goes to a host on the caller's node (node affinity), started
    there if none runs yet.
    """
    pg = placement_group or get_current_placement_group()
    node = ray.get_runtime_context().get_node_id()
    infos = {n: ray.get(h.info.remote()) for n, h in hosts().items()}
    if pg is not None:
        label = f"pg-{pg.id.hex()[:12]}-{bundle_index if bundle_index >= 0 else 'any'}"
        strategy: Any = PlacementGroupSchedulingStrategy(pg, bundle_index)
        fits = [n for n, i in infos.items() if i["placement_group_id"] == pg.id.hex()]
    else:
        label = f"node-{node[:12]}"
        strategy = NodeAffinitySchedulingStrategy(node, soft=False)
        fits = [n for n, i in infos.items() if i["node_id"] == node and not i["placement_group_id"]]
    if fits:
        host = ray.get_actor(min(fits, key=lambda n: infos[n]["worlds"]), namespace=NAMESPACE)
    else:
        host = start_host(label, scheduling_strategy=strategy)
    return create_world(name, seed, radio, host=host)
